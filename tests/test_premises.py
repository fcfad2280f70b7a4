"""Verdicts under the theorem's premises (premises.py) and the causes of a FAIL (causes.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arbitrary_time.causes import (
    ablated_configs,
    combined_config,
    label,
    needs_rerun,
    visible_causes,
)
from arbitrary_time.functions import settling_time_bound
from arbitrary_time.paper.experiments import paper_config
from arbitrary_time.premises import gain_allowance, theorem_verdict
from arbitrary_time.results import SimulationResult
from arbitrary_time.simulation import simulate

GAMMA, EPS = 470.0, 0.65


def _first_zero(shortfall: float, beta: float, dt: float = 1e-7) -> float:
    """D'' = −γ (D + ε), D(0) = shortfall, D'(0) = −β integrated (symplectic Euler)."""
    d, v, t = shortfall, -beta, 0.0
    while d > 0.0:
        v -= dt * GAMMA * (d + EPS)
        d += dt * v
        t += dt
    return t


@pytest.mark.parametrize("shortfall, beta", [(57.0, 0.1), (127.0, 88.0), (3.0, 500.0),
                                             (1e4, 0.0)])
def test_gain_allowance_is_the_comparison_solution_and_below_a_quarter_period(shortfall, beta):
    """The closed form against the integrated comparison ODE (step 1e-7 s: 1 µs agreement);
    never later than π/(2√γ_o), however large the jump.
    """
    t = gain_allowance(shortfall, beta, GAMMA, EPS)
    assert t == pytest.approx(_first_zero(shortfall, beta), abs=1e-6)
    assert 0.0 < t < math.pi / (2 * math.sqrt(GAMMA))
    assert gain_allowance(-1.0, beta, GAMMA, EPS) == 0.0


def _synthetic(switch: float | None = 2.0, offset: float = 0.0,
               end: float = 4.0) -> SimulationResult:
    """A 4 s run: the force error decays to 0 by 0.3 s (and again 0.1 s after a switch at
    2 s), s_ec settles at 1.0 s, e1 at 1.2 s.
    """
    t = np.arange(0.0, end, 1e-3)
    tau_ext = np.zeros((t.size, 2))
    if switch is not None:
        tau_ext[t >= switch, 0] = 5.0 + (t[t >= switch] - switch)  # a jump, then 1 N m/s
    err = np.where(t < 0.3, 1.0, 0.0) + offset
    if switch is not None:
        err = err + np.where((t >= switch) & (t < switch + 0.1), 1.0, 0.0)
    s_ec = np.where(t < 1.0, 0.5, 0.0)[:, None] * np.array([1.0, 0.0])
    e1 = np.where(t < 1.2, 0.2, 0.0)[:, None] * np.array([1.0, 0.0])
    arrays = {"t": t, "tau_ext": tau_ext, "tau_ext_hat": tau_ext + err[:, None] * [1.0, 0.0],
              "s_ec": s_ec, "e1": e1, "alpha_o": np.full((t.size, 1), 10.0),
              "r_o": np.zeros((t.size, 1))}
    meta = {"observer": {"name": "arbitrary_time",
                         "params": {"T_o1": 1.0, "T_o2": 1.0, "beta_od": 0.1, "gamma_o": GAMMA,
                                    "eps_o": EPS}},
            "controller": {"name": "arbitrary_time",
                           "params": {"T_ec1": 1.5, "T_ec2": 1.5, "rho_ec2": 1 / 3}}}
    return SimulationResult(arrays, meta)


def test_cascade_counts_the_controller_from_the_time_the_estimate_is_in_band():
    r = _synthetic()
    force = theorem_verdict(r, "force_error")
    assert force["pass"] and force["judged"] == 2
    first, second = force["segments"]
    assert first["measured_s"] == pytest.approx(0.3) and second["start_s"] == pytest.approx(2.0)
    assert second["measured_s"] == pytest.approx(2.1)
    assert second["tau_dot_bound"] == pytest.approx(1.0)  # the jump itself is the switch
    assert second["gain_allowance_s"] == 0.0 and second["bound_s"] == pytest.approx(3.0)
    s_ec = theorem_verdict(r, "s_ec")
    seg = s_ec["segments"][0]
    assert seg["t0_s"] == pytest.approx(0.3)
    assert seg["bound_s"] == pytest.approx(0.3 + settling_time_bound(0.5, 1.5, 1 / 3))
    assert seg["measured_s"] == pytest.approx(1.0) and s_ec["pass"]
    e1 = theorem_verdict(r, "e1")["segments"][0]
    assert e1["bound_s"] == pytest.approx(seg["bound_s"] + 1.5)


def test_a_segment_without_the_premise_or_too_short_is_not_judged():
    r = _synthetic(switch=None, offset=1.0)  # the estimate never enters its band
    v = theorem_verdict(r, "s_ec")
    assert v["pass"] is None and v["judged"] == 0
    assert "never enters its band" in v["segments"][0]["why_not_judged"]
    short = _synthetic(switch=None, end=0.6)  # s_ec's bound (1.55 s) is after the end
    assert theorem_verdict(short, "s_ec")["segments"][0]["why_not_judged"] == \
        "the segment ends before its bound"


def test_visible_causes_and_labels():
    late = {"mode": "exact_start", "bound_s": 1.1, "measured_s": 4.9, "first_switch_s": 3.4,
            "t_end_s": 5.0}
    (phrase,) = visible_causes(late)
    assert phrase.startswith("a contact begins at 3.400 s") and not needs_rerun([phrase])
    short = {"bound_s": 3.0, "measured_s": None, "t_end_s": 2.0}
    assert visible_causes(short)[0].startswith("the run ends at 2.000 s")
    gain = {"segments": [{"pass": False, "tau_dot_bound": 128.0, "gain_reached_s": None,
                          "start_s": 1.0, "end_s": 3.0}]}
    assert "never exceeds" in visible_causes(gain)[0] and needs_rerun(visible_causes(gain))
    assert label({"exact_estimate": {"pass": True}, "half_period": {"pass": False}}) == \
        "premise"
    assert label({"implicit_steps": {"pass": True}, "exact_estimate": {"pass": True}}) == \
        "discretization, premise"
    assert label({"implicit_steps": {"pass": False}}) == "method"
    assert label({}) == "not measured"
    together = {"pass": True, "categories": ["premise", "discretization"]}
    assert label({"exact_estimate": {"pass": False}, "combined": together}) == \
        "discretization + premise"  # holds only with both changes at once
    assert label({"exact_estimate": {"pass": False},
                  "combined": {**together, "pass": False}}) == "method"


def test_ablations_change_one_thing_each():
    base = paper_config(1.0).replace(sensor={"noise_dq": 1e-4}, plant={"mass_scale": 1.2})
    by_name = dict((a.name, c) for a, c in ablated_configs(base))
    assert by_name["ideal_sensor"].sensor == {} and by_name["nominal_model"].plant == {}
    assert by_name["half_period"].control_period == base.control_period / 2
    assert by_name["implicit_steps"].observer_params["implicit_gain_update"] is True
    assert by_name["exact_estimate"].observer == "true_torque"
    assert "exact_estimate" not in dict((a.name, c) for a, c in ablated_configs(
        base, "force_error"))  # an exact estimate says nothing about the estimate's claim
    applied, together = combined_config(base, "s_ec")
    assert [a.name for a in applied] == [a.name for a, _ in ablated_configs(base, "s_ec")]
    assert (together.sensor, together.plant, together.observer) == ({}, {}, "true_torque")
    assert together.control_period == base.control_period / 2


def test_true_torque_ablation_feeds_the_controller_the_true_torque():
    r = simulate(paper_config(0.05).replace(observer="true_torque", record_every=1))
    assert r.metadata["observer"]["oracle"] is True
    np.testing.assert_array_equal(r["tau_ext_hat"][1:], r["tau_ext"][1:])
    assert np.abs(r["tau_ext"][0]).max() > 1.0  # the spring acts from the start


def test_run_summary_states_the_premise_and_a_visible_cause():
    """`atc-sim run`'s summary: s_ec from t = 0 (bound 0 s for a start on the surface) FAILs
    because a contact begins after the bound; under the cascade premise it holds.
    """
    from arbitrary_time.metrics import summarize

    r = _synthetic(switch=2.0)
    s_ec = np.where((r["t"] >= 2.0) & (r["t"] < 2.05), 0.01, 0.0)[:, None] * np.array([1, 0])
    r = SimulationResult({**{k: r[k] for k in r.keys()}, "s_ec": s_ec,
                          "tau": np.zeros((r["t"].size, 2))}, r.metadata)
    summary = summarize(r)
    m = summary["settling"]["s_ec"]
    assert m["pass"] is False and m["premise"] == "assumes an exact estimate from the start"
    assert m["cause"] == ["a contact begins at 2.000 s, after the bound 0.000 s counted from "
                          "t = 0"]
    theorem = summary["theorem"]["s_ec"]
    assert theorem["pass"] is True and theorem["segments_judged"] == 2


def test_run_causes_without_re_runs_say_what_they_know():
    """`atc-sim run --no-ablations`: a FAIL that a visible cause explains keeps it (label
    premise), one that none explains is labelled "not measured" with the reason; neither is
    re-run (the configuration is never simulated).
    """
    from arbitrary_time.causes import attach_run_causes
    from arbitrary_time.config import SimulationConfig

    late = ["a contact begins at 2.000 s, after the bound 0.000 s counted from t = 0"]
    summary = {"settling": {"s_ec": {"pass": False, "cause": late},
                            "e1": {"pass": False, "cause": []},
                            "force_error": {"pass": True}},
               "theorem": {"s_ec": {"pass": False, "segments": []}}}
    attach_run_causes(summary, SimulationConfig(), not_measured="run without --no-ablations")
    s_ec, e1 = summary["settling"]["s_ec"], summary["settling"]["e1"]
    assert s_ec["diagnosis"]["label"] == "premise"
    assert s_ec["diagnosis"]["lines"] == [f"premise not met: {late[0]}"]
    for cause in (e1["diagnosis"], summary["theorem"]["s_ec"]["cause"]):
        assert cause["label"] == "not measured" and not cause["ablations"]
        assert cause["lines"] == ["not measured: run without --no-ablations"]
    assert "diagnosis" not in summary["settling"]["force_error"]


def test_a_run_that_stopped_early_says_so_as_every_fails_cause():
    from arbitrary_time.causes import attach_run_causes
    from arbitrary_time.config import SimulationConfig
    from arbitrary_time.metrics import summarize

    r = _synthetic(end=0.5)
    r = SimulationResult({**{k: r[k] for k in r.keys()}, "tau": np.zeros((r["t"].size, 2))},
                         r.metadata, status="diverged")
    summary = summarize(r)
    attach_run_causes(summary, SimulationConfig(), not_measured="the run did not complete")
    phrase = "the run did not complete (diverged at 0.499 s), so no claim can hold"
    failing = [s for s in summary["settling"].values() if s["pass"] is False]
    assert failing and all(s["cause"] == [phrase] for s in failing)
    assert all(s["diagnosis"]["label"] == "run did not complete" for s in failing)
    for v in summary["theorem"].values():
        assert v["pass"] is False and v["cause"]["label"] == "run did not complete"
        assert v["cause"]["lines"] == [phrase]


def test_the_exact_estimate_ablation_is_not_asked_about_the_observer_itself():
    """A sensor run whose e_vir claim FAILs was re-judged on the true_torque run, which
    records no e_vir: an internal KeyError. Claims on the observer skip that ablation, and a
    judge given a run without the quantity says so instead of raising.
    """
    from arbitrary_time.causes import ABLATIONS, _settling_judge, relevant

    exact = next(a for a in ABLATIONS if a.category == "premise")
    assert not relevant(exact, "e_vir") and not relevant(exact, "force_error")
    assert relevant(exact, "s_ec") and relevant(exact, "e1")
    run = simulate(paper_config(duration=0.01).replace(observer="true_torque",
                                                       observer_params={}))
    assert "e_vir" not in run
    verdict = _settling_judge("e_vir")(run)
    assert verdict["pass"] is None and "not recorded" in verdict["detail"]
