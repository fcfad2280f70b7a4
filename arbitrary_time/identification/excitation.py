r"""An exciting trajectory: a finite Fourier series per joint (Swevers, Ganseman, Tükel, De
Schutter & Van Brussel, IEEE T-RA 1997), optimized for the condition number of the stacked base
regressor.

.. math::
    \theta_i(t) = c_i + \sum_{l=1}^{L} \frac{a_{il}}{\omega_f l}\sin(\omega_f l t)
    - \frac{b_{il}}{\omega_f l}\cos(\omega_f l t) + d_i,

ω_f = 2π / period. At rest at t = 0 (and so at every period): :math:`\sum_l a_{il} = 0`
(zero velocity) and :math:`\sum_l l\,b_{il} = 0` (zero acceleration) fix :math:`a_{iL}` and
:math:`b_{iL}`; :math:`d_i = \sum_l b_{il}/(\omega_f l)` puts θ(0) at the centre c (the
home posture). Limits are met by construction: each joint's series is scaled so that
:math:`|\theta_i - c_i|` stays within ``margin`` of its position range and :math:`|\dot\theta_i|`
within ``margin`` of its velocity limit; when the URDF gives torque limits, all joints are
scaled down together until the model's torque along the trajectory is within ``margin`` of
them. The free coefficients minimize cond([W_b | F]) on ``samples`` points per period
(L-BFGS-B from a seeded random start).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.optimize

from ..exceptions import ConfigError
from ..model import RobotModel
from .base_parameters import BaseParameters, model_base_parameters
from .recording import configurations
from .regressor import friction_regressor, inertial_regressor

MARGIN = 0.8
"""Fraction of each position range (about the centre), velocity and torque limit used."""
DEFAULT_VELOCITY_LIMIT = 2.0  # [rad/s] when the URDF gives none


@dataclass(frozen=True)
class FourierTrajectory:
    """Coefficients a, b (nv, L), the centre c and offset d (nv,), ω_f [rad/s]."""

    a: np.ndarray
    b: np.ndarray
    center: np.ndarray
    offset: np.ndarray
    omega: float

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """θ, θ̇, θ̈ at times t, each (N, nv)."""
        L = self.a.shape[1]
        w = self.omega * np.arange(1, L + 1)
        s, c = np.sin(np.outer(t, w)), np.cos(np.outer(t, w))
        theta = self.center + self.offset + s @ (self.a / w).T - c @ (self.b / w).T
        dtheta = c @ self.a.T + s @ self.b.T
        ddtheta = -(s * w) @ self.a.T + (c * w) @ self.b.T
        return theta, dtheta, ddtheta


def _complete(free: np.ndarray, nv: int, L: int) -> tuple[np.ndarray, np.ndarray]:
    """a, b (nv, L) from the free coefficients (the last harmonic fixed by rest at t = 0)."""
    x = free.reshape(2, nv, L - 1)
    a = np.concatenate([x[0], -x[0].sum(axis=1, keepdims=True)], axis=1)
    ls = np.arange(1, L)
    b = np.concatenate([x[1], -(x[1] @ ls)[:, None] / L], axis=1)
    return a, b


class Designer:
    """Builds and scores Fourier trajectories for one model."""

    def __init__(self, model: RobotModel, period: float, harmonics: int, samples: int,
                 coulomb_velocity: float) -> None:
        if harmonics < 2:
            raise ConfigError("at least 2 harmonics are needed (the last one is fixed by "
                              "the rest conditions)", "harmonics")
        self.model, self.L, self.nv = model, harmonics, model.nv
        self.omega = 2 * np.pi / period
        self.t = np.linspace(0.0, period, samples, endpoint=False)
        self.vs = coulomb_velocity
        self.base: BaseParameters = model_base_parameters(model)
        self.center = model.difference(model.home(), model.neutral())
        lo, hi = model.lower_limit, model.upper_limit
        span = np.full(self.nv, np.pi)
        if model.is_vector_space:
            finite = np.isfinite(lo) & np.isfinite(hi) & (hi - lo < 1e6)
            room = np.minimum(self.center - lo, hi - self.center)
            span = np.where(finite, room, np.pi)
        if np.any(span <= 0):
            raise ConfigError("the home posture is outside the joint limits", "excite")
        self.position_room = MARGIN * span
        vlim = np.asarray(model.model.velocityLimit, float)
        vlim = np.where((vlim > 0) & np.isfinite(vlim), vlim, DEFAULT_VELOCITY_LIMIT)
        self.velocity_room = MARGIN * vlim
        effort = model.effort_limit
        self.torque_room = MARGIN * effort if np.all(effort > 0) else None

    def trajectory(self, free: np.ndarray) -> FourierTrajectory:
        """The scaled trajectory of free coefficients (limits met, see the module)."""
        a, b = _complete(free, self.nv, self.L)
        raw = FourierTrajectory(a, b, self.center, np.zeros(self.nv), self.omega)
        theta, dtheta, _ = raw.sample(self.t)
        d = (b / (self.omega * np.arange(1, self.L + 1))).sum(axis=1)
        excursion = np.max(np.abs(theta - self.center + d), axis=0)
        speed = np.max(np.abs(dtheta), axis=0)
        scale = np.minimum(self.position_room / np.maximum(excursion, 1e-12),
                           self.velocity_room / np.maximum(speed, 1e-12))[:, None]
        traj = FourierTrajectory(a * scale, b * scale, self.center, d * scale[:, 0],
                                 self.omega)
        if self.torque_room is not None:
            traj = self._within_torque(traj)
        return traj

    def _within_torque(self, traj: FourierTrajectory) -> FourierTrajectory:
        for _ in range(30):
            if np.all(np.max(np.abs(self.torques(traj)), axis=0) <= self.torque_room):
                return traj
            traj = FourierTrajectory(0.9 * traj.a, 0.9 * traj.b, traj.center, 0.9 * traj.offset,
                                     traj.omega)
        raise ConfigError("no trajectory within the URDF's torque limits was found (gravity "
                          "alone exceeds them at the home posture?)", "excite")

    def torques(self, traj: FourierTrajectory) -> np.ndarray:
        """The model's inverse dynamics along the sampled trajectory (N, nv) [N m]."""
        theta, dtheta, ddtheta = traj.sample(self.t)
        q = configurations(self.model, theta)
        m, d = self.model.model, self.model.model.createData()
        return np.array([pin.rnea(m, d, q[k], dtheta[k], ddtheta[k]) for k in range(len(q))])

    def regressor(self, traj: FourierTrajectory) -> np.ndarray:
        """[W_b | F] along the sampled trajectory."""
        theta, dtheta, ddtheta = traj.sample(self.t)
        q = configurations(self.model, theta)
        Y = inertial_regressor(self.model, q, dtheta, ddtheta)
        F = friction_regressor(dtheta, np.tanh(dtheta / self.vs), False)
        n = len(q) * self.nv
        return np.hstack([Y.reshape(n, -1)[:, self.base.independent], F.reshape(n, -1)])

    def condition(self, free: np.ndarray) -> float:
        """cond([W_b | F]) of the scaled trajectory."""
        s = np.linalg.svd(self.regressor(self.trajectory(free)), compute_uv=False)
        return float(s[0] / s[-1]) if s[-1] > 0 else 1e300


def design(model: RobotModel, period: float = 10.0, harmonics: int = 5, samples: int = 120,
           seed: int = 0, iterations: int = 40,
           coulomb_velocity: float = 1e-3) -> tuple[FourierTrajectory, float]:
    """The optimized trajectory and its condition number."""
    designer = Designer(model, period, harmonics, samples, coulomb_velocity)
    rng = np.random.default_rng(seed)
    x0 = rng.normal(size=2 * model.nv * (harmonics - 1))

    def cost(x: np.ndarray) -> float:
        return float(np.log(designer.condition(x)))

    best = scipy.optimize.minimize(cost, x0, method="L-BFGS-B",
                                   options={"maxiter": iterations, "eps": 1e-4})
    traj = designer.trajectory(best.x)
    return traj, float(np.exp(best.fun))
