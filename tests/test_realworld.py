"""The knobs between model and arm reach the truth: [plant], [sensor], actuation, anti-windup."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from arbitrary_time.config import SimulationConfig, load_config_file, to_toml
from arbitrary_time.environments import make_environment
from arbitrary_time.exceptions import ConfigError, ParameterError, SimulationDiverged
from arbitrary_time.integrators import Plant
from arbitrary_time.plant_model import PlantParams, build_plant
from arbitrary_time.simulation import build_simulator, simulate

PAPER = SimulationConfig(reference="paper", q0=(3 * math.pi / 4, math.pi / 4),
                         environment_params={"sign": "paper"})
SHORT = SimulationConfig(duration=0.05, record_every=1)


# --- plant != model ------------------------------------------------------------------------
def test_default_plant_is_the_model_and_an_equal_plant_changes_no_bit(twolink):
    sim = build_simulator(SHORT, model=twolink)
    assert sim.plant_model is twolink and sim.plant.friction is None
    base = sim.run()
    # a plant loaded separately from the same URDF goes through the plant path, same numbers
    same = simulate(SHORT.replace(plant={"urdf": "twolink"}), model=twolink)
    assert same.metadata["plant"]["nominal"] is False
    for key in base.keys():
        assert np.array_equal(base[key], same[key]), key
    meta = base.metadata
    assert meta["plant"]["dynamics_sha256"] == meta["robot"]["dynamics_sha256"]
    heavy = simulate(SHORT.replace(plant={"mass_scale": 1.2}), model=twolink).metadata
    assert heavy["plant"]["dynamics_sha256"] != heavy["robot"]["dynamics_sha256"]
    assert heavy["plant"]["total_mass"] == pytest.approx(1.2 * heavy["robot"]["total_mass"])
    assert heavy["plant"]["params"]["mass_scale"] == [1.2]


def test_plant_parameters_scale_and_shift_the_bodies(twolink):
    plant, friction = build_plant(twolink, PlantParams(mass_scale=(1.5, 0.5),
                                                       inertia_scale=(2.0,),
                                                       com_offset=(0.01, 0.0, 0.0)))
    assert friction is None
    for j, s in ((1, 1.5), (2, 0.5)):
        a, b = twolink.model.inertias[j], plant.model.inertias[j]
        assert b.mass == pytest.approx(s * a.mass)
        np.testing.assert_allclose(b.lever, a.lever + [0.01, 0, 0], atol=1e-15)
        np.testing.assert_allclose(b.inertia, 2.0 * s * a.inertia, rtol=1e-14)
    with pytest.raises(ParameterError):
        build_plant(twolink, PlantParams(mass_scale=(1.0, 1.0, 1.0)))
    with pytest.raises(ConfigError):
        build_plant(twolink, PlantParams(payload_mass=1.0, payload_frame="no_such_frame"))
    with pytest.raises(ConfigError):
        build_plant(twolink, PlantParams(urdf="panda"))


def test_payload_adds_its_gravity_torque(twolink):
    """1 kg at the tool adds J_tool^T (0, 0, m g) to G, at any posture."""
    plant, _ = build_plant(twolink, PlantParams(payload_mass=1.0))
    m, d = twolink.model, twolink.model.createData()
    fid = m.getFrameId("tool")
    for q in (np.array([0.3, -0.7]), np.array([2.0, 1.0])):
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        J = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        extra = J.T @ np.array([0.0, 0.0, 1.0 * twolink.gravity])
        diff = pin.computeGeneralizedGravity(plant.model, plant.model.createData(), q) \
            - pin.computeGeneralizedGravity(m, m.createData(), q)
        np.testing.assert_allclose(diff, extra, atol=1e-12)


@pytest.mark.parametrize("observer", ["arbitrary_time", "momentum"])
def test_mass_error_shows_up_in_the_estimate_as_the_gravity_difference(twolink, observer):
    """Holding still with a plant 20 % heavier than the model: ṗ = 0 and τ = G_plant, so the
    observer (with the model) estimates τ̂ = G_model − G_plant = −0.2 G_model(q). Measured
    at the end of a 3 s hold (transients gone); 1e-4 N m covers the residual motion.
    """
    q_hold = [0.4, 0.3]
    cfg = SimulationConfig(duration=3.0, environment="none", admittance=False,
                           reference="sinusoid", q0=tuple(q_hold),
                           reference_params={"center": q_hold, "amplitude": [0.0]},
                           observer=observer, plant={"mass_scale": 1.2})
    r = simulate(cfg, model=twolink)
    q = r["q"][-1]
    G = pin.computeGeneralizedGravity(twolink.model, twolink.model.createData(), q)
    np.testing.assert_allclose(r["tau_ext_hat"][-1], -0.2 * G, atol=1e-4)
    assert np.abs(G).max() > 5.0  # a real gravity load, not a trivial zero


def _energy(model, q, v):
    d = model.createData()
    return float(0.5 * v @ pin.crba(model, d, q) @ v + pin.computePotentialEnergy(model, d, q))


@pytest.mark.parametrize("compiled", [True, False])
def test_friction_dissipates_energy_at_its_power(twolink, compiled):
    """Unactuated arm with friction: E(t) - E(0) = ∫ q̇·τ_f dt (trapezoid on 1e-4 steps; the
    quadrature's O(h²) error is below 1e-6 of the energy lost).
    """
    plant_model, friction = build_plant(twolink, PlantParams(viscous_friction=(0.5, 0.2),
                                                             coulomb_friction=(0.3,),
                                                             coulomb_velocity=0.01))
    env = make_environment("none", plant_model)
    if not compiled:
        env.kernel = None  # the generic RK4 path
    dt = 1e-4
    plant = Plant(plant_model, env, "rk4", dt, friction)
    q, v = np.array([0.5, -0.4]), np.array([1.0, -2.0])
    e0 = _energy(plant_model.model, q, v)
    work, p_prev = 0.0, friction.power(v)
    tau = np.zeros(2)
    for _ in range(5000):
        plant.step(0.0, q, v, tau, 1)
        p_now = friction.power(v)
        work += 0.5 * dt * (p_prev + p_now)
        p_prev = p_now
    lost = e0 - _energy(plant_model.model, q, v)
    assert lost > 0.1
    assert lost == pytest.approx(-work, rel=1e-6)


def test_friction_is_part_of_the_plant_only(twolink):
    """The controller's model has no friction, the plant does: the estimate sees it as an
    external torque −b q̇ − f_c tanh(q̇/v_s) (there is no other external torque here).
    """
    K, h = 200.0, 1e-4
    cfg = SimulationConfig(duration=2.0, environment="none", record_every=1,
                           plant={"viscous_friction": 2.0, "coulomb_friction": 1.0,
                                  "coulomb_velocity": 0.05}, observer="momentum",
                           observer_params={"gain": K})
    sim = build_simulator(cfg, model=twolink)
    assert sim.plant.friction is not None and sim.plant_model is not twolink
    r = sim.run()
    t, dq = r["t"], r["dq"]
    friction = -2.0 * dq - 1.0 * np.tanh(dq / 0.05)
    lagged = np.zeros_like(friction)  # the observer's first-order lag ṙ = K (τ_f − r)
    for k in range(1, len(t)):
        lagged[k] = lagged[k - 1] + h * K * (friction[k - 1] - lagged[k - 1])
    late = t > 0.5
    err = np.abs(r["tau_ext_hat"][late] - lagged[late]).max()
    assert np.abs(friction[late]).max() > 1.0
    assert err < 0.01 * np.abs(friction[late]).max()


# --- sensors ----------------------------------------------------------------------------------
def test_encoder_quantizes_to_exact_steps(twolink):
    counts = 4096
    r = simulate(SHORT.replace(duration=0.2, sensor={"encoder_counts": counts}), model=twolink)
    step = 2 * math.pi / counts
    qm = r["q_meas"]
    ticks = qm / step  # whole numbers up to the rounding of step * n / step
    np.testing.assert_allclose(ticks, np.round(ticks), rtol=0, atol=1e-9)
    assert np.abs(qm - r["q"]).max() <= step / 2 * (1 + 1e-12)
    jumps = np.abs(np.diff(qm, axis=0))
    nonzero = jumps[jumps > 0]
    assert nonzero.size > 5
    np.testing.assert_allclose(nonzero.min(), step, rtol=1e-12)
    np.testing.assert_allclose(nonzero / step, np.round(nonzero / step), atol=1e-9)


def test_differenced_velocity(twolink):
    h = 1e-4
    # (the default observer diverges here: backward-differencing p of a differenced,
    # quantized q divides the 6e-6 rad encoder step by h twice)
    r = simulate(SHORT.replace(sensor={"encoder_counts": 1 << 20, "velocity": "difference"},
                               observer="momentum"), model=twolink)
    qm, dqm = r["q_meas"], r["dq_meas"]
    np.testing.assert_array_equal(dqm[0], 0.0)
    np.testing.assert_allclose(dqm[1:], (qm[1:] - qm[:-1]) / h, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("k", [1, 3])
def test_measurement_delay_shifts_by_k_samples(twolink, k):
    r = simulate(SHORT.replace(sensor={"delay": k}), model=twolink)
    np.testing.assert_array_equal(r["q_meas"][k:], r["q"][:-k])
    np.testing.assert_array_equal(r["dq_meas"][k:], r["dq"][:-k])
    np.testing.assert_array_equal(r["q_meas"][:k], np.repeat(r["q"][:1], k, axis=0))


@pytest.mark.parametrize("k", [0, 2])
def test_actuation_delay_applies_the_command_of_k_periods_ago(twolink, k):
    sim = build_simulator(SHORT.replace(sensor={"actuation_delay": k}), model=twolink)
    applied = []
    original = sim.plant.single_step

    def spy(t, q, v, tau, *args):
        applied.append(np.array(tau))
        return original(t, q, v, tau, *args)

    sim.plant.single_step = spy
    r = sim.run()
    applied = np.array(applied)
    np.testing.assert_array_equal(applied[k:], r["tau"][:len(applied) - k])
    np.testing.assert_array_equal(applied[:k], 0.0)


def test_seeded_sensor_noise_is_bit_for_bit(twolink):
    cfg = SHORT.replace(sensor={"noise_q": 1e-4, "noise_dq": 1e-3, "encoder_counts": 1 << 16,
                                "velocity": "difference", "delay": 1}, seed=7,
                        observer="momentum")
    a, b = simulate(cfg, model=twolink), simulate(cfg, model=twolink)
    for key in a.keys():
        assert a[key].tobytes() == b[key].tobytes(), key
    assert not np.array_equal(a["q_meas"], simulate(cfg.replace(seed=8), model=twolink)["q_meas"])


def test_old_noise_keys_move_into_the_sensor_section():
    cfg = SimulationConfig(noise_q=1e-4)
    assert cfg.noise_q is None and cfg.sensor["noise_q"] == 1e-4
    assert SimulationConfig.from_mapping(cfg.to_dict()) == cfg
    assert cfg.replace(noise_q=0.0).sensor["noise_q"] == 0.0  # the old key still clears it
    assert SimulationConfig.from_mapping({"noise_dq": 1e-3}).sensor == {"noise_dq": 1e-3}
    with pytest.raises(ConfigError, match="disagree"):
        SimulationConfig.from_mapping({"noise_q": 1e-3, "sensor": {"noise_q": 1e-4}})
    with pytest.raises(ConfigError, match="disagree"):
        SimulationConfig(noise_dq=1e-3, sensor={"noise_dq": 2e-3})
    with pytest.raises(ConfigError):
        SimulationConfig(sensor={"encoder_count": 10})  # typo: unknown key
    with pytest.raises(ParameterError):
        SimulationConfig(plant={"mass_scale": -1.0})


def test_plant_and_sensor_tables_round_trip_through_toml(tmp_path):
    cfg = SimulationConfig(plant={"mass_scale": [1.1, 0.9], "payload_mass": 1.0,
                                  "coulomb_friction": 0.5},
                           sensor={"encoder_counts": 4096, "delay": 2})
    text = to_toml(cfg)
    assert "[plant]" in text and "[sensor]" in text
    path = tmp_path / "run.toml"
    path.write_text(text)
    assert load_config_file(path) == cfg


@pytest.mark.parametrize("h, observer", [(1e-3, "arbitrary_time"), (2e-3, "momentum")])
def test_slow_control_period_with_a_fine_plant_step(twolink, h, observer):
    """Plant at 0.1 ms under a 1 or 2 ms controller: h / 1e-4 RK4 substeps per period, every
    block runs at h. (At 2 ms the paper's observer itself diverges near 0.84 s, its r_o
    running away; that is a result of the study, not a defect of the machinery.)
    """
    cfg = PAPER.replace(duration=1.0, control_period=h, plant_step=1e-4, observer=observer)
    sim = build_simulator(cfg, model=twolink)
    n_sub = int(round(h / 1e-4))
    assert sim.n_sub == n_sub and sim.plant.dt == pytest.approx(1e-4)
    assert sim.observer.h == sim.controller.h == sim.admittance.h == h
    r = sim.run()
    assert r.status == "completed" and len(r["t"]) == int(round(1.0 / h))
    assert r.metadata["plant_substeps"] == n_sub


# --- saturation without wind-up -------------------------------------------------------------
def test_freezing_the_adaptation_under_saturation_stops_the_wind_up(twolink):
    """30 N m cannot hold the arm (gravity needs 39 N m at the start): the arm falls and the
    run diverges either way (measured: at 2.42 s), but without the option αo winds up to
    about 2e4 while with it αo never leaves 0 (every step is saturated).
    """
    cfg = PAPER.replace(duration=3.0, torque_limit=(30.0,))
    peaks = {}
    for freeze in (False, True):
        with pytest.raises(SimulationDiverged) as info:
            simulate(cfg.replace(observer_params={"freeze_on_saturation": freeze}),
                     model=twolink)
        peaks[freeze] = float(info.value.result["alpha_o"].max())
    assert peaks[False] > 1e4
    assert peaks[True] < 1.0


def test_freezing_reduces_the_wind_up_of_a_transient_saturation(twolink):
    """At 50 N m only the start saturates; both runs recover, the frozen one with a lower αo
    peak (measured 420 against 140).
    """
    cfg = PAPER.replace(duration=2.0, torque_limit=(50.0,))
    off = simulate(cfg, model=twolink)
    on = simulate(cfg.replace(observer_params={"freeze_on_saturation": True}), model=twolink)
    assert on["alpha_o"].max() < 0.5 * off["alpha_o"].max()
    assert off.metadata["saturated_steps"] > 0
