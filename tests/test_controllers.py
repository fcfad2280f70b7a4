"""Closed-loop tests of the tracking laws: the paper's settling claims and exact identities."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arbitrary_time.config import SimulationConfig
from arbitrary_time.functions import settling_time_bound
from arbitrary_time.metrics import (
    SWITCH_WINDOW,
    settling_time,
    summarize,
    switch_mask,
    switch_times,
)
from arbitrary_time.simulation import simulate

PAPER = SimulationConfig(robot="twolink", reference="paper", q0=(3 * math.pi / 4, math.pi / 4),
                         environment_params={"qe": [0, 0], "sign": "paper"}, duration=3.2)

# Oracle observer and no environment: tau_ext = 0 and s_o = v_F - 0 starts at 0, so v_F stays
# exactly 0 and the closed loop is the ideal one, s_ec' = -Phi_e2(s_ec) (paper-notes §9).
IDEAL = dict(robot="twolink", environment="none", observer_params={"rate_source": "oracle"},
             record_every=1)


def tracking_error(r) -> np.ndarray:
    return np.linalg.norm(r["q"] - r["q_r"], axis=1)


def force_error(r) -> np.ndarray:
    return np.linalg.norm(r["tau_ext_hat"] - r["tau_ext"], axis=1)


PAPER_HORIZON = 10.0  # [s] the paper's Figs. 2-3; every assertion below covers all of it


@pytest.fixture(scope="module")
def paper_run():
    return simulate(PAPER, duration=PAPER_HORIZON)


def test_paper_twolink_tracking_settles_before_tec1_plus_tec2(paper_run):
    """|q - q_r| < 1e-3 rad before T_ec1 + T_ec2 = 3 s and stays (paper-notes §12: ~1.26 s)."""
    r = paper_run
    t, e = r.t, tracking_error(r)
    assert settling_time(t, e, 1e-3) <= 3.0
    assert e[t >= 3.0].max() < 1e-3
    assert e[t >= 2.0].max() < 1e-5  # measured 1e-6: the error keeps falling after settling


def test_paper_twolink_force_estimate_after_to1_plus_to2(paper_run):
    """|tau_hat - tau_ext| after T_o1 + T_o2 = 2 s, over the whole 10 s horizon.

    The estimate chatters at ~alpha_o h ~ 1e-4. Where a joint crosses q_e (at 2.84, 4.98, 5.72
    and 8.55 s here) the one-sided spring's rate jumps by ke q' (paper-notes §4), which breaks
    the observer's smoothness assumption, and the error spikes for a few ms: measured 1.67e-2
    N m at 5.721 s, 6 ms after the contact re-engages. So the bound is stated in two parts,
    as the paper claims are measured (metrics.SWITCH_WINDOW): outside the 20 ms after each
    switch the error stays below 2e-3 (measured 1.1e-3, 0.01 % of |tau_ext(0)| = 24.8 N m);
    inside those windows it stays below 2.5e-2 (1.5x the measured peak) and is back under
    2e-3 when the window ends. An earlier version of this test ran 3.2 s, which ends before
    the re-engagement, and asserted 2e-3 for everything after 2 s.
    """
    r = paper_run
    t, err = r.t, force_error(r)
    assert t[-1] >= PAPER_HORIZON - 2e-3
    after = t >= 2.0
    windows = switch_mask(r, SWITCH_WINDOW)
    switches = switch_times(r)
    assert np.sum(switches > 2.0) >= 3  # the horizon includes the re-engagements
    assert err[after & ~windows].max() < 2e-3
    assert err[after].max() < 2.5e-2
    for ts in switches[switches > 2.0]:
        k = np.searchsorted(t, ts + SWITCH_WINDOW)
        assert err[k:k + 5].max() < 2e-3, ts
    np.testing.assert_allclose(r["tau_ext"][0], [10 * 3 * math.pi / 4, 10 * math.pi / 4])


def test_paper_twolink_meets_every_designed_bound(paper_run):
    """s_o within T_o2, e_vir within T_o1 + T_o2, s_ec within Lemma 1 from |s_ec(0)|, e1 within
    T_ec1 + T_ec2, each at the bands of metrics.summarize (paper-notes §11 predicts 1.36 s for
    s_ec).
    """
    s = summarize(paper_run)["settling"]
    assert set(s) == {"e1", "s_ec", "force_error", "e_vir"}
    for key, row in s.items():
        assert row["pass"], (key, row)
    assert s["s_ec"]["bound_s"] == pytest.approx(1.36, abs=0.01)


@pytest.mark.parametrize("offset", [0.2, 0.05])
def test_panda_joint_spring_closed_loop(panda, offset):
    """Panda in the paper's joint spring (q_e = home): the same two claims.

    Tracking: |q - q_r| < 1e-3 before 3 s (measured settling 1.51 s at offset 0.2, 1.58 s at
    0.05). Force: < 5e-3 N m after 2 s (measured 2.3e-3 and 2.1e-3; seven joints cross q_e).
    The wrist is very light (dq_7 peaks near 40 rad/s before the observer converges), and
    after convergence the observer's alpha_o h chatter, multiplied by its large M^{-1}, holds
    |s_ec| near 1e-3..3e-3 (Phi_e2(s) = M^{-1} (tau_ext - v_F), paper-notes §9): we bound the
    tail at 1e-2 only. Lemma 1's s_ec bound from |s_ec(0)| (1.12 s) is not met there: the
    1e-3-band settling time is 2.54 s. Every assertion covers the paper's whole 10 s horizon
    (measured over it: max tracking error after 3 s 7.7e-5 rad, force error after 2 s 2.4e-3
    N m, |s_ec| after 2 s 2.9e-3 rad/s, at both offsets).
    """
    r = simulate(SimulationConfig(robot="panda", initial_offset=offset, duration=PAPER_HORIZON,
                                  environment_params={"sign": "paper"}),
                 model=panda)
    t, e = r.t, tracking_error(r)
    assert settling_time(t, e, 1e-3) <= 3.0
    assert e[t >= 3.0].max() < 1e-3
    assert force_error(r)[t >= 2.0].max() < 5e-3
    assert np.linalg.norm(r["s_ec"][t >= 2.0], axis=1).max() < 1e-2


def _lemma1(v0, t, T, rho):
    z = math.exp(-(v0 ** rho)) + t / T
    return np.where(z < 1.0, (-np.log(np.minimum(z, 1.0))) ** (1.0 / rho), 0.0)


def test_ideal_loop_sliding_variable_follows_lemma1():
    """With vF = tau_ext = 0, |s_ec(t)| equals Lemma 1's V(t) up to the O(h) hold error.

    Measured max | |s_ec| - V | = 1.95e-4 at h = 1e-4 and 3.9e-4 at 2e-4 (first order: the
    torque is held over each period while Phi_e2(s) and C q' move). We require < 3e-4 at
    h = 1e-4 and a ratio within [1.7, 2.3] when h doubles, then |s_ec| < 1e-5 after the bound.
    """
    T, rho = 1.5, 1 / 3
    dev = {}
    for h in (1e-4, 2e-4):
        r = simulate(SimulationConfig(duration=1.2, control_period=h, **IDEAL))
        t, s = r.t, np.linalg.norm(r["s_ec"], axis=1)
        assert np.array_equal(r["tau_ext_hat"], np.zeros_like(r["tau_ext_hat"]))
        v = _lemma1(s[0], t, T, rho)
        dev[h] = np.abs(s - v).max()
        bound = settling_time_bound(s[0], T, rho)
        assert s[t >= bound].max() < 1e-5
    assert dev[1e-4] < 3e-4, dev
    assert 1.7 < dev[2e-4] / dev[1e-4] < 2.3, dev


def test_predefined_time_smc_ideal_loop_closed_form():
    """s = e2 + lam e1 obeys s' = -Phi_pt(s) per joint: it enters |s| < b at
    (2 Tc/pi)(atan|s0|^(eta/2) - atan b^(eta/2)) <= Tc. 5 ms slack (50 periods) for the hold
    error; measured difference < 1 ms.
    """
    Tc, eta, b = 1.5, 1 / 3, 1e-3
    r = simulate(SimulationConfig(controller="predefined_time", duration=1.6, **IDEAL))
    t, s = r.t, r["s_ec"]
    s0 = np.abs(s[0])
    assert np.all(s0 > 0.1)
    expected = 2 * Tc / math.pi * (np.arctan(s0 ** (eta / 2)) - math.atan(b ** (eta / 2)))
    for j in range(2):
        measured = settling_time(t, s[:, j], b)
        assert measured is not None and measured <= Tc
        assert measured == pytest.approx(expected[j], abs=5e-3)
    assert np.abs(s[t >= Tc]).max() < 1e-4


def test_predefined_time_smc_paper_setting_within_tc():
    """In the paper's setting (observer converging meanwhile) s_ec still settles within
    T_c = 1.5 s (band 1e-3; measured 0.65 s) and stays there to the end.
    """
    r = simulate(PAPER, controller="predefined_time", duration=1.8)
    s = settling_time(r.t, r["s_ec"], 1e-3)
    assert s is not None and s <= 1.5


def test_computed_torque_pd_exponential_closed_form():
    """Computed-torque PD with kp = 100, kv = 20: e'' + 20 e' + 100 e = 0 per joint, so
    e(t) = (e0 + (e0' + 10 e0) t) exp(-10 t). Tolerance 5e-4 |e0| (measured 1.6e-4 |e0|: the
    O(h) hold error).
    """
    r = simulate(SimulationConfig(controller="computed_torque", duration=1.0, **IDEAL))
    t = r.t[:, None]
    e = r["e1"]
    e0, de0 = e[0], r["dq"][0] - r["dq_r"][0]
    expected = (e0 + (de0 + 10 * e0) * t) * np.exp(-10 * t)
    assert np.abs(e - expected).max() < 5e-4 * np.abs(e0).max()


def test_arbitrary_time_smc_variants_agree():
    """The paper and C1 coefficients differ only inside the band |e1| <= 1e-3 rad.

    paper-notes §9 says the closed-loop difference is below 1e-6 rad; measured, it peaks at
    5.5e-5 rad near t = 1.1 s, when e1_2 enters the band while s_ec is still nonzero, and
    falls to ~1e-6 rad once both joints sit in the band (9e-7 after 1.6 s). We check
    < 1e-4 overall, exact equality before any joint enters the band, and < 2e-6 after 1.6 s.
    """
    a = simulate(PAPER, duration=2.0, record_every=1)
    b = simulate(PAPER, duration=2.0, record_every=1, controller_params={"variant": "c1"})
    t = a.t
    d = np.abs(a["q"] - b["q"]).max(axis=1)
    first_in_band = t[np.argmax((np.abs(a["e1"]) <= 1e-3).any(axis=1))]
    assert np.all(d[t <= first_in_band] == 0.0)
    assert d.max() < 1e-4
    assert d[t >= 1.6].max() < 2e-6
