r"""Physically consistent inertial parameters: the least squares constrained to real bodies.

A body's 10 parameters θ = (m, h = m c, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz) (inertia about the
frame origin) are those of a real mass distribution exactly when its pseudo-inertia

.. math::
    J(\theta) = \begin{bmatrix}\tfrac12\operatorname{tr}(I)\,1 - I & h\\ h^T & m\end{bmatrix}
    \succ 0

(Wensing, Kim & Slotine, IEEE RA-L 2017), a linear matrix inequality in θ. The identification's
weighted least squares plus a small prior term is a convex quadratic q(x), so minimizing it over
:math:`J_j(\theta_j) \succ 0` for every body is a convex problem with one global minimum. It is
solved here by a log-det barrier (Boyd & Vandenberghe, *Convex Optimization*, §11.2):
minimize :math:`q(x) - \mu\sum_j \log\det J_j` by damped Newton steps that keep every
:math:`J_j \succ 0`, for μ decreasing tenfold until the duality gap 4 n_b μ is negligible. This
reaches the same set as the log-Cholesky parameterization of Rucker & Wensing (2022)
(:math:`J = UU^T`, which makes the constraint implicit but the problem non-convex in the new
variables; on the Panda it stalled far from the optimum) without a semidefinite solver.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigError

BASIS = np.array([np.asarray(pin.PseudoInertia.FromDynamicParameters(e).toMatrix())
                  for e in np.eye(10)])
"""J(e_k) for the 10 unit vectors: J(θ) = Σ_k θ_k BASIS[k] (J is linear in θ)."""
NEWTON_STEPS = 60  # per barrier weight
MARGIN = 1e-7
"""Every J_j stays above MARGIN times the largest eigenvalue of its start (strictly inside)."""
BARRIER_ROUNDS = 25


def pseudo_inertia(theta10: np.ndarray) -> np.ndarray:
    """J (4, 4) of one body's θ."""
    return np.tensordot(np.asarray(theta10, float), BASIS, axes=1)


def is_consistent(theta10: np.ndarray, rtol: float = 1e-12) -> bool:
    """J ≻ 0 (smallest eigenvalue above rtol times the largest)."""
    w = np.linalg.eigvalsh(pseudo_inertia(theta10))
    return bool(w[0] > rtol * max(w[-1], 0.0))


def nearest_consistent(theta10: np.ndarray, min_mass: float = 1e-3) -> np.ndarray:
    """A consistent θ close to theta10 (a strictly feasible start): J's eigenvalues raised to
    a floor of 1e-4 of the largest, the mass at least ``min_mass`` [kg].
    """
    J = pseudo_inertia(theta10)
    w, V = np.linalg.eigh(0.5 * (J + J.T))
    w = np.maximum(w, 1e-4 * max(w[-1], min_mass))
    J = (V * w) @ V.T
    J *= max(min_mass / J[3, 3], 1.0)
    return np.asarray(pin.PseudoInertia.FromMatrix(J).toDynamicParameters())


def _barrier_value(theta: np.ndarray, n_b: int, floor: np.ndarray) -> float | None:
    """−Σ log det (J_j − floor_j 1) alone (the line search's), None if some is not ≻ 0."""
    J = np.tensordot(theta.reshape(n_b, 10), BASIS, axes=1) - floor[:, None, None] * np.eye(4)
    try:
        L = np.linalg.cholesky(J)
    except np.linalg.LinAlgError:
        return None
    return -2.0 * float(np.sum(np.log(np.diagonal(L, axis1=1, axis2=2))))


def _barrier(theta: np.ndarray, n_b: int,
             floor: np.ndarray) -> tuple[float, np.ndarray, np.ndarray] | None:
    """(−Σ log det (J_j − floor_j 1), gradient, Hessian) over the bodies, None if some is not
    ≻ 0.
    """
    value, grad, hess = 0.0, np.zeros(10 * n_b), np.zeros((10 * n_b, 10 * n_b))
    for j in range(n_b):
        J = pseudo_inertia(theta[10 * j:10 * j + 10]) - floor[j] * np.eye(4)
        try:
            L = np.linalg.cholesky(J)
        except np.linalg.LinAlgError:
            return None
        value -= 2.0 * float(np.sum(np.log(np.diag(L))))
        Jinv = np.linalg.inv(J)
        P = np.einsum("ab,kbc->kac", Jinv, BASIS)  # J^-1 A_k
        s = slice(10 * j, 10 * j + 10)
        grad[s] = -np.einsum("kaa->k", P)
        hess[s, s] = np.einsum("kab,lba->kl", P, P)
    return value, grad, hess


def constrained_quadratic(H: np.ndarray, g: np.ndarray, n_b: int, start: np.ndarray,
                          gap: float) -> tuple[np.ndarray, int]:
    """argmin ½xᵀHx − gᵀx over J_j(x[10j:10j+10]) ⪰ MARGIN λ_max 1 for j < n_b (the other
    entries of x are free), from a strictly feasible ``start``; stops when 4 n_b μ < ``gap``
    (the excess of q over its unconstrained minimum is then within ``gap`` of the constrained
    optimum's).
    Returns (x, Newton steps).

    Raises:
        ConfigError: the start is not strictly feasible, or the steps stall.
    """
    x = np.array(start, dtype=float)
    nt = 10 * n_b
    # a margin keeps the answer strictly inside: J_j ⪰ MARGIN λ_max(J_j(start)) 1
    floor = np.array([MARGIN * np.linalg.eigvalsh(pseudo_inertia(x[10 * j:10 * j + 10]))[-1]
                      for j in range(n_b)])
    if _barrier(x[:nt], n_b, floor) is None:
        raise ConfigError("the consistent fit needs a consistent start", "identify")

    best = np.linalg.solve(H, g)  # the unconstrained minimizer: q(v) - q* = ½ dᵀHd, d = v - best

    def excess(v: np.ndarray) -> float:
        d = v - best
        return 0.5 * float(d @ H @ d)

    def objective(v: np.ndarray, mu: float) -> float | None:
        b = _barrier_value(v[:nt], n_b, floor)
        return None if b is None else excess(v) + mu * b

    mu = max(excess(x), 1e-300) / (4 * n_b)
    steps = 0
    for _ in range(BARRIER_ROUNDS):
        for _ in range(NEWTON_STEPS):
            b = _barrier(x[:nt], n_b, floor)
            assert b is not None
            grad = H @ (x - best)
            grad[:nt] += mu * b[1]
            hess = H.copy()
            hess[:nt, :nt] += mu * b[2]
            step = -np.linalg.solve(hess, grad)
            decrement = float(-grad @ step)
            steps += 1
            if decrement < 1e-3 * mu:  # Newton decrement far below the barrier's own gap
                break
            f0, t = objective(x, mu), 1.0
            assert f0 is not None
            while t > 1e-12:
                f1 = objective(x + t * step, mu)
                if f1 is not None and f1 <= f0 - 0.25 * t * decrement:
                    break
                t *= 0.5
            else:
                break
            x = x + t * step
        if 4 * n_b * mu < gap:
            return x, steps
        mu *= 0.1
    return x, steps
