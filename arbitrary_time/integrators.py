r"""Fixed-step plant integration with the torque held over the control period (zero-order hold).

The plant is :math:`\ddot q = \mathrm{ABA}(q, \dot q, \tau + \tau_{ext}(t, q, \dot q))`, with the
true environment torque evaluated at every stage. Positions move on the configuration manifold
(:math:`q \oplus \delta`); for the abelian joints of fixed-base URDF arms (revolute, prismatic,
continuous) the RK4 update below is exactly classical RK4 in joint coordinates.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numba import njit

from .environments import Environment, env_kernel_torque
from .exceptions import ConfigError, ParameterError
from .model import RobotModel

INTEGRATORS = ("rk4", "semi_implicit_euler")


def substeps(control_period: float, plant_step: float | None) -> int:
    """Plant steps per control period; the period must be a whole multiple of the plant step.

    Raises:
        ParameterError: non-positive or non-finite values.
        ConfigError: the plant step does not divide the control period.
    """
    for name, value in (("control_period", control_period), ("plant_step", plant_step)):
        if value is None and name == "plant_step":
            continue
        if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
            raise ParameterError(name, value, "a finite number > 0 [s]", "simulation")
    if plant_step is None or plant_step == control_period:
        return 1
    ratio = control_period / plant_step
    n = int(round(ratio))
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise ConfigError(f"control_period = {control_period!r} s is not a whole multiple of "
                          f"plant_step = {plant_step!r} s", "simulation.plant_step")
    return n


@njit(cache=True)
def _stage(q, v, vs, a, c, q_out, v_out) -> None:
    for i in range(v.shape[0]):
        q_out[i] = q[i] + c * vs[i]
        v_out[i] = v[i] + c * a[i]


@njit(cache=True)
def _rk4_velocity(v, v2, v3, v4, a1, a2, a3, a4, dt, dq_out, dv_out) -> None:
    for i in range(v.shape[0]):
        dq_out[i] = dt / 6.0 * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i])
        dv_out[i] = dt / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i])


@njit(cache=True)
def _add(a, b, out) -> None:
    for i in range(a.shape[0]):
        out[i] = a[i] + b[i]


@njit(cache=True)
def _stage_torque(q, v, W, a, c, src, dst, t, tau, kind, E) -> None:
    """Stage state and the total torque there, in the workspace W (vector-space arms).

    W rows: 0 stage q, 1-4 stage velocities v1..v4, 5 τ_ext, 6 τ + τ_ext. Writes
    W[0] = q + c W[src], W[dst] = v + c a, then W[6] = τ + τ_ext(t, W[0]) with E = (a, b, c)
    the environment's kernel parameters (c padded to the row length).
    """
    n = v.shape[0]
    for i in range(n):
        W[0, i] = q[i] + c * W[src, i]
        W[dst, i] = v[i] + c * a[i]
    env_kernel_torque(kind, t, W[0], E[0], E[1], E[2], W[5])
    for i in range(n):
        W[6, i] = tau[i] + W[5, i]


@njit(cache=True)
def _rk4_finish(q, v, W, a1, a2, a3, a4, dt) -> None:
    for i in range(v.shape[0]):
        q[i] += dt / 6.0 * (W[1, i] + 2.0 * W[2, i] + 2.0 * W[3, i] + W[4, i])
        v[i] += dt / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i])


class Plant:
    """The simulated arm in its environment, stepped in place.

    Args:
        model: the robot.
        environment: the true external torque.
        method: ``"rk4"`` (default) or ``"semi_implicit_euler"``.
        dt: plant step [s].
    """

    def __init__(self, model: RobotModel, environment: Environment, method: str,
                 dt: float) -> None:
        if method not in INTEGRATORS:
            raise ConfigError(f"unknown integrator {method!r}; choose from "
                              f"{', '.join(INTEGRATORS)}", "integrator")
        self.model = model
        self.environment = environment
        self.method = method
        self.dt = float(dt)
        self._m = model.model
        self._d = model.model.createData()
        nq, nv = model.nq, model.nv
        self._qs = np.zeros(nq)
        self._vs = [np.zeros(nv) for _ in range(4)]
        self._dq = np.zeros(nv)
        self._dv = np.zeros(nv)
        self._tau_ext = np.zeros(nv)
        self._tau_total = np.zeros(nv)
        self._W = np.zeros((7, nv))
        self._rows = (self._W[0], self._W[1], self._W[2], self._W[3], self._W[4], self._W[6])
        kernel = environment.kernel
        if kernel is not None and model.is_vector_space:
            self._kind = kernel[0]
            self._E = np.zeros((3, max(nv, 3)))
            for row, values in enumerate(kernel[1:]):
                self._E[row, : len(values)] = values

    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        r""":math:`\ddot q` [rad/s²] under τ and the environment at (t, q, q̇)."""
        self.environment.torque(t, q, v, self._tau_ext)
        _add(tau, self._tau_ext, self._tau_total)
        return pin.aba(self._m, self._d, q, v, self._tau_total)

    def step(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, n: int) -> None:
        """Advance (q, v) in place by n plant steps with τ held."""
        dt = self.dt
        if self.method != "rk4":
            step = self._euler
        elif self.model.is_vector_space and self.environment.kernel is not None:
            step = self._rk4_compiled
        else:
            step = self._rk4
        for i in range(n):
            step(t + i * dt, q, v, tau, dt)

    def _rk4_compiled(self, t, q, v, tau, dt) -> None:
        """RK4 for vector-space arms in compiled environments: 5 kernel calls and 4 ABA."""
        m, d, W, E, kind = self._m, self._d, self._W, self._E, self._kind
        qs, v1, v2, v3, v4, tot = self._rows
        h2 = 0.5 * dt
        _stage_torque(q, v, W, v, 0.0, 1, 1, t, tau, kind, E)
        a1 = pin.aba(m, d, q, v, tot)
        _stage_torque(q, v, W, a1, h2, 1, 2, t + h2, tau, kind, E)
        a2 = pin.aba(m, d, qs, v2, tot)
        _stage_torque(q, v, W, a2, h2, 2, 3, t + h2, tau, kind, E)
        a3 = pin.aba(m, d, qs, v3, tot)
        _stage_torque(q, v, W, a3, dt, 3, 4, t + dt, tau, kind, E)
        a4 = pin.aba(m, d, qs, v4, tot)
        _rk4_finish(q, v, W, a1, a2, a3, a4, dt)

    def _euler(self, t, q, v, tau, dt) -> None:
        a = self.acceleration(t, q, v, tau)
        v += dt * a
        self._move(q, v, dt, q)

    def _move(self, q, v, dt, out) -> None:
        if self.model.is_vector_space:
            out[:] = q + dt * v
        else:
            out[:] = pin.integrate(self._m, q, dt * v)

    def _rk4(self, t, q, v, tau, dt) -> None:
        acc = self.acceleration
        v2, v3, v4 = self._vs[1], self._vs[2], self._vs[3]
        qs = self._qs
        h2 = 0.5 * dt
        a1 = acc(t, q, v, tau)
        if self.model.is_vector_space:
            _stage(q, v, v, a1, h2, qs, v2)
            a2 = acc(t + h2, qs, v2, tau)
            _stage(q, v, v2, a2, h2, qs, v3)
            a3 = acc(t + h2, qs, v3, tau)
            _stage(q, v, v3, a3, dt, qs, v4)
            a4 = acc(t + dt, qs, v4, tau)
            _rk4_velocity(v, v2, v3, v4, a1, a2, a3, a4, dt, self._dq, self._dv)
            _add(q, self._dq, q)
        else:
            m = self._m
            v2[:] = v + h2 * a1
            a2 = acc(t + h2, pin.integrate(m, q, h2 * v), v2, tau)
            v3[:] = v + h2 * a2
            a3 = acc(t + h2, pin.integrate(m, q, h2 * v2), v3, tau)
            v4[:] = v + dt * a3
            a4 = acc(t + dt, pin.integrate(m, q, dt * v3), v4, tau)
            _rk4_velocity(v, v2, v3, v4, a1, a2, a3, a4, dt, self._dq, self._dv)
            q[:] = pin.integrate(m, q, self._dq)
        _add(v, self._dv, v)
