"""Force observers: convergence against a known torque, the momentum baseline, standalone use."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arbitrary_time.config import SimulationConfig
from arbitrary_time.metrics import settling_time
from arbitrary_time.observers import OBSERVERS, make_observer
from arbitrary_time.simulation import build_simulator, simulate

TAU = (2.0, -1.0)  # [N m] the prescribed external torque

# Perfect model, constant external torque, the arm held at q = 0 by computed-torque PD (the
# sinusoid of amplitude 0 is the constant posture q_d = home = 0).
HOLD = SimulationConfig(
    robot="twolink", reference="sinusoid", reference_params={"amplitude": [0.0]},
    controller="computed_torque", environment="torque", environment_params={"torque": TAU},
    q0=(0.0, 0.0), duration=2.0, record_every=1,
)

_RUNS: dict = {}


def hold_run(source: str, h: float):
    """The HOLD run with the arbitrary-time observer's p-dot ``source`` at period h (cached)."""
    key = (source, h)
    if key not in _RUNS:
        _RUNS[key] = simulate(HOLD, control_period=h, observer_params={"rate_source": source})
    return _RUNS[key]


def force_error(r) -> np.ndarray:
    return np.linalg.norm(r["tau_ext_hat"] - r["tau_ext"], axis=1)


@pytest.mark.parametrize("source", ["backward_difference", "oracle", "sliding_mode"])
def test_arbitrary_time_observer_converges_to_step_scaled_band(source):
    """|tau_hat - tau_ext| is inside a band proportional to h before To1 + To2 = 2 s.

    Band: once s_o slides, v_F = tau_hat moves by alpha_o h sign(s_o) per period (plus the
    Phi_2 term, small near s_o = 0), so |s_o| chatters at a few alpha_o h; we allow
    4 h max(alpha_o) over the tail (measured ~0.7-1.3 alpha_o h). The sliding-mode source adds
    the O(L h) sampling error of Levant's differentiator (L = 100 N m/s; measured ~0.25 L h),
    so for it the band is L h + 4 h alpha_o. The bands are checked at h = 1e-4 and 2e-4, and
    halving h must shrink the error: by 0.6 for the exact-rate sources (measured 0.25), by
    0.75 for the sliding-mode one (first order: 0.57 measured).
    """
    L = 100.0  # default differentiator_gain [N m/s]
    tails = {}
    for h in (1e-4, 2e-4):
        r = hold_run(source, h)
        err, t = force_error(r), r.t
        tail = (t >= 1.9) & (t < 2.0)
        alpha = float(r["alpha_o"][t >= 1.5].max())
        band = 4.0 * h * alpha + (L * h if source == "sliding_mode" else 0.0)
        assert 0.5 < alpha < 3.0  # the adaptation settles near |u_bar|/a_o + eps_o = 0.65+
        assert err[tail].max() < band, (h, err[tail].max(), band)
        entered = settling_time(t, err, band)
        assert entered is not None and entered < 2.0, entered
        tails[h] = err[tail].max()
    ratio = tails[1e-4] / tails[2e-4]
    assert ratio < (0.75 if source == "sliding_mode" else 0.6), tails
    # And in absolute terms, at the paper's h = 1e-4 (the brief's 1e-2 N m is 20x looser).
    assert tails[1e-4] < (5e-3 if source == "sliding_mode" else 5e-4)


def test_backward_difference_tracks_oracle():
    """The default source sees the same residual as the oracle when the arm barely moves."""
    a, b = hold_run("backward_difference", 1e-4), hold_run("oracle", 1e-4)
    # They differ by h/2 * d/dt(C^T q' - G) over a period, which is tiny at rest.
    np.testing.assert_allclose(a["tau_ext_hat"], b["tau_ext_hat"], atol=1e-6)


@pytest.mark.parametrize("gain", [20.0, 50.0])
def test_momentum_observer_time_constant(gain):
    """The momentum observer follows r' = K (tau_ext - r): 1 - 1/e of a step at t0 + 1/K.

    5 % tolerance (the brief's): the discrete update lags by about one period h = 1e-4 s,
    which is 0.5 % of 1/K = 20 ms at K = 50 (measured -0.3 %).
    """
    t0 = 0.05
    r = simulate(HOLD, observer="momentum", observer_params={"gain": gain},
                 environment_params={"torque": TAU, "profile": "step", "t0": t0},
                 duration=t0 + 5.0 / gain)
    t, hat = r.t, r["tau_ext_hat"]
    assert np.abs(hat[t < t0]).max() < 1e-12  # nothing before the step
    target = 1.0 - math.exp(-1.0)
    for j, tau_j in enumerate(TAU):
        frac = hat[:, j] / tau_j
        k = int(np.argmax(frac >= target))
        tc = t[k - 1] + (t[k] - t[k - 1]) * (target - frac[k - 1]) / (frac[k] - frac[k - 1])
        assert tc - t0 == pytest.approx(1.0 / gain, rel=0.05)
        # after 5 time constants: 1 - e^-5 = 0.9933 of the step (0.1 % slack)
        assert frac[-1] == pytest.approx(1.0 - math.exp(-5.0), abs=1e-3)


@pytest.mark.parametrize("observer,params", [
    ("arbitrary_time", {}),
    ("arbitrary_time", {"rate_source": "sliding_mode"}),
    ("arbitrary_time", {"rate_source": "oracle"}),
    ("arbitrary_time", {"per_joint_gain": True}),
    ("momentum", {}),
])
def test_standalone_observer_reproduces_simulator(twolink, observer, params):
    """Fed the recorded q, dq and the torque of the previous period, a fresh observer outside
    the simulator gives the simulator's tau_ext_hat bit for bit (same model calls, same order).
    """
    cfg = SimulationConfig(robot="twolink", reference="paper", q0=(3 * math.pi / 4, math.pi / 4),
                           environment_params={"qe": [0, 0], "sign": "paper"}, duration=0.3,
                           record_every=1,
                           observer=observer, observer_params=params)
    r = simulate(cfg, model=twolink)
    obs = make_observer(observer, twolink, cfg.control_period, params)
    q, dq, tau, tau_ext = r["q"], r["dq"], r["tau"], r["tau_ext"]
    obs.reset(q[0], dq[0])
    hat = np.empty_like(r["tau_ext_hat"])
    hat[0] = obs.tau_ext_hat
    for k in range(1, len(q)):
        truth = tau_ext[k] if obs.reads_true_torque else None
        hat[k] = obs.update(q[k], dq[k], tau[k - 1], tau_ext=truth)
    assert np.array_equal(hat, r["tau_ext_hat"])


def test_oracle_flag_and_truth_only_to_oracle(twolink):
    """Only the oracle and the true_torque ablation read the true torque; the simulator passes
    it to nothing else and labels runs that used it.
    """
    assert [n for n, cls in OBSERVERS.items() if cls.reads_true_torque] == ["true_torque"]
    cases = [("arbitrary_time", {"rate_source": "oracle"}, True), ("true_torque", {}, True),
             ("arbitrary_time", {"rate_source": "backward_difference"}, False),
             ("arbitrary_time", {"rate_source": "sliding_mode"}, False),
             ("momentum", {}, False), ("none", {}, False)]
    for name, params, oracle in cases:
        obs = make_observer(name, twolink, 1e-4, params)
        assert obs.reads_true_torque is oracle
        cfg = SimulationConfig(robot="twolink", duration=0.01, observer=name,
                               observer_params=params)
        sim = build_simulator(cfg, model=twolink)
        seen = []
        original = sim.observer.step

        def spy(q, dq, tau_prev, M, C, G, tau_ext, _orig=original, _seen=seen):
            _seen.append(tau_ext is not None)
            return _orig(q, dq, tau_prev, M, C, G, tau_ext)

        sim.observer.step = spy
        r = sim.run()
        assert seen and all(s is oracle for s in seen), (name, params)
        assert r.metadata["observer"]["oracle"] is oracle
        assert r.metadata["observer"]["params"] == obs.params.to_dict()


def test_oracle_without_truth_refuses(twolink):
    obs = make_observer("arbitrary_time", twolink, 1e-4, {"rate_source": "oracle"})
    obs.reset(np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match="true external torque"):
        obs.update(np.zeros(2), np.zeros(2), np.zeros(2))


def test_no_observer_is_zero():
    r = simulate(HOLD, observer="none", duration=0.05)
    assert np.array_equal(r["tau_ext_hat"], np.zeros_like(r["tau_ext_hat"]))


def _gain_target(obs) -> float:
    """αo at δo = 0 (Eq. 13): ‖ū‖/a_o + ε_o."""
    return float(np.linalg.norm(obs.signals["u_bar"]) / obs.params.a_o + obs.params.eps_o)


@pytest.mark.parametrize("implicit", [False, True])
def test_gain_update_explicit_steps_past_the_target_implicit_lands_on_it(twolink, implicit):
    """Eq. (10) with a large second layer (r_o = 2e4, h βo = 2 N m/s per step, as after a
    long run): explicit Euler moves αo by h βo whatever δo, so it chatters around its target
    by ±h βo; the implicit update lands on δo = 0 once a step reaches it. The compiled step
    and its numpy twin agree on both (1e-12).
    """
    h = 1e-4
    obs, twin = (make_observer("arbitrary_time", twolink, h,
                               {"implicit_gain_update": implicit}) for _ in range(2))
    q, dq = np.array([0.3, -0.2]), np.zeros(2)  # at rest, gravity compensated ...
    terms = twolink.terms(q, dq)
    obs.reset(q, dq, terms)
    obs.signals["r_o"][:] = 2e4
    offsets: list[float] = []
    steps: list[float] = []
    alphas: list[float] = []
    for k in range(50):
        twin.signals.data[:] = obs.signals.data
        twin.source.state[:] = obs.source.state
        tau = terms.G + np.array([0.1, 0.05]) * math.sin(30 * k * h)  # ... plus a small push
        obs.step(q, dq, tau, terms.M, terms.C, terms.G, None)
        twin.reference_step(q, dq, tau, terms.M, terms.C, terms.G, None)
        np.testing.assert_allclose(twin.signals.data, obs.signals.data, rtol=0,
                                   atol=1e-12 * max(1.0, np.abs(obs.signals.data).max()))
        offsets.append(float(obs.signals["alpha_o"][0]) - _gain_target(obs))
        steps.append(h * (obs.params.beta_od + float(obs.signals["r_o"][0])))
        alphas.append(float(obs.signals["alpha_o"][0]))
    if implicit:  # on the target from the first step that reaches it
        assert np.abs(offsets[10:]).max() < 1e-9
    else:  # a full step h βo (about 2) every period, or down to the clamp at 0
        moved, after = np.abs(np.diff(alphas[10:])), np.array(alphas[11:])
        assert np.all(np.isclose(moved, steps[11:], rtol=1e-9, atol=0) | (after == 0.0))
        assert np.mean(np.abs(offsets[10:])) > 0.5  # never resting on the target


@pytest.mark.parametrize("implicit", [False, True])
def test_injection_explicit_chatters_implicit_lands_on_the_residual(twolink, implicit):
    """Eq. (8)'s sign term under a constant push at rest (T_o1 = T_o2 = 0.01 s so that the
    estimate converges within the 0.1 s run): explicit Euler steps v_F by h αo every period,
    so the estimate chatters around τ_ext by about αo h; the implicit step lands v_F on
    τ_raw (= τ_ext exactly here: the momentum is constant) once a step reaches it. The
    compiled step and its numpy twin agree on both (1e-12).
    """
    h = 1e-4
    params = {"implicit_injection": implicit, "T_o1": 0.01, "T_o2": 0.01}
    obs, twin = (make_observer("arbitrary_time", twolink, h, params) for _ in range(2))
    q, dq = np.array([0.3, -0.2]), np.zeros(2)
    terms = twolink.terms(q, dq)
    obs.reset(q, dq, terms)
    push = np.array([0.4, -0.25])
    tau = terms.G - push  # held at rest: tau_ext = G - tau = push
    errors, chatter = [], []
    for _ in range(1000):
        twin.signals.data[:] = obs.signals.data
        twin.source.state[:] = obs.source.state
        obs.step(q, dq, tau, terms.M, terms.C, terms.G, None)
        twin.reference_step(q, dq, tau, terms.M, terms.C, terms.G, None)
        np.testing.assert_allclose(twin.signals.data, obs.signals.data, rtol=0,
                                   atol=1e-12 * max(1.0, np.abs(obs.signals.data).max()))
        errors.append(np.abs(obs.signals["tau_ext_hat"] - push).max())
        chatter.append(h * float(obs.signals["alpha_o"][0]))
    late, step = np.array(errors[-300:]), np.array(chatter[-300:])
    if implicit:
        assert late.max() < 1e-12
    else:
        assert late.max() > 0.3 * step.min() > 0


def test_injection_implicit_step_is_the_explicit_one_while_reaching(twolink):
    """While one step h αo cannot reach s_o = 0 (the reaching phase) the implicit step of
    Eq. (8) is the explicit one, bit for bit (paper-notes §13).
    """
    h = 1e-4
    obs = {implicit: make_observer("arbitrary_time", twolink, h, {"implicit_injection": implicit})
           for implicit in (False, True)}
    q, dq = np.array([0.3, -0.2]), np.zeros(2)
    terms = twolink.terms(q, dq)
    tau = terms.G - np.array([20.0, -8.0])  # a 20 N m push: far from sliding for many steps
    for o in obs.values():
        o.reset(q, dq, terms)
    for _ in range(200):
        for o in obs.values():
            o.step(q, dq, tau, terms.M, terms.C, terms.G, None)
        s_o, alpha = obs[True].signals["s_o"], obs[True].signals["alpha_o"][0]
        assert np.all(np.abs(s_o) > 10 * h * alpha)  # still reaching
        assert np.array_equal(obs[True].signals.data, obs[False].signals.data)
