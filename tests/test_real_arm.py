"""The loop of a real arm (issue #24): drive presets, the velocity chain, sampled-loop steps."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from arbitrary_time import ConfigError, ParameterError, SimulationConfig, simulate
from arbitrary_time.controllers import CONTROLLERS
from arbitrary_time.drive_presets import PRESETS, describe_presets
from arbitrary_time.functions import (
    capped_phi_flow,
    capped_phi_into,
    capped_settling_time_bound,
    euler_stability_radius,
    phi,
    phi_flow_rate_into,
)
from arbitrary_time.observers import OBSERVERS
from arbitrary_time.simulation import build_simulator
from arbitrary_time.velocity_chain import VelocityChain, alpha_beta_gains

SHORT = SimulationConfig(duration=0.05, record_every=1)
ENCODER_20 = {"encoder_counts": 1 << 20, "velocity": "difference"}


# --- presets ------------------------------------------------------------------------------
@pytest.mark.parametrize("sensor", [{}, {"encoder_counts": 4096, "noise_dq": 1e-4, "delay": 1}])
def test_ideal_preset_changes_no_bit(twolink, sensor):
    plain = simulate(SHORT.replace(sensor=sensor), model=twolink)
    ideal = simulate(SHORT.replace(sensor={**sensor, "preset": "ideal"}), model=twolink)
    assert set(plain.keys()) == set(ideal.keys())
    for key in plain.keys():
        np.testing.assert_array_equal(ideal[key], plain[key], err_msg=key)


def test_preset_fills_its_keys_and_explicit_keys_win():
    cfg = SimulationConfig(sensor={"preset": "drive_1khz"})
    assert (cfg.control_period, cfg.plant_step) == (1e-3, 1e-4)
    assert cfg.sensor["encoder_counts"] == 1 << 20 and cfg.sensor["velocity"] == "difference"
    assert cfg.observer_params["rate_source"] == "levant_filtering"
    assert cfg.observer_params["residual_delay"] == 5e-4
    assert cfg.controller_params["zoh_lead"] == 1e-3
    mine = SimulationConfig(sensor={"preset": "drive_500hz", "encoder_counts": 4096},
                            control_period=1e-3, observer_params={"implicit_injection": False})
    assert mine.sensor["encoder_counts"] == 4096 and mine.control_period == 1e-3
    assert mine.plant_step is None and mine.observer_params["implicit_injection"] is False
    assert mine.observer_params["residual_delay"] == 1e-3  # the rest of the preset stays
    again = SimulationConfig.from_mapping(cfg.to_dict())  # a saved run expands to itself
    assert again.to_dict() == cfg.to_dict()
    other = SimulationConfig(sensor={"preset": "drive_1khz"}, observer="momentum")
    assert other.observer_params == {}  # the preset's observer options are the paper's
    with pytest.raises(ParameterError):
        SimulationConfig(sensor={"preset": "drive_2khz"})


def test_every_preset_value_has_its_source_listed():
    lines = "\n".join(describe_presets())
    for name, preset in PRESETS.items():
        assert name in lines
        for key in preset.sensor:
            assert key in preset.sources, (name, key)
    assert "control_period = 0.002" in lines and "docs.universal-robots.com" in lines


def test_differenced_20_bit_encoder_is_refused_before_the_first_step(twolink):
    with pytest.raises(ConfigError) as info:
        build_simulator(SHORT.replace(sensor=ENCODER_20), model=twolink)
    text = str(info.value)
    assert "drive_1khz" in text and "levant_filtering" in text and "diverge" in text
    # what the message names does run (the Levant source; the preset, further below)
    fixed = SHORT.replace(sensor=ENCODER_20, observer_params={"rate_source": "levant_filtering"})
    assert simulate(fixed, model=twolink).status == "completed"


def test_drive_1khz_preset_runs_the_paper_experiment_without_divergence(twolink):
    cfg = SimulationConfig(robot="twolink", reference="paper", q0=(3 * math.pi / 4,
                           math.pi / 4), duration=4.0, environment_params={"sign": "paper"},
                           sensor={"preset": "drive_1khz"})
    r = simulate(cfg, model=twolink)
    e1 = np.linalg.norm(r["q"] - r["q_r"], axis=1)  # the true state
    assert r.status == "completed" and e1[r["t"] >= 3.0].max() < 1e-3


# --- Φ steps for sampled loops ------------------------------------------------------------
@pytest.mark.parametrize("cap", [0.0, 3.0])
@pytest.mark.parametrize("scale", [1e-3, 1.0, 30.0, 3000.0])
def test_exact_flow_rate_puts_x_where_the_ode_is_one_step_later(cap, scale):
    x = np.array([0.3, -0.8, 0.5]) * scale
    h, T, rho = 1e-3, 1.0, 1 / 3

    def rhs(_, y):
        out = phi(y, T, rho)
        if cap:
            capped_phi_into(y, T, rho, cap, out)
        return -out

    ode = solve_ivp(rhs, (0.0, h), x, method="LSODA", rtol=1e-11, atol=1e-14).y[:, -1]
    rate = np.empty(3)
    phi_flow_rate_into(x, h, T, rho, cap, rate)
    # 1e-9 relative: the integrator's tolerance, well above the closed form's rounding
    np.testing.assert_allclose(x - h * rate, ode, rtol=0, atol=1e-9 * np.linalg.norm(x))
    np.testing.assert_allclose(x - h * rate, capped_phi_flow(x, h, T, rho, cap), rtol=0,
                               atol=1e-12 * np.linalg.norm(x))


@pytest.mark.parametrize("v0, cap", [(13.45, 0.0), (1000.0, 3.0), (5.0, 3.0), (1e5, 4.0)])
def test_capped_settling_bound_is_met_with_equality_by_the_exact_flow(v0, cap):
    T, rho, h = 1.5, 1 / 3, 1e-4
    x = np.array([v0, 0.0])
    steps = 0
    while np.linalg.norm(x) > 0 and steps < 10**6:
        x = capped_phi_flow(x, h, T, rho, cap)
        steps += 1
    bound = capped_settling_time_bound(v0, T, rho, cap)
    assert abs(steps * h - bound) <= h  # reaches 0 in the step that contains the bound


def test_euler_stability_radius_separates_contraction_from_growth():
    h, T, rho = 1e-4, 1.0, 1 / 3
    r = euler_stability_radius(h, T, rho)
    assert 1.40e3 < r < 1.42e3  # h e^u = 2 T rho u at u = r^rho ~ 11.2
    for factor, grows in ((0.99, False), (1.01, True)):
        x = np.array([factor * r])
        after = x - h * phi(x, T, rho)
        assert bool(abs(after[0]) > abs(x[0])) is grows


# --- twins of the new options ---------------------------------------------------------------
def _trajectory(model, k, h):
    t = k * h
    phase = np.arange(model.nv) + 1.0
    q = 0.4 * np.sin(3.0 * t * phase + phase)
    dq = 1.2 * np.cos(3.0 * t * phase + phase) * phase
    return q, dq, model.terms(q, dq), 50.0 * np.sin(7.0 * t + phase), 20.0 * np.cos(5 * t * phase)


@pytest.mark.parametrize("params", [{"phi_cap": 2.0}, {"phi_step": "exact", "phi_cap": 2.0},
                                    {"rate_source": "levant_filtering",
                                     "residual_delay": 5e-4}])
def test_observer_options_match_their_twin(twolink, params):
    h = 1e-3
    block, twin = (OBSERVERS["arbitrary_time"](twolink, h, params) for _ in range(2))
    q, dq, terms, _, _ = _trajectory(twolink, 0, h)
    block.reset(q, dq, terms)
    for k in range(1, 100):
        q, dq, terms, tau, tau_ext = _trajectory(twolink, k, h)
        twin.signals.data[:] = block.signals.data
        twin.source.state[:] = block.source.state
        block.step(q, dq, tau, terms.M, terms.C, terms.G, tau_ext)
        twin.reference_step(q, dq, tau, terms.M, terms.C, terms.G, tau_ext)
        scale = max(1.0, float(np.max(np.abs(block.signals.data))))
        np.testing.assert_allclose(twin.signals.data, block.signals.data, rtol=0,
                                   atol=1e-12 * scale, err_msg=f"step {k}")


@pytest.mark.parametrize("params", [{"zoh_lead": 1e-3}, {"phi_step": "exact", "zoh_lead": 5e-4}])
def test_controller_options_match_their_twin(twolink, params):
    h = 1e-3
    block, twin = (CONTROLLERS["arbitrary_time"](twolink, h, params) for _ in range(2))
    for k in range(50):
        q, dq, terms, _, tau_ext = _trajectory(twolink, k, h)
        q_r, dq_r = 0.9 * q, 0.8 * dq
        twin.signals.data[:] = block.signals.data
        block.step(q, dq, q_r, dq_r, 0 * dq, tau_ext, terms.M, terms.C, terms.G)
        twin.reference_step(q, dq, q_r, dq_r, 0 * dq, tau_ext, terms.M, terms.C, terms.G)
        np.testing.assert_allclose(twin.signals.data, block.signals.data, rtol=0,
                                   atol=1e-12 * max(1.0, np.abs(block.signals.data).max()))


def test_zoh_lead_extrapolates_the_estimate(twolink):
    h = 1e-3
    ctrl = CONTROLLERS["arbitrary_time"](twolink, h, {"zoh_lead": h})
    plain = CONTROLLERS["arbitrary_time"](twolink, h)
    q, dq, terms, _, _ = _trajectory(twolink, 3, h)
    for est in (np.array([1.0, 2.0]), np.array([1.5, 1.0])):
        ctrl.step(q, dq, q, dq, 0 * dq, est, terms.M, terms.C, terms.G)
    plain.step(q, dq, q, dq, 0 * dq, np.array([2.0, 0.0]), terms.M, terms.C, terms.G)
    np.testing.assert_allclose(ctrl.tau, plain.tau, rtol=0, atol=1e-12)  # 1.5 + 0.5, 1 - 1


# --- the velocity chain and the drive ------------------------------------------------------
def test_lowpass_chain_tracks_a_ramp_with_its_time_constant():
    h, fc, v = 1e-4, 100.0, 0.7
    chain = VelocityChain("lowpass", 1, h, cutoff=fc)
    for k in range(2000):  # 20 time constants
        out = chain.update(np.array([v * k * h]))
    np.testing.assert_allclose(out, v, rtol=1e-8)
    # on a slow sine the lag is the filter's 1/(2 pi fc) (the difference adds h/2)
    w, n = 2 * math.pi * 2.0, 20000
    est = np.array([chain.update(np.array([math.sin(w * k * h)]))[0] for k in range(n)])
    t = np.arange(n) * h
    lags = np.arange(0, 40) * h
    errors = [np.abs(est[n // 2:] - w * np.cos(w * (t[n // 2:] - d))).max() for d in lags]
    best = lags[int(np.argmin(errors))]
    assert abs(best - (1 / (2 * math.pi * fc) + h / 2)) <= h


def test_kalman_chain_without_noise_is_the_difference():
    assert alpha_beta_gains(1.0, 0.0, 1e-3) == (1.0, 1.0)
    kf = VelocityChain("kalman", 2, 1e-3, accel_std=1.0, noise_std=0.0)
    diff = VelocityChain("difference", 2, 1e-3)
    for k in range(20):
        q = np.array([math.sin(0.1 * k), k * 1e-3])
        np.testing.assert_allclose(kf.update(q), diff.update(q), rtol=0, atol=1e-9)


def test_drive_rate_hands_over_the_latest_quantized_sample_and_quantizes_torque(twolink):
    cfg = SHORT.replace(control_period=1e-3, plant_step=1e-4, duration=0.1,
                        sensor={"encoder_counts": 4096, "velocity": "lowpass",
                                "drive_rate": True, "torque_quantum": 0.5},
                        observer="momentum")
    sim = build_simulator(cfg, model=twolink)
    applied = []
    original = sim.plant.single_step

    def spy(t, q, v, tau, *args):
        applied.append(np.array(tau))
        return original(t, q, v, tau, *args)

    sim.plant.single_step = spy
    r = sim.run()
    step = 2 * math.pi / 4096
    np.testing.assert_allclose(r["q_meas"], step * np.round(r["q"] / step), rtol=0, atol=1e-12)
    applied = np.array(applied)
    assert len(applied) == 10 * 100  # ten plant steps (drive samples) per period
    np.testing.assert_allclose(applied / 0.5, np.round(applied / 0.5), rtol=0, atol=1e-9)
    np.testing.assert_allclose(applied[::10], 0.5 * np.round(r["tau"] / 0.5), rtol=0,
                               atol=1e-12)


@pytest.mark.parametrize("counts, refused", [(1 << 20, False), (1 << 16, True)])
def test_the_refusal_follows_the_bound_at_1_khz(twolink, counts, refused):
    # N = 44 N m (20 bit) and 701 N m (16 bit) against r* = 650 N m at h = 1e-3 s; the 16-bit
    # run diverges at 63 ms without the check (paper-notes §16)
    cfg = SHORT.replace(control_period=1e-3, plant_step=1e-4, reference="paper",
                        q0=(3 * math.pi / 4, math.pi / 4),
                        sensor={"encoder_counts": counts, "velocity": "difference"})
    if refused:
        with pytest.raises(ConfigError, match="701 N m"):
            build_simulator(cfg, model=twolink)
    else:
        build_simulator(cfg, model=twolink)
