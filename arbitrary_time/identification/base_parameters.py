r"""Base parameters: the combinations of inertial parameters the dynamics can identify.

The stacked regressor :math:`W` (rows: samples × joints, columns: θ) of an arm is rank
deficient: some parameters never act (a base link's mass), others only in fixed combinations
(a child's mass added to its parent's first moment). A QR factorization with column pivoting,
:math:`W P = Q R`, orders the columns so that the first r (r = numerical rank, tolerance
``rtol`` · |R_11|) are independent; with :math:`R = [R_1\; R_2]` the others satisfy
:math:`W_D = W_B K`, :math:`K = R_1^{-1}R_2`, hence

.. math::
    W\theta = W_B\,\beta, \qquad \beta = \theta_B + K\theta_D = E\,\theta,

the base parameters β (Gautier 1991; Khalil & Dombre, *Modeling, Identification and Control
of Robots*, §12.3). The regrouping of each β_j is printed from the rows of E.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..model import RobotModel
from .regressor import inertial_parameter_names, inertial_regressor

RANK_RTOL = 1e-8
"""Columns whose QR pivot is below RANK_RTOL times the largest are dependent."""
SHOWN_TERMS_TOL = 1e-9
"""Coefficients of E below this (absolute) are left out of the printed regrouping."""


@dataclass(frozen=True)
class BaseParameters:
    """β = E θ: the independent columns, the regrouping matrix and the names.

    Attributes:
        independent: indices of the columns of W kept (θ_B), in β's order.
        E: regrouping matrix, shape (r, 10 n_b), β = E θ.
        names: the standard parameter names (columns of W).
    """

    independent: np.ndarray
    E: np.ndarray
    names: tuple[str, ...]

    @property
    def count(self) -> int:
        """The number of base parameters r."""
        return int(self.independent.size)

    def label(self, j: int) -> str:
        """β_j written as its combination, e.g. ``joint2.mcx + 1 joint3.m``."""
        row = self.E[j]
        lead = self.names[self.independent[j]]
        terms = [f"{row[i]:+.6g} {self.names[i]}" for i in np.nonzero(
            np.abs(row) > SHOWN_TERMS_TOL)[0] if i != self.independent[j]]
        return lead + (" " + " ".join(terms) if terms else "")

    def regrouping(self) -> list[str]:
        """One line per base parameter: ``beta_j = <combination>``."""
        return [f"beta_{j + 1} = {self.label(j)}" for j in range(self.count)]


def base_parameters(W: np.ndarray, names: list[str], rtol: float = RANK_RTOL) -> BaseParameters:
    """The base parameters of a stacked regressor W (rows × columns θ)."""
    _, R, perm = scipy.linalg.qr(W, mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    r = int(np.sum(diag > rtol * diag[0])) if diag.size and diag[0] > 0 else 0
    K = scipy.linalg.solve_triangular(R[:r, :r], R[:r, r:])
    K[np.abs(K) < 1e-12] = 0.0
    E = np.zeros((r, W.shape[1]))
    E[np.arange(r), perm[:r]] = 1.0
    E[:, perm[r:]] = K
    order = np.argsort(perm[:r])  # β in the order of θ: readable, deterministic
    return BaseParameters(perm[:r][order], E[order], tuple(names))


def model_base_parameters(model: RobotModel, samples: int = 400,
                          seed: int = 0) -> BaseParameters:
    """Base parameters of a model, from its regressor at random states within its limits
    (structural: independent of the trajectory that is later identified on).
    """
    rng = np.random.default_rng(seed)
    q = np.array([model.random_configuration(rng) for _ in range(samples)])
    dq = rng.uniform(-1.0, 1.0, (samples, model.nv))
    ddq = rng.uniform(-1.0, 1.0, (samples, model.nv))
    W = inertial_regressor(model, q, dq, ddq).reshape(samples * model.nv, -1)
    return base_parameters(W, inertial_parameter_names(model))
