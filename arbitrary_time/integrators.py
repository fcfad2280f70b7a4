r"""Fixed-step plant integration with the torque held over the control period (zero-order hold).

The plant is :math:`\ddot q = \mathrm{ABA}(q, \dot q, \tau + \tau_{ext} + \tau_f)`, with the true
environment torque :math:`\tau_{ext}(t, q, \dot q)` and the plant's joint friction
:math:`\tau_f(\dot q)` (see :mod:`arbitrary_time.plant_model`; none by default) evaluated at
every stage. Positions move on the configuration manifold (:math:`q \oplus \delta`); for the
abelian joints of fixed-base URDF arms (revolute, prismatic,
continuous) the RK4 update below is exactly classical RK4 in joint coordinates.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from numba import njit

from .environments import Environment, env_kernel_torque
from .exceptions import ConfigError, ParameterError
from .lazy_import import pin
from .model import RobotModel
from .plant_model import JointFriction, add_friction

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


@njit(inline="always")
def rk4_increment(dt, k1, k2, k3, k4):
    r"""RK4's weighted sum :math:`\frac{dt}{6}(k_1 + 2k_2 + 2k_3 + k_4)` (one element)."""
    return dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@njit(cache=True)
def rk4_combine(k1, k2, k3, k4, dt, out) -> None:
    """:func:`rk4_increment` of every element into ``out``."""
    for i in range(out.shape[0]):
        out[i] = rk4_increment(dt, k1[i], k2[i], k3[i], k4[i])


@njit(cache=True)
def _add(a, b, out) -> None:
    for i in range(a.shape[0]):
        out[i] = a[i] + b[i]


#: rows of the compiled RK4's workspace (vector-space arms, compiled environments): the stage
#: configuration, the four stage velocities and three accelerations, the held and total torque,
#: and the environment's torque and its three parameter rows
RK4_ROWS = ("q_stage", "dq1", "dq2", "dq3", "dq4", "ddq1", "ddq2", "ddq3", "tau", "tau_ext",
            "tau_total", "env_a", "env_b", "env_c")
(Q_STAGE, DQ1, DQ2, DQ3, DQ4, DDQ1, DDQ2, DDQ3, TAU, TAU_EXT, TAU_TOTAL, ENV_A, ENV_B,
 ENV_C) = range(14)
#: per stage 2, 3, 4: (row keeping the previous stage's acceleration, previous velocity row,
#: this stage's velocity row)
STAGE_ROWS = ((DDQ1, DQ1, DQ2), (DDQ2, DQ2, DQ3), (DDQ3, DQ3, DQ4))


@njit(inline="always")
def _environment_into_total(t, q, W, kind) -> None:
    """τ_ext at (t, q) and the total torque τ + τ_ext held over the stage."""
    env_kernel_torque(kind, t, q, W[ENV_A], W[ENV_B], W[ENV_C], W[TAU_EXT])
    for i in range(W.shape[1]):
        W[TAU_TOTAL, i] = W[TAU, i] + W[TAU_EXT, i]


@njit(cache=True)
def _rk4_begin(q, dq, tau, W, t, kind) -> None:
    """Hold τ, stage 1 at (q, q̇): dq1 = q̇ and the total torque at (t, q)."""
    for i in range(dq.shape[0]):
        W[TAU, i] = tau[i]
        W[DQ1, i] = dq[i]
    _environment_into_total(t, q, W, kind)


@njit(cache=True)
def _rk4_stage(q, dq, W, ddq_prev, c, stage, t, kind) -> None:
    """Stage 2, 3 or 4: keep the previous stage's acceleration, then q_s = q + c dq_prev,
    dq_s = q̇ + c ddq_prev, and the total torque at (t, q_s).
    """
    ddq_row, dq_prev_row, dq_row = STAGE_ROWS[stage - 2]
    for i in range(dq.shape[0]):
        W[ddq_row, i] = ddq_prev[i]
        W[Q_STAGE, i] = q[i] + c * W[dq_prev_row, i]
        W[dq_row, i] = dq[i] + c * ddq_prev[i]
    _environment_into_total(t, W[Q_STAGE], W, kind)


@njit(cache=True)
def _rk4_end(q, dq, W, ddq4, dt, kind, t_next, tau_ext_next) -> None:
    """Combine the stages, then τ_ext at the new state (the next control step's)."""
    for i in range(dq.shape[0]):
        q[i] += rk4_increment(dt, W[DQ1, i], W[DQ2, i], W[DQ3, i], W[DQ4, i])
        dq[i] += rk4_increment(dt, W[DDQ1, i], W[DDQ2, i], W[DDQ3, i], ddq4[i])
    env_kernel_torque(kind, t_next, q, W[ENV_A], W[ENV_B], W[ENV_C], tau_ext_next)


class Plant:
    """The simulated arm in its environment, stepped in place.

    ``single_step(t, q, dq, tau, dt, t_next, tau_ext_next)`` is the one-step method chosen at
    construction (compiled RK4, generic RK4 or semi-implicit Euler).

    Args:
        model: the robot.
        environment: the true external torque.
        method: ``"rk4"`` (default) or ``"semi_implicit_euler"``.
        dt: plant step [s].
        friction: the plant's joint friction (None: none).
    """

    def __init__(self, model: RobotModel, environment: Environment, method: str,
                 dt: float, friction: JointFriction | None = None) -> None:
        if method not in INTEGRATORS:
            raise ConfigError(f"unknown integrator {method!r}; choose from "
                              f"{', '.join(INTEGRATORS)}", "integrator")
        self.model = model
        self.environment = environment
        self.method = method
        self.dt = float(dt)
        self.friction = friction
        self._m = model.model
        self._d = model.model.createData()
        self._aba = model.aba  # Pinocchio's ABA, or CRBA and a solve for mimic joints
        nv = model.nv
        self._dqs = [np.zeros(nv) for _ in range(3)]
        self._q_step = np.zeros(nv)
        self._dq_step = np.zeros(nv)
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
            self.single_step = self._rk4_compiled if friction is None else \
                self._rk4_compiled_friction
            self.provides_tau_ext = True
            self._kind = kernel[0]
            self._W = np.zeros((len(RK4_ROWS), max(nv, 3)))
            for row, values in zip((ENV_A, ENV_B, ENV_C), kernel[1:]):
                self._W[row, : len(values)] = values
            W = self._W
            self._rows = tuple(W[r, :nv] for r in (Q_STAGE, DQ2, DQ3, DQ4, TAU_TOTAL))
        else:
            self.single_step = self._rk4

    def acceleration(self, t: float, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        r""":math:`\ddot q` [rad/s²] under τ and the environment at (t, q, q̇)."""
        self.environment.torque(t, q, dq, self._tau_ext)
        _add(tau, self._tau_ext, self._tau_total)
        if self.friction is not None:
            f = self.friction
            add_friction(dq, f.b, f.fc, f.vs, self._tau_total)
        return self._aba(self._m, self._d, q, dq, self._tau_total)

    def step(self, t: float, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, n: int,
             t_next: float | None = None, tau_ext_next: np.ndarray | None = None) -> None:
        """Advance (q, dq) in place by n plant steps with τ held.

        When :attr:`provides_tau_ext` is true and ``tau_ext_next`` is given, it receives the
        environment torque at the new state and time ``t_next`` (default ``t + n dt``).
        """
        dt = self.dt
        out = self._scratch if tau_ext_next is None else tau_ext_next
        t_end = t + n * dt if t_next is None else t_next
        for i in range(n):
            self.single_step(t + i * dt, q, dq, tau, dt, t_end, out)

    def _rk4_compiled(self, t, q, dq, tau, dt, t_next, tau_ext_next) -> None:
        """RK4 for vector-space arms in compiled environments: 5 kernel calls and 4 ABA."""
        m, d, W, kind, aba = self._m, self._d, self._W, self._kind, self._aba
        q_stage, dq2, dq3, dq4, tau_total = self._rows
        h2 = 0.5 * dt
        _rk4_begin(q, dq, tau, W, t, kind)
        ddq = aba(m, d, q, dq, tau_total)
        _rk4_stage(q, dq, W, ddq, h2, 2, t + h2, kind)
        ddq = aba(m, d, q_stage, dq2, tau_total)
        _rk4_stage(q, dq, W, ddq, h2, 3, t + h2, kind)
        ddq = aba(m, d, q_stage, dq3, tau_total)
        _rk4_stage(q, dq, W, ddq, dt, 4, t + dt, kind)
        ddq = aba(m, d, q_stage, dq4, tau_total)
        _rk4_end(q, dq, W, ddq, dt, kind, t_next, tau_ext_next)

    def _rk4_compiled_friction(self, t, q, dq, tau, dt, t_next, tau_ext_next) -> None:
        """:meth:`_rk4_compiled` with the joint friction added at each stage's velocity."""
        m, d, W, kind, aba = self._m, self._d, self._W, self._kind, self._aba
        q_stage, dq2, dq3, dq4, tau_total = self._rows
        f = self.friction
        assert f is not None  # chosen only with friction
        b, fc, vs = f.b, f.fc, f.vs
        h2 = 0.5 * dt
        _rk4_begin(q, dq, tau, W, t, kind)
        add_friction(dq, b, fc, vs, tau_total)
        ddq = aba(m, d, q, dq, tau_total)
        _rk4_stage(q, dq, W, ddq, h2, 2, t + h2, kind)
        add_friction(dq2, b, fc, vs, tau_total)
        ddq = aba(m, d, q_stage, dq2, tau_total)
        _rk4_stage(q, dq, W, ddq, h2, 3, t + h2, kind)
        add_friction(dq3, b, fc, vs, tau_total)
        ddq = aba(m, d, q_stage, dq3, tau_total)
        _rk4_stage(q, dq, W, ddq, dt, 4, t + dt, kind)
        add_friction(dq4, b, fc, vs, tau_total)
        ddq = aba(m, d, q_stage, dq4, tau_total)
        _rk4_end(q, dq, W, ddq, dt, kind, t_next, tau_ext_next)

    def _euler(self, t, q, dq, tau, dt, t_next=None, tau_ext_next=None) -> None:
        a = self.acceleration(t, q, dq, tau)
        dq += dt * a
        q[:] = pin.integrate(self._m, q, dt * dq)

    def _rk4(self, t, q, dq, tau, dt, t_next=None, tau_ext_next=None) -> None:
        """RK4 on the manifold (q ⊕ δ by Pinocchio), the environment evaluated in Python."""
        acc, m = self.acceleration, self._m
        dq2, dq3, dq4 = self._dqs
        h2 = 0.5 * dt
        ddq1 = acc(t, q, dq, tau)
        dq2[:] = dq + h2 * ddq1
        ddq2 = acc(t + h2, pin.integrate(m, q, h2 * dq), dq2, tau)
        dq3[:] = dq + h2 * ddq2
        ddq3 = acc(t + h2, pin.integrate(m, q, h2 * dq2), dq3, tau)
        dq4[:] = dq + dt * ddq3
        ddq4 = acc(t + dt, pin.integrate(m, q, dt * dq3), dq4, tau)
        rk4_combine(dq, dq2, dq3, dq4, dt, self._q_step)
        rk4_combine(ddq1, ddq2, ddq3, ddq4, dt, self._dq_step)
        q[:] = pin.integrate(m, q, self._q_step)
        _add(dq, self._dq_step, dq)
