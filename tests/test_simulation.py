"""The closed-loop runner: divergence detection, save/load, determinism, limits, noise, Ctrl-C."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arbitrary_time.config import SimulationConfig
from arbitrary_time.exceptions import ConfigError, SimulationDiverged, SimulationInterrupted
from arbitrary_time.results import SimulationResult
from arbitrary_time.simulation import DIVERGENCE_LIMIT, build_simulator, simulate
from arbitrary_time.testing import Fault

H = 1e-4
SHORT = SimulationConfig(robot="twolink", duration=0.05, record_every=1)  # 500 steps
PAPER = SimulationConfig(robot="twolink", reference="paper", q0=(3 * math.pi / 4, math.pi / 4),
                         environment_params={"qe": [0, 0], "sign": "paper"}, duration=0.05,
                         record_every=1)
K = 137  # the faulty step


def _index(sim, target, signal):
    block = {"observer": sim.observer, "controller": sim.controller,
             "admittance": sim.admittance}[target]
    return block.signals.slices[signal].start


# (target, index or (block, signal) of persistent state, expected variable prefix)
FAULTS = [
    ("q", 0, "q"), ("q", 1, "q"), ("dq", 1, "dq"),
    ("tau", 0, "observer."),  # the torque of the period just ended feeds the observer
    ("tau_ext", 1, "tau_ext"),
    ("observer", "tau_ext_hat", "observer.tau_ext_hat"),  # v_F, an integrator state
    ("observer", "alpha_o", "observer."),  # reaches tau_ext_hat in the same update
    ("admittance", "z", "admittance."),
]


@pytest.mark.parametrize("target,where,prefix", FAULTS)
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 2 * DIVERGENCE_LIMIT])
def test_fault_raises_at_its_step_with_earlier_steps_kept(twolink, tmp_path, target, where,
                                                          prefix, value):
    sim = build_simulator(SHORT, model=twolink)
    index = where if isinstance(where, int) else _index(sim, target, where)
    with pytest.raises(SimulationDiverged) as info:
        sim.run(faults=[Fault(K, target, index, value)])
    exc = info.value
    assert exc.step == K
    assert exc.time == pytest.approx(K * H, abs=1e-15)
    assert exc.variable.startswith(prefix), exc.variable
    if prefix in ("q", "dq", "tau_ext"):
        assert exc.variable == prefix and exc.index == index
        assert exc.value == value or (math.isnan(value) and math.isnan(exc.value))
    r = exc.result
    assert r.status == "diverged"
    assert r.n_samples == K  # exactly the steps before the fault
    assert r.metadata["steps_completed"] == K
    np.testing.assert_allclose(r.t, np.arange(K) * H, atol=1e-15)
    for key in r.keys():
        assert np.all(np.isfinite(r[key])), key
    loaded = SimulationResult.load(r.save(tmp_path / "diverged"))
    assert loaded.status == "diverged" and loaded.n_samples == K


def test_fault_at_first_step_and_below_limit(twolink):
    with pytest.raises(SimulationDiverged) as info:
        simulate(SHORT, model=twolink, faults=[Fault(0, "dq", 0, -1e11)])
    assert info.value.step == 0 and info.value.result.n_samples == 0
    # 1e10 itself is allowed (the check is |x| <= 1e10); a value in range changes nothing
    # else: the run completes.
    r = simulate(SHORT, model=twolink, faults=[Fault(K, "observer", 7, 5.0)])
    assert r.status == "completed"
    with pytest.raises(ConfigError, match="fault target"):
        simulate(SHORT, model=twolink, faults=[Fault(3, "bogus")])
    sim = build_simulator(SHORT, model=twolink)
    k1 = sim.controller.signals.slices["k1"].start  # a constant: out of a fault's reach
    with pytest.raises(ConfigError, match="non-constant"):
        sim.run(faults=[Fault(3, "controller", k1, math.nan)])


def test_diverged_result_matches_completed_prefix(twolink):
    """The steps kept before a fault are the ones a clean run computes."""
    clean = simulate(SHORT, model=twolink)
    with pytest.raises(SimulationDiverged) as info:
        simulate(SHORT, model=twolink, faults=[Fault(K, "q", 0)])
    part = info.value.result
    for key in part.keys():
        assert np.array_equal(part[key], clean[key][:K]), key


# --- persistence and determinism -----------------------------------------------------------
def test_save_load_bit_for_bit(twolink, tmp_path):
    r = simulate(PAPER, model=twolink, noise_q=1e-4, seed=5)
    loaded = SimulationResult.load(r.save(tmp_path / "run"))
    assert set(loaded.keys()) == set(r.keys())
    for key in r.keys():
        a, b = r[key], loaded[key]
        assert a.dtype == b.dtype and a.shape == b.shape, key
        assert a.tobytes() == b.tobytes(), key
    assert loaded.metadata == r.metadata
    assert loaded.status == "completed"


def test_same_configuration_gives_byte_identical_npz(twolink, tmp_path):
    cfg = PAPER.replace(noise_q=1e-4, noise_dq=1e-3, seed=11, record_every=3)
    a = simulate(cfg, model=twolink).save(tmp_path / "a")
    b = simulate(cfg).save(tmp_path / "b")  # a freshly loaded model too
    assert (a / "result.npz").read_bytes() == (b / "result.npz").read_bytes()


# --- torque limits --------------------------------------------------------------------------
@pytest.mark.parametrize("limit", [(20.0,), (50.0, 5.0)])
def test_torque_limits_saturate_and_count(twolink, limit):
    """The paper's start needs ~300 N m; clipped torques sit exactly at the limit and the
    count of saturated control steps equals the recorded rows that touch it.
    """
    r = simulate(PAPER, model=twolink, torque_limit=limit)
    lim = np.broadcast_to(np.array(limit), (2,))
    tau = r["tau"]
    assert np.all(np.abs(tau) <= lim)
    hit = np.any(np.abs(tau) == lim, axis=1)
    assert hit.sum() > 0
    assert r.metadata["saturated_steps"] == int(hit.sum())


def test_urdf_torque_limit_and_none(twolink):
    r = simulate(PAPER, model=twolink, torque_limit="urdf")  # 1000 N m: never reached
    assert r.metadata["saturated_steps"] == 0
    free = simulate(PAPER, model=twolink)
    assert np.array_equal(r["tau"], free["tau"])
    assert np.abs(free["tau"]).max() > 100  # the unsaturated start is ~300 N m
    with pytest.raises(ConfigError):
        simulate(PAPER, model=twolink, torque_limit=(1.0, 2.0, 3.0))


# --- sensor noise ---------------------------------------------------------------------------
def _measured(sim):
    """Run and return the (q, dq) the controller was given at each step."""
    seen_q, seen_dq = [], []
    original = sim.controller.step

    def spy(q, dq, *args, **kw):
        seen_q.append(np.array(q))
        seen_dq.append(np.array(dq))
        return original(q, dq, *args, **kw)

    sim.controller.step = spy
    r = sim.run()
    return r, np.array(seen_q), np.array(seen_dq)


def test_sensor_noise_is_seeded_and_has_its_std(twolink):
    """Measured = true + N(0, sigma^2) per joint; 2000 steps x 2 joints: the sample std is
    within 5 % (about 4.5 standard errors) and the mean within 4 standard errors of 0.

    sigma_dq = 1e-3 rad/s: at 1e-2 the default backward-difference observer (which divides
    the momentum noise by h = 1e-4, so tau_raw carries ~140 N m of noise) diverges within
    4 ms.
    """
    sq, sdq = 1e-3, 1e-3
    cfg = SHORT.replace(duration=0.2, noise_q=sq, noise_dq=sdq, seed=3)
    r, mq, mdq = _measured(build_simulator(cfg, model=twolink))
    nq, ndq = mq - r["q"], mdq - r["dq"]
    for noise, sigma in ((nq, sq), (ndq, sdq)):
        assert noise.std() == pytest.approx(sigma, rel=0.05)
        assert abs(noise.mean()) < 4 * sigma / math.sqrt(noise.size)
    again = simulate(cfg, model=twolink)
    for key in r.keys():
        assert np.array_equal(r[key], again[key]), key
    other = simulate(cfg.replace(seed=4), model=twolink)
    assert not np.array_equal(r["q"], other["q"])
    clean = simulate(cfg.replace(noise_q=0.0, noise_dq=0.0), model=twolink)
    assert not np.array_equal(r["q"], clean["q"])
    assert np.array_equal(clean["q"], simulate(cfg.replace(noise_q=0.0, noise_dq=0.0,
                                                           seed=99), model=twolink)["q"])


def test_noise_on_continuous_joint_stays_on_manifold(twolink_continuous):
    cfg = SimulationConfig(robot="twolink_continuous", duration=0.02, record_every=1,
                           noise_q=1e-3, seed=1)
    r, mq, _ = _measured(build_simulator(cfg, model=twolink_continuous))
    np.testing.assert_allclose(mq[:, 0] ** 2 + mq[:, 1] ** 2, 1.0, atol=1e-14)
    d = np.array([twolink_continuous.difference(a, b) for a, b in zip(mq, r["q"])])
    assert d.std() == pytest.approx(1e-3, rel=0.1)  # 400 samples: ~3.5 % standard error


# --- interruption ---------------------------------------------------------------------------
def test_keyboard_interrupt_keeps_partial_result(twolink, tmp_path):
    calls = []

    def progress(k, n):
        calls.append((k, n))
        if k >= 100:
            raise KeyboardInterrupt

    with pytest.raises(SimulationInterrupted) as info:
        simulate(SHORT, model=twolink, progress=progress)
    exc = info.value
    k_stop = calls[-1][0]
    assert k_stop >= 100 and all(n == 500 for _, n in calls)
    r = exc.result
    assert r.status == "interrupted"
    # progress(k) runs after step k is recorded: steps 0..k are kept
    assert r.n_samples == k_stop + 1
    assert "step" in exc.where
    clean = simulate(SHORT, model=twolink)
    for key in r.keys():
        assert np.array_equal(r[key], clean[key][: k_stop + 1]), key
    loaded = SimulationResult.load(r.save(tmp_path / "partial"))
    assert loaded.status == "interrupted"


def test_progress_reaches_the_end(twolink):
    calls = []
    simulate(SHORT, model=twolink, progress=lambda k, n: calls.append((k, n)))
    assert calls[0] == (0, 500) and calls[-1] == (500, 500)
    assert 150 <= len(calls) <= 260  # "about 200 times per run"


def test_steps_completed_counts_steps_not_samples(twolink):
    # 2,000 steps recorded one in 10: the last sample is step 1,990, but 2,000 steps ran
    r = simulate(SimulationConfig(duration=0.2, record_every=10), model=twolink)
    assert r.metadata["steps"] == 2000 and r.metadata["steps_completed"] == 2000
    assert r.n_samples == 200


def test_a_model_must_match_the_configured_robot(twolink, panda):
    with pytest.raises(ConfigError, match="names robot 'twolink' but the model passed is"):
        simulate(SimulationConfig(robot="twolink", duration=0.01), model=panda)
    same_file = SimulationConfig(robot=str(twolink.urdf_path), duration=0.001)
    assert simulate(same_file, model=twolink).status == "completed"  # a path to the same URDF


def test_metadata_records_where_the_code_came_from(twolink):
    from arbitrary_time.provenance import provenance

    meta = simulate(SimulationConfig(duration=0.001), model=twolink).metadata
    assert meta["provenance"] == provenance()
    assert meta["git_revision"] == meta["provenance"]["git_revision"]
    assert meta["provenance"]["source"] in ("checkout", "build", "unknown")


def test_signals_keep_constants_apart(twolink):
    """Constants (gain vectors) sit after the state: a reset keeps them and the divergence
    check does not scan them; state, outputs and scratch are cleared and checked.
    """
    from arbitrary_time.controllers import AdmittanceModel, make_controller
    from arbitrary_time.signals import Signals

    sig = Signals([("gain", 2, False, "constant"), ("x", 3, True), ("y", 1, False, "scratch")])
    assert sig.slices["gain"] == slice(4, 6) and sig.recorded == ["x"]
    sig.data[:] = 7.0
    sig.clear()
    assert np.all(sig["x"] == 0) and np.all(sig["y"] == 0) and np.all(sig["gain"] == 7.0)
    assert sig.checked.size == 4
    ctrl = make_controller("arbitrary_time", twolink, H)
    k1 = ctrl.signals["k1"].copy()
    ctrl.signals.data[:] = 1.0
    ctrl.reset()
    np.testing.assert_array_equal(ctrl.signals["k1"], 1.0)  # reset never rewrites constants
    assert not np.any(ctrl.signals.checked)
    assert np.all(k1 > 0) and ctrl.signals.kinds["k1"] == "constant"
    adm = AdmittanceModel(twolink, H)
    adm.reset()
    np.testing.assert_array_equal(adm.signals["Kd"], 100.0)
