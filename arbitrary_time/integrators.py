r"""Fixed-step plant integration with the torque held over the control period (zero-order hold).

The plant is :math:`\ddot q = \mathrm{ABA}(q, \dot q, \tau + \tau_{ext}(t, q, \dot q))`, with the
true environment torque evaluated at every stage. Positions move on the configuration manifold
(:math:`q \oplus \delta`); for the abelian joints of fixed-base URDF arms (revolute, prismatic,
continuous) the RK4 update below is exactly classical RK4 in joint coordinates.
"""

from __future__ import annotations

from typing import Callable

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
def _rk4_velocity(v, v2, v3, v4, a1, a2, a3, a4, dt, dq_out, dv_out) -> None:
    for i in range(v.shape[0]):
        dq_out[i] = dt / 6.0 * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i])
        dv_out[i] = dt / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i])


@njit(cache=True)
def _add(a, b, out) -> None:
    for i in range(a.shape[0]):
        out[i] = a[i] + b[i]


# Workspace rows of the compiled RK4 (vector-space arms, compiled environments).
_QS, _V1, _TEXT, _TOT, _TAU, _ENV, _ACC = 0, 1, 5, 6, 7, 8, 11


@njit(cache=True)
def _rk4_begin(q, v, tau, W, t, kind) -> None:
    """Hold τ, set v1 = v and the total torque at (t, q) for the first stage."""
    n = v.shape[0]
    for i in range(n):
        W[_TAU, i] = tau[i]
        W[_V1, i] = v[i]
    env_kernel_torque(kind, t, q, W[_ENV], W[_ENV + 1], W[_ENV + 2], W[_TEXT])
    for i in range(n):
        W[_TOT, i] = tau[i] + W[_TEXT, i]


@njit(cache=True)
def _rk4_stage(q, v, W, a, c, stage, t, kind) -> None:
    """Stage ``stage`` (2..4): q_s = q + c v_{s-1}, v_s = v + c a_{s-1}, torque at q_s."""
    n = v.shape[0]
    prev = _V1 + stage - 2
    for i in range(n):
        W[_ACC + stage - 2, i] = a[i]
        W[_QS, i] = q[i] + c * W[prev, i]
        W[prev + 1, i] = v[i] + c * a[i]
    env_kernel_torque(kind, t, W[_QS], W[_ENV], W[_ENV + 1], W[_ENV + 2], W[_TEXT])
    for i in range(n):
        W[_TOT, i] = W[_TAU, i] + W[_TEXT, i]


@njit(cache=True)
def _rk4_end(q, v, W, a4, dt, kind, t_next, tau_ext_next) -> None:
    """Combine the stages, then τ_ext at the new state (the next control step's)."""
    for i in range(v.shape[0]):
        q[i] += dt / 6.0 * (W[_V1, i] + 2.0 * W[_V1 + 1, i] + 2.0 * W[_V1 + 2, i]
                            + W[_V1 + 3, i])
        v[i] += dt / 6.0 * (W[_ACC, i] + 2.0 * W[_ACC + 1, i] + 2.0 * W[_ACC + 2, i] + a4[i])
    env_kernel_torque(kind, t_next, q, W[_ENV], W[_ENV + 1], W[_ENV + 2], tau_ext_next)


class Plant:
    """The simulated arm in its environment, stepped in place.

    ``single_step(t, q, v, tau, dt, t_next, tau_ext_next)`` is the one-step method chosen at
    construction (compiled RK4, generic RK4 or semi-implicit Euler).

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
        self._aba = model.aba  # Pinocchio's ABA, or CRBA and a solve for mimic joints
        nv = model.nv
        self._vs = [np.zeros(nv) for _ in range(3)]
        self._dq = np.zeros(nv)
        self._dv = np.zeros(nv)
        self._tau_ext = np.zeros(nv)
        self._tau_total = np.zeros(nv)
        self._scratch = np.zeros(nv)
        kernel = environment.kernel
        #: True when step() also returns τ_ext at the new state (saves the loop one call).
        self.provides_tau_ext = False
        self.single_step: Callable[..., None]
        if method != "rk4":
            self.single_step = self._euler
        elif kernel is not None and model.is_vector_space:
            self.single_step = self._rk4_compiled
            self.provides_tau_ext = True
            self._kind = kernel[0]
            self._W = np.zeros((_ACC + 3, max(nv, 3)))
            for row, values in enumerate(kernel[1:]):
                self._W[_ENV + row, : len(values)] = values
            W = self._W
            self._rows = tuple(W[r, :nv] for r in (_QS, _V1 + 1, _V1 + 2, _V1 + 3, _TOT))
        else:
            self.single_step = self._rk4

    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        r""":math:`\ddot q` [rad/s²] under τ and the environment at (t, q, q̇)."""
        self.environment.torque(t, q, v, self._tau_ext)
        _add(tau, self._tau_ext, self._tau_total)
        return self._aba(self._m, self._d, q, v, self._tau_total)

    def step(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, n: int,
             t_next: float | None = None, tau_ext_next: np.ndarray | None = None) -> None:
        """Advance (q, v) in place by n plant steps with τ held.

        When :attr:`provides_tau_ext` is true and ``tau_ext_next`` is given, it receives the
        environment torque at the new state and time ``t_next`` (default ``t + n dt``).
        """
        dt = self.dt
        out = self._scratch if tau_ext_next is None else tau_ext_next
        t_end = t + n * dt if t_next is None else t_next
        for i in range(n):
            self.single_step(t + i * dt, q, v, tau, dt, t_end, out)

    def _rk4_compiled(self, t, q, v, tau, dt, t_next, tau_ext_next) -> None:
        """RK4 for vector-space arms in compiled environments: 5 kernel calls and 4 ABA."""
        m, d, W, kind, aba = self._m, self._d, self._W, self._kind, self._aba
        qs, v2, v3, v4, tot = self._rows
        h2 = 0.5 * dt
        _rk4_begin(q, v, tau, W, t, kind)
        a = aba(m, d, q, v, tot)
        _rk4_stage(q, v, W, a, h2, 2, t + h2, kind)
        a = aba(m, d, qs, v2, tot)
        _rk4_stage(q, v, W, a, h2, 3, t + h2, kind)
        a = aba(m, d, qs, v3, tot)
        _rk4_stage(q, v, W, a, dt, 4, t + dt, kind)
        a = aba(m, d, qs, v4, tot)
        _rk4_end(q, v, W, a, dt, kind, t_next, tau_ext_next)

    def _euler(self, t, q, v, tau, dt, t_next=None, tau_ext_next=None) -> None:
        a = self.acceleration(t, q, v, tau)
        v += dt * a
        q[:] = pin.integrate(self._m, q, dt * v)

    def _rk4(self, t, q, v, tau, dt, t_next=None, tau_ext_next=None) -> None:
        """RK4 on the manifold (q ⊕ δ by Pinocchio), the environment evaluated in Python."""
        acc, m = self.acceleration, self._m
        v2, v3, v4 = self._vs
        h2 = 0.5 * dt
        a1 = acc(t, q, v, tau)
        v2[:] = v + h2 * a1
        a2 = acc(t + h2, pin.integrate(m, q, h2 * v), v2, tau)
        v3[:] = v + h2 * a2
        a3 = acc(t + h2, pin.integrate(m, q, h2 * v2), v3, tau)
        v4[:] = v + dt * a3
        a4 = acc(t + dt, pin.integrate(m, q, dt * v3), v4, tau)
        _rk4_velocity(v, v2, v3, v4, a1, a2, a3, a4, dt, self._dq, self._dv)
        q[:] = pin.integrate(m, q, self._dq)
        _add(v, self._dv, v)
