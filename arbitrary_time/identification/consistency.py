r"""Physically consistent inertial parameters through the log-Cholesky parameterization.

A body's 10 parameters θ are physically consistent (positive mass, inertia of a real mass
distribution: positive principal moments obeying the triangle inequality) exactly when its
pseudo-inertia :math:`J = \begin{bmatrix}\tfrac12\operatorname{tr}(I)1 - I & h\\ h^T & m
\end{bmatrix}` is positive definite (Wensing, Kim & Slotine 2017). Rucker & Wensing (2022)
write :math:`J = U U^T` with

.. math::
    U = e^{\alpha}\begin{bmatrix} e^{d_1} & s_{12} & s_{13} & t_1 \\ 0 & e^{d_2} & s_{23} & t_2
    \\ 0 & 0 & e^{d_3} & t_3 \\ 0&0&0&1\end{bmatrix},

so every φ = (α, d_1, d_2, d_3, s_12, s_23, s_13, t_1, t_2, t_3) ∈ ℝ¹⁰ is a consistent body and
every consistent body has one φ: the constrained fit becomes an unconstrained nonlinear least
squares in φ. Pinocchio implements θ(φ) and its Jacobian (``pinocchio.LogCholeskyParameters``);
:func:`log_cholesky` is the inverse (a Cholesky factorization of the flipped J).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigError

FLIP = np.eye(4)[::-1]


def pseudo_inertia(theta10: np.ndarray) -> np.ndarray:
    """J (4, 4) of one body's θ [m, h, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]."""
    return np.asarray(pin.PseudoInertia.FromDynamicParameters(
        np.asarray(theta10, float)).toMatrix())


def is_consistent(theta10: np.ndarray, rtol: float = 1e-12) -> bool:
    """J ≻ 0 (smallest eigenvalue above rtol times the largest)."""
    w = np.linalg.eigvalsh(pseudo_inertia(theta10))
    return bool(w[0] > rtol * max(w[-1], 0.0))


def log_cholesky(theta10: np.ndarray) -> np.ndarray:
    """φ (10,) with θ(φ) = theta10, for a consistent body.

    Raises:
        ConfigError: the body is not consistent (J not positive definite).
    """
    J = pseudo_inertia(theta10)
    try:
        L = np.linalg.cholesky(FLIP @ J @ FLIP)
    except np.linalg.LinAlgError as exc:
        raise ConfigError("the body's pseudo-inertia is not positive definite",
                          "log_cholesky") from exc
    U = FLIP @ L @ FLIP
    alpha = np.log(U[3, 3])
    V = U / U[3, 3]
    return np.array([alpha, np.log(V[0, 0]), np.log(V[1, 1]), np.log(V[2, 2]), V[0, 1],
                     V[1, 2], V[0, 2], V[0, 3], V[1, 3], V[2, 3]])


def theta_of(phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """θ(φ) (10,) and its Jacobian dθ/dφ (10, 10)."""
    lc = pin.LogCholeskyParameters(np.asarray(phi, float))
    return np.asarray(lc.toDynamicParameters()), np.asarray(lc.calculateJacobian())


def nearest_consistent(theta10: np.ndarray, min_mass: float = 1e-3) -> np.ndarray:
    """A consistent θ close to theta10 (a starting point when the prior is not consistent):
    J's eigenvalues raised to a floor of 1e-6 of the largest, the mass to ``min_mass`` [kg].
    """
    J = pseudo_inertia(theta10)
    w, V = np.linalg.eigh(0.5 * (J + J.T))
    w = np.maximum(w, 1e-6 * max(w[-1], min_mass))
    J = (V * w) @ V.T
    J *= max(min_mass / J[3, 3], 1.0)
    return np.asarray(pin.PseudoInertia.FromMatrix(J).toDynamicParameters())
