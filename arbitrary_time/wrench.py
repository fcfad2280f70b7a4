r"""The wrench at a frame implied by an estimated joint torque.

With :math:`\tau_{ext} = J^T F` at a frame (J its Jacobian in world axes at the frame's origin,
``LOCAL_WORLD_ALIGNED``), the least-squares wrench is :math:`\hat F = (J^T)^+ \hat\tau_{ext}`.
For a J (m × nv) of full row rank, :math:`(J^T)^+ = (J J^T)^{-1} J`; near a singularity the
inverse is damped (damped least squares, variable damping):

.. math::
    \hat F = (J J^T + \lambda^2 I)^{-1} J\,\hat\tau_{ext}, \qquad
    \lambda^2 = \begin{cases} 0 & \sigma_{min} \ge \epsilon \\
                \lambda_{max}^2\,\big(1 - (\sigma_{min}/\epsilon)^2\big) & \sigma_{min} < \epsilon
                \end{cases}

with :math:`\sigma_{min}` the smallest singular value of J. Away from singularities the
estimate is the exact pseudo-inverse; at a singularity the damping is :math:`\lambda_{max}`.
``F`` is the wrench the environment applies *on the tool*: force [N] (m = 3), or force and
moment about the frame origin [N, N m] (m = 6), world axes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from .model import RobotModel
from .signals import Signals

if TYPE_CHECKING:
    import pinocchio as pin
else:
    from .lazy_import import pin

DLS_EPSILON = 0.05  # [m/rad] smallest singular value of J below which damping starts
DLS_LAMBDA_MAX = 0.05  # [m/rad] damping at a singularity


def dls_damping(A: np.ndarray, epsilon: float = DLS_EPSILON,
                lambda_max: float = DLS_LAMBDA_MAX) -> float:
    """λ² of the variable-damping rule above, from :math:`A = J J^T` (σ_min² = its smallest
    eigenvalue; a J with fewer columns than rows is singular, σ_min = 0).
    """
    sigma_min2 = max(float(np.linalg.eigvalsh(A)[0]), 0.0)
    if sigma_min2 >= epsilon ** 2:
        return 0.0
    return lambda_max ** 2 * (1.0 - sigma_min2 / epsilon ** 2)


def dls_inverse(J: np.ndarray, epsilon: float = DLS_EPSILON,
                lambda_max: float = DLS_LAMBDA_MAX) -> np.ndarray:
    r"""Damped right pseudo-inverse :math:`J^\# = J^T (J J^T + \lambda^2 I)^{-1}` (nv × m)."""
    A = J @ J.T
    A[np.diag_indices_from(A)] += dls_damping(A, epsilon, lambda_max)
    return np.linalg.solve(A, J).T


@njit(cache=True)
def dls_inverse_into(J, epsilon, lambda_max, out) -> None:
    """Compiled :func:`dls_inverse` writing J^# (nv × m) into ``out``."""
    A = J @ J.T
    sigma_min2 = max(np.linalg.eigvalsh(A)[0], 0.0)
    if sigma_min2 < epsilon * epsilon:
        lam2 = lambda_max * lambda_max * (1.0 - sigma_min2 / (epsilon * epsilon))
        for i in range(A.shape[0]):
            A[i, i] += lam2
    out[:, :] = np.linalg.solve(A, J).T


@njit(cache=True)
def wrench_into(J, tau, epsilon, lambda_max, pinv, out) -> None:
    """Compiled :func:`wrench_from_torque`: F̂ = (J^#)^T τ into ``out``; J^# into ``pinv``."""
    dls_inverse_into(J, epsilon, lambda_max, pinv)
    out[:] = pinv.T @ tau


def wrench_from_torque(J: np.ndarray, tau: np.ndarray, epsilon: float = DLS_EPSILON,
                       lambda_max: float = DLS_LAMBDA_MAX) -> np.ndarray:
    r""":math:`\hat F = (J^\#)^T \tau = (J J^T + \lambda^2 I)^{-1} J \tau` (m,)."""
    return dls_inverse(J, epsilon, lambda_max).T @ tau


def frame_jacobian(model: RobotModel, data: pin.Data, q: np.ndarray, frame_id: int,
                   rows: int) -> np.ndarray:
    """The frame's Jacobian in world axes, first ``rows`` rows (3: linear, 6: linear+angular);
    also leaves ``data.oMf[frame_id]`` at q.
    """
    J = pin.computeFrameJacobian(model.model, data, q, frame_id, pin.LOCAL_WORLD_ALIGNED)
    pin.updateFramePlacement(model.model, data, frame_id)
    return J[:rows]


class WrenchEstimator:
    r"""In-loop :math:`\hat F = (J(q)^T)^+ \hat\tau_{ext}` at a frame, once per control period.

    Attributes:
        signals: ``f_hat`` (m) [N or N, N m] and ``x_tool`` (3) [m], the frame's position at
            the measured q; both recorded.
        rows: 3 (force) or 6 (force and moment).
    """

    name = "wrench"

    def __init__(self, model: RobotModel, frame: str = "", rows: int = 3,
                 epsilon: float = DLS_EPSILON, lambda_max: float = DLS_LAMBDA_MAX) -> None:
        if rows not in (3, 6):
            raise ValueError("rows must be 3 or 6")
        self.model = model
        self.frame = frame or model.default_ee_frame()
        self.frame_id = model.frame_id(self.frame)
        self.rows = rows
        self.epsilon, self.lambda_max = epsilon, lambda_max
        self._data = model.model.createData()
        self.signals = Signals([("f_hat", rows, True), ("x_tool", 3, True)])
        self.f_hat, self.x_tool = self.signals["f_hat"], self.signals["x_tool"]
        self._pinv = np.zeros((model.nv, rows))

    def __repr__(self) -> str:
        return f"WrenchEstimator(frame={self.frame!r}, rows={self.rows})"

    def reset(self) -> None:
        """Zero estimate."""
        self.signals.data[:] = 0.0

    def step(self, q: np.ndarray, tau_ext_hat: np.ndarray) -> None:
        """Write F̂ at configuration q into ``f_hat`` and the frame position into ``x_tool``."""
        J = frame_jacobian(self.model, self._data, q, self.frame_id, self.rows)
        wrench_into(np.ascontiguousarray(J), tau_ext_hat, self.epsilon, self.lambda_max,
                    self._pinv, self.f_hat)
        self.x_tool[:] = self._data.oMf[self.frame_id].translation


def estimated_contact_force(model: RobotModel, q: np.ndarray, tau_ext_hat: np.ndarray,
                            frame: str) -> np.ndarray:
    """F̂ (force part) at ``frame`` for each recorded sample, shape (N, 3) [N] (after a run)."""
    est = WrenchEstimator(model, frame)
    out = np.zeros((len(q), 3))
    for k, (qk, tk) in enumerate(zip(q, tau_ext_hat)):
        est.step(qk, tk)
        out[k] = est.f_hat
    return out
