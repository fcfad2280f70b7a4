"""Plant integration: convergence order, energy, manifold arms, plant step and zero-order hold."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from arbitrary_time.config import SimulationConfig
from arbitrary_time.controllers import AdmittanceModel, Controller
from arbitrary_time.environments import make_environment
from arbitrary_time.exceptions import ConfigError, ParameterError
from arbitrary_time.integrators import Plant, substeps
from arbitrary_time.observers import make_observer
from arbitrary_time.references import make_reference
from arbitrary_time.simulation import Simulator, simulate

T_END = 0.5  # [s]


def initial_state(model):
    """A generic passive start: off the equilibria, moving (same angles on both 2-link arms)."""
    if model.name == "panda":
        return model.home() + 0.1, 0.3 * np.ones(model.nv)
    q = model.integrate(model.neutral(), np.array([0.3, -0.5]))
    return q, np.array([0.5, -1.0])


def passive(model, method, dt, horizon=T_END, env="none", params=None):
    """(q, v) after ``horizon`` of the plant alone under zero torque."""
    plant = Plant(model, make_environment(env, model, params), method, dt)
    q, v = initial_state(model)
    q, v = q.copy(), v.copy()
    plant.step(0.0, q, v, np.zeros(model.nv), int(round(horizon / dt)))
    return q, v


def state_error(model, a, b):
    return float(np.linalg.norm(model.difference(a[0], b[0])) + np.linalg.norm(a[1] - b[1]))


@pytest.mark.parametrize("robot", ["twolink", "panda", "twolink_continuous"])
def test_rk4_is_fourth_order(request, robot):
    """Global error at 0.5 s falls ~16x per halving of dt (measured 15.6-16.5).

    Reference: RK4 at dt = 1.25e-4, whose own error is (1/8)^4 = 2.4e-4 of the finest one.
    Accepted ratio 13-19 (order 3.7-4.2).
    """
    model = request.getfixturevalue(robot)
    ref = passive(model, "rk4", 1.25e-4)
    errs = [state_error(model, passive(model, "rk4", dt), ref) for dt in (4e-3, 2e-3, 1e-3)]
    for a, b in zip(errs, errs[1:]):
        assert 13.0 < a / b < 19.0, errs


@pytest.mark.parametrize("robot", ["twolink", "panda", "twolink_continuous"])
def test_semi_implicit_euler_is_first_order(request, robot):
    """Semi-implicit Euler: error ratio ~2 per halving (measured 2.00-2.04); accepted 1.8-2.2.
    Reference: RK4 at 3.125e-5 (error ~1e-14, negligible).
    """
    model = request.getfixturevalue(robot)
    ref = passive(model, "rk4", 3.125e-5)
    errs = [state_error(model, passive(model, "semi_implicit_euler", dt), ref)
            for dt in (1e-3, 5e-4, 2.5e-4)]
    for a, b in zip(errs, errs[1:]):
        assert 1.8 < a / b < 2.2, errs


def energy(model, data, q, v):
    """Kinetic 1/2 v^T M v plus Pinocchio's potential energy [J]."""
    M = pin.crba(model.model, data, q)
    return 0.5 * float(v @ M @ v) + float(pin.computePotentialEnergy(model.model, data, q))


@pytest.mark.parametrize("robot", ["twolink", "panda"])
def test_passive_arm_conserves_energy(request, robot):
    """Undamped, unactuated, no contact: total energy is constant over 2 s up to RK4's error.

    Measured max drift at dt = 1e-3: 7.6e-10 J (twolink, E = 3.5 J) and 1.2e-5 J (panda,
    E = 87 J; the falling wrist reaches 73 rad/s). We allow 1e-6 of the energy scale
    (1 J + |E0| + kinetic at start) and require the drift to fall > 12x when dt halves
    (measured 15.6 and 15.9: the O(dt^4) of RK4, not a modelling leak).
    """
    model = request.getfixturevalue(robot)
    data = model.model.createData()
    drifts = []
    for dt in (1e-3, 5e-4):
        plant = Plant(model, make_environment("none", model), "rk4", dt)
        q, v = (x.copy() for x in initial_state(model))
        e0 = energy(model, data, q, v)
        scale = 1.0 + abs(e0) + 0.5 * float(v @ pin.crba(model.model, data, q) @ v)
        drift = 0.0
        for k in range(int(round(2.0 / dt))):
            plant.step(k * dt, q, v, np.zeros(model.nv), 1)
            drift = max(drift, abs(energy(model, data, q, v) - e0))
        drifts.append(drift)
    assert drifts[0] < 1e-6 * scale, (drifts, scale)
    assert drifts[0] / drifts[1] > 12.0, drifts


@pytest.mark.parametrize("method", ["rk4", "semi_implicit_euler"])
def test_continuous_joint_integrates_like_revolute_twin(twolink, twolink_continuous, method):
    """Same dynamics, different configuration spaces: (q1, q2) vs (cos q1, sin q1, q2).

    The continuous arm's RK4 moves on the circle with pin.integrate, an exact rotation, so
    the angles agree to rounding over 1 s (1e-10 rad allows ~1e4 steps of eps growth).
    """
    dt = 1e-3
    a = passive(twolink, method, dt, horizon=1.0)
    b = passive(twolink_continuous, method, dt, horizon=1.0)
    angle = math.atan2(b[0][1], b[0][0])
    assert abs(math.remainder(a[0][0] - angle, 2 * math.pi)) < 1e-10
    assert abs(a[0][1] - b[0][2]) < 1e-10
    np.testing.assert_allclose(a[1], b[1], atol=1e-9)
    assert b[0][0] ** 2 + b[0][1] ** 2 == pytest.approx(1.0, abs=1e-14)


@pytest.mark.parametrize("env,params", [("joint_spring", {"qe": [0.0, 0.0], "sign": "paper"}),
                                        ("torque", {"profile": "impulse", "t0": 0.003,
                                                    "width": 0.004}),
                                        ("none", {})])
def test_compiled_rk4_matches_generic_rk4(twolink, env, params):
    """The compiled RK4 (kernel environments, vector-space arms) equals the Python RK4 that
    calls env.torque at each stage, to rounding.
    """
    dt = 1e-3
    q0, v0 = initial_state(twolink)
    q0 = q0 + 0.4
    tau = np.array([1.0, -0.5])
    plant = Plant(twolink, make_environment(env, twolink, params), "rk4", dt)
    qa, va, qb, vb = q0.copy(), v0.copy(), q0.copy(), v0.copy()
    for k in range(20):
        plant._rk4_compiled(k * dt, qa, va, tau, dt, (k + 1) * dt, np.zeros(2))
        plant._rk4(k * dt, qb, vb, tau, dt)
    np.testing.assert_allclose(qa, qb, rtol=0, atol=1e-13)
    np.testing.assert_allclose(va, vb, rtol=0, atol=1e-12)


# --- plant step vs control period ---------------------------------------------------------
def test_substeps():
    assert substeps(1e-3, None) == 1
    assert substeps(1e-3, 1e-3) == 1
    assert substeps(1e-3, 2.5e-4) == 4
    assert substeps(1e-4, 1e-5) == 10  # 1e-4 / 1e-5 is 9.999999999999998 in floating point
    for h, dt in ((1e-3, 3e-4), (1e-4, 3e-5), (1e-4, 2e-4), (1e-3, 7e-4)):
        with pytest.raises(ConfigError, match="whole multiple"):
            substeps(h, dt)
    for bad in (0.0, -1e-4, math.inf, math.nan):
        with pytest.raises(ParameterError):
            substeps(1e-3, bad)
        with pytest.raises(ParameterError):
            substeps(bad, 1e-4)


def test_plant_step_must_divide_control_period(twolink):
    with pytest.raises(ConfigError, match="whole multiple"):
        simulate(robot="twolink", duration=0.01, control_period=1e-4, plant_step=3e-5,
                 model=twolink)
    r = simulate(robot="twolink", duration=0.01, control_period=1e-4, plant_step=2.5e-5,
                 model=twolink)
    assert r.metadata["plant_substeps"] == 4
    with pytest.raises(ConfigError, match="integrator"):
        Plant(twolink, make_environment("none", twolink), "euler", 1e-3)


def _count(q, dq, q_r, dq_r, ddq_r, tau_ext_hat, M, C, G, data, b, c, e1_given):
    data[b[4, 0]] += 1.0
    data[b[0, 0]:b[0, 1]] = 1e-3 * data[b[4, 0]]


class CountingController(Controller):
    """Test law: tau_i = (number of calls so far) * 1e-3 N m; the count is its only state."""

    name = "counting"
    LAYOUT = (*Controller.LAYOUT, "calls")
    kernel = staticmethod(_count)

    def signal_spec(self):
        return [("calls", 1, True)]

    def reference_step(self, q, dq, q_r, dq_r, ddq_r, tau_ext_hat, M, C, G) -> None:
        self.signals["calls"][:] += 1.0
        self.tau[:] = 1e-3 * self.signals["calls"][0]


@pytest.mark.parametrize("plant_step", [1e-4, 5e-5, 2e-5, 1e-5])
def test_zero_order_hold_one_control_call_per_period(twolink, plant_step):
    """The controller runs once per control period, whatever the plant step, and its torque is
    held over every plant substep of that period.
    """
    h, duration = 1e-4, 0.01
    ctrl = CountingController(twolink, h)
    env = make_environment("none", twolink)
    env.kernel = None  # force the generic RK4, which calls acceleration at every stage
    sim = Simulator(twolink, observer=make_observer("none", twolink, h), controller=ctrl,
                    admittance=AdmittanceModel(twolink, h),
                    environment=env, reference=make_reference("sinusoid", twolink),
                    duration=duration, control_period=h, plant_step=plant_step,
                    record_every=1)
    held = []
    original = sim.plant.acceleration

    def spy(t, q, v, tau):
        held.append(tau.copy())
        return original(t, q, v, tau)

    sim.plant.acceleration = spy
    r = sim.run()
    n = sim.n_steps
    assert n == 100
    np.testing.assert_array_equal(r["calls"][:, 0], np.arange(1, n + 1))
    np.testing.assert_array_equal(r["tau"][:, 0], 1e-3 * np.arange(1, n + 1))
    sub = int(round(h / plant_step))
    stages = np.array(held)[:, 0].reshape(n, sub * 4)  # 4 RK4 stages per substep
    np.testing.assert_array_equal(stages, np.repeat(r["tau"][:, :1], sub * 4, axis=1))


def test_semi_implicit_euler_in_closed_loop_is_close_to_rk4(twolink):
    """Both plant integrators at h = 1e-4 give the same closed loop to O(h) (< 1e-4 rad)."""
    cfg = SimulationConfig(robot="twolink", duration=0.3)
    a = simulate(cfg, model=twolink)
    b = simulate(cfg, model=twolink, integrator="semi_implicit_euler")
    assert np.abs(a["q"] - b["q"]).max() < 1e-4
