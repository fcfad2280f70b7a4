r"""Weighted least squares of the base parameters and friction, then a physically consistent
fit of every body.

With the base regressor :math:`W_b` (the independent columns of Y) and the friction columns F,
the equations
:math:`\tau = W_b\beta + F\,f` (one row per sample and joint) are solved

1. by ordinary least squares, giving the residual standard deviation :math:`\sigma_i` of every
   joint i;
2. by weighted least squares, every row of joint i divided by :math:`\sigma_i`; the standard
   errors are :math:`\sqrt{\operatorname{diag}(s^2 (A_w^T A_w)^{-1})}`, :math:`s^2 =
   \|r_w\|^2/(n - p)`;
3. physically consistently: the bodies' parameters θ and f minimize
   :math:`\|A_w x - y_w\|^2 + \lambda\|\theta - \theta_0\|^2`, :math:`x = (E\theta, f)`, θ_0
   the URDF's parameters (the prior), over every body's :math:`J(\theta_j) \succ 0`
   (:mod:`.consistency`). The small λ (``prior_weight`` × the smallest squared singular value of
   A_w) only decides the directions the data cannot see; the fit is solved on the p × p triangle of
   a QR of A_w (same minimizer, p rows instead of N nv).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ..exceptions import ConfigError
from ..model import RobotModel
from .base_parameters import BaseParameters
from .consistency import constrained_quadratic, is_consistent, nearest_consistent
from .dataset import Dataset
from .friction import FrictionModel
from .regressor import friction_parameter_names, friction_regressor, inertial_regressor

PRIOR_WEIGHT = 1e-4
"""λ relative to the smallest squared singular value of the weighted regressor: the prior
weighs at most this fraction of the weakest identifiable direction."""


@dataclass(frozen=True)
class Equations:
    """The stacked equations τ = A x: A (N nv, p) = [W_b | F], y (N nv,), per-row joint."""

    A: np.ndarray
    y: np.ndarray
    joint: np.ndarray
    Y: np.ndarray  # full inertial regressor (rows, 10 n_b)
    F: np.ndarray  # friction columns (rows, k nv)
    rows: np.ndarray  # (N nv,) bool: which of the N nv equations are kept


def equations(model: RobotModel, data: Dataset, base: BaseParameters,
              offset: bool) -> Equations:
    """Regressor rows of every sample of ``data``."""
    Y = inertial_regressor(model, data.q, data.dq, data.ddq).reshape(-1, base.E.shape[1])
    F = friction_regressor(data.dq, data.coulomb, offset).reshape(len(Y), -1)
    A = np.hstack([Y[:, base.independent], F])
    joint = np.tile(np.arange(model.nv), data.n_samples)
    rows = data.usable.reshape(-1)  # the rows away from velocity reversals
    return Equations(A[rows], data.tau.reshape(-1)[rows], joint[rows], Y[rows], F[rows],
                     rows)


def condition_number(A: np.ndarray) -> float:
    """σ_max / σ_min of A (inf when rank deficient)."""
    s = np.linalg.svd(A, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")


@dataclass
class Estimate:
    """Least-squares and consistent estimates; x = (β, f), θ the consistent bodies."""

    x_ls: np.ndarray
    se: np.ndarray
    sigma: np.ndarray  # per-joint residual std of OLS [N m]
    theta: np.ndarray  # consistent standard parameters (10 n_b,)
    x_consistent: np.ndarray
    cost_ratio: float  # consistent / LS weighted residual sum of squares
    iterations: int
    names: list[str] = field(default_factory=list)


def weighted_least_squares(eq: Equations, nv: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x, standard errors, per-joint σ of OLS) of the module's steps 1-2."""
    x0, *_ = np.linalg.lstsq(eq.A, eq.y, rcond=None)
    r = eq.y - eq.A @ x0
    sigma = np.sqrt(np.array([np.mean(r[eq.joint == i] ** 2) for i in range(nv)]))
    sigma = np.maximum(sigma, 1e-12 * max(float(np.max(sigma)), 1e-300))
    w = 1.0 / sigma[eq.joint]
    Aw, yw = eq.A * w[:, None], eq.y * w
    x, *_ = np.linalg.lstsq(Aw, yw, rcond=None)
    rw = yw - Aw @ x
    n, p = Aw.shape
    s2 = float(rw @ rw) / max(n - p, 1)
    R = np.linalg.qr(Aw, mode="r")
    Rinv = scipy.linalg.solve_triangular(R, np.eye(p))
    se = np.sqrt(s2 * np.sum(Rinv ** 2, axis=1))
    return x, se, sigma


def consistent_fit(eq: Equations, base: BaseParameters, sigma: np.ndarray,
                   prior: np.ndarray, rest: np.ndarray,
                   prior_weight: float = PRIOR_WEIGHT) -> tuple[np.ndarray, np.ndarray,
                                                                float, int]:
    """Step 3: (θ of the bodies, x = (Eθ, f), cost ratio to LS, Newton steps).

    ``prior`` are the child links' parameters (10 n_b,) from the URDF and ``rest`` what is
    rigidly attached to them (merged links, locked joints): body = child + rest, and the child
    links are the ones made consistent (:func:`.consistency.constrained_quadratic`).
    """
    w = 1.0 / sigma[eq.joint]
    Aw, yw = eq.A * w[:, None], eq.y * w
    Q, R = np.linalg.qr(Aw)
    z = Q.T @ yw
    floor = float(yw @ yw - z @ z)  # the part of ||y_w||^2 no x can explain
    n_b = base.E.shape[1] // 10
    r = base.count
    lam = prior_weight * float(np.linalg.svd(R, compute_uv=False)[-1]) ** 2
    # x = (θ_child, f): residual B x - c with B = [R_r E, R_f], c = z - R_r E θ_rest
    B = np.hstack([R[:, :r] @ base.E, R[:, r:]])
    c = z - R[:, :r] @ (base.E @ rest)
    H = 2.0 * B.T @ B
    g = 2.0 * B.T @ c
    H[:10 * n_b, :10 * n_b] += 2.0 * lam * np.eye(10 * n_b)
    g[:10 * n_b] += 2.0 * lam * prior
    x_ls, *_ = np.linalg.lstsq(R, z, rcond=None)
    start = np.concatenate([*(c10 if is_consistent(c10) else nearest_consistent(c10)
                              for c10 in prior.reshape(n_b, 10)), x_ls[r:]])
    ls_cost = floor + float(np.sum((R @ x_ls - z) ** 2))
    v, steps = constrained_quadratic(H, g, n_b, start, gap=1e-6 * max(ls_cost, 1e-300))
    theta = v[:10 * n_b] + rest
    x = np.concatenate([base.E @ theta, v[10 * n_b:]])
    fit_cost = floor + float(np.sum((R @ x - z) ** 2))
    if not np.all(np.isfinite(theta)):
        raise ConfigError("the consistent fit did not converge to finite parameters",
                          "identify")
    return theta, x, fit_cost / max(ls_cost, 1e-300), steps


def estimate(eq: Equations, base: BaseParameters, joint_names: tuple[str, ...], offset: bool,
             prior: np.ndarray, rest: np.ndarray,
             prior_weight: float = PRIOR_WEIGHT) -> Estimate:
    """Weighted LS with standard errors, then the consistent fit."""
    nv = len(joint_names)
    x, se, sigma = weighted_least_squares(eq, nv)
    theta, xc, ratio, nfev = consistent_fit(eq, base, sigma, prior, rest, prior_weight)
    names = [f"beta_{j + 1}" for j in range(base.count)] + \
        friction_parameter_names(joint_names, offset)
    return Estimate(x, se, sigma, theta, xc, ratio, nfev, names)


def friction_model(x: np.ndarray, base: BaseParameters, joint_names: tuple[str, ...],
                   coulomb_velocity: float, offset: bool) -> FrictionModel:
    """The friction part of x = (β, f)."""
    nv = len(joint_names)
    f = x[base.count:]
    zero = np.zeros(nv)
    return FrictionModel(tuple(joint_names), f[:nv].copy(), f[nv:2 * nv].copy(),
                         f[2 * nv:3 * nv].copy() if offset else zero, coulomb_velocity)


def predict(eq: Equations, x: np.ndarray, nv: int) -> np.ndarray:
    """Predicted torque (N, nv) [N m] of parameters x = (β, f); NaN at the rows left out."""
    out = np.full(eq.rows.size, np.nan)
    out[eq.rows] = eq.A @ x
    return out.reshape(-1, nv)


def rms_per_joint(measured: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    """sqrt(mean((τ - τ̂)^2)) per joint over the fitted rows [N m]."""
    return np.sqrt(np.nanmean((measured - predicted) ** 2, axis=0))


