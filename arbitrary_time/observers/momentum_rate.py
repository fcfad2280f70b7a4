r"""Sources of the momentum rate :math:`\dot p` for the force observer (paper-notes §7).

Each source returns the raw torque residual

.. math:: \tau_{raw,k} = \dot p - w_{k-1} - \tau_{k-1}, \qquad w = C^T(q,\dot q)\dot q - G(q),

which equals :math:`\tau_{ext}` when :math:`\dot p` is exact (Eq. 5). The residual is paired with
the torque and state of the same control period ("synchronized").
"""

from __future__ import annotations

import abc
import math
from typing import ClassVar

import numpy as np
from numba import njit


@njit(cache=True)
def momentum_terms(M: np.ndarray, C: np.ndarray, G: np.ndarray, dq: np.ndarray,
                   p: np.ndarray, w: np.ndarray) -> None:
    r""":math:`p = M\dot q` [kg m²/s] and :math:`w = C^T\dot q - G` [N m], written in place."""
    n = dq.shape[0]
    for i in range(n):
        s = 0.0
        c = 0.0
        for j in range(n):
            s += M[i, j] * dq[j]
            c += C[j, i] * dq[j]
        p[i] = s
        w[i] = c - G[i]


@njit(cache=True)
def _backward_difference(p: np.ndarray, p_prev: np.ndarray, w_prev: np.ndarray,
                         tau_prev: np.ndarray, h: float, out: np.ndarray) -> None:
    for i in range(p.shape[0]):
        out[i] = (p[i] - p_prev[i]) / h - w_prev[i] - tau_prev[i]
        p_prev[i] = p[i]


@njit(cache=True)
def _levant_step(p: np.ndarray, w_prev: np.ndarray, tau_prev: np.ndarray, h: float, L: float,
                 integral: np.ndarray, z0: np.ndarray, z1: np.ndarray, out: np.ndarray) -> None:
    sqrt_l = math.sqrt(L)
    for i in range(p.shape[0]):
        integral[i] += h * (w_prev[i] + tau_prev[i])
        e = z0[i] - (p[i] - integral[i])
        sgn = 1.0 if e > 0 else (-1.0 if e < 0 else 0.0)
        z0[i] += h * (-1.5 * sqrt_l * math.sqrt(abs(e)) * sgn + z1[i])
        z1[i] += h * (-1.1 * L * sgn)
        out[i] = z1[i]


SOURCE_BACKWARD_DIFFERENCE = 0
SOURCE_SLIDING_MODE = 1
SOURCE_ORACLE = 2
#: a source's state is three blocks of nv values; what each holds, per source
BACKWARD_DIFFERENCE_STATE = ("p_prev",)
P_PREV = 0
SLIDING_MODE_STATE = ("integral", "z0", "z1")
INTEGRAL, Z0, Z1 = range(3)


@njit(inline="always")
def state_block(state, n, block):
    """The ``block``-th group of n values of a source's state."""
    return state[block * n:(block + 1) * n]


@njit(cache=True)
def source_residual(mode, p, w_prev, tau_prev, tau_ext, state, h, L, out) -> None:
    """τ_raw of the selected source (see the classes below) into ``out``."""
    n = p.shape[0]
    if mode == SOURCE_BACKWARD_DIFFERENCE:
        _backward_difference(p, state_block(state, n, P_PREV), w_prev, tau_prev, h, out)
    elif mode == SOURCE_SLIDING_MODE:
        _levant_step(p, w_prev, tau_prev, h, L, state_block(state, n, INTEGRAL),
                     state_block(state, n, Z0), state_block(state, n, Z1), out)
    else:
        for i in range(n):
            out[i] = tau_ext[i]


class MomentumRateSource(abc.ABC):
    """Turns measured momentum into the raw residual τ_raw ≈ τ_ext.

    A source is a mode of the compiled observer step (:func:`source_residual`) plus its state.

    Attributes:
        is_oracle: True only for the ablation that reads the true torque.
        state: the source's own state, shape (3 nv,).
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    mode: ClassVar[int] = -1
    #: what each block of nv values of :attr:`state` holds (index constants of the same names)
    STATE: ClassVar[tuple[str, ...]] = ()
    is_oracle: ClassVar[bool] = False

    def __init__(self, nv: int, h: float, gain: float) -> None:
        self.nv = nv
        self.h = h
        self.gain = gain
        self.state = np.zeros(3 * nv)

    def block(self, index: int) -> np.ndarray:
        """The ``index``-th group of nv values of :attr:`state` (a view)."""
        return self.state[index * self.nv:(index + 1) * self.nv]

    @abc.abstractmethod
    def reset(self, p: np.ndarray) -> None:
        """Start from the momentum measured at t = 0."""

    @abc.abstractmethod
    def reference_residual(self, p: np.ndarray, w_prev: np.ndarray, tau_prev: np.ndarray,
                           tau_ext: np.ndarray | None) -> np.ndarray:
        """τ_raw in plain numpy, advancing :attr:`state` (the compiled mode's twin)."""


class BackwardDifference(MomentumRateSource):
    r""":math:`\dot p_k \approx (p_k - p_{k-1})/h` (the default; realistic and cheap)."""

    name = "backward_difference"
    description = "synchronized backward difference of p = M q̇ (default)"
    mode = SOURCE_BACKWARD_DIFFERENCE
    STATE = BACKWARD_DIFFERENCE_STATE

    def reset(self, p: np.ndarray) -> None:
        self.state[:] = 0.0
        self.block(P_PREV)[:] = p

    def reference_residual(self, p, w_prev, tau_prev, tau_ext):
        p_prev = self.block(P_PREV)
        tau_raw = (p - p_prev) / self.h - w_prev - tau_prev  # p' ~ (p_k - p_{k-1}) / h in (5)
        p_prev[:] = p
        return tau_raw


class SlidingModeDifferentiator(MomentumRateSource):
    r"""Levant's robust exact differentiator on :math:`\sigma = p - \int (w + \tau)\,dt`.

    :math:`\dot\sigma = \tau_{ext}`, so the differentiator's second state estimates
    :math:`\tau_{ext}` directly; its gain L [N m/s] must bound :math:`\|\dot\tau_{ext}\|`.
    Gains 1.5 √L and 1.1 L are Levant's standard first-order ones; this is not the paper's exact
    predefined-time differentiator [20], whose equations are not public.
    """

    name = "sliding_mode"
    description = "Levant robust exact differentiator (not the paper's exact [20])"
    mode = SOURCE_SLIDING_MODE
    STATE = SLIDING_MODE_STATE

    def reset(self, p: np.ndarray) -> None:
        self.state[:] = 0.0
        self.block(Z0)[:] = p

    def reference_residual(self, p, w_prev, tau_prev, tau_ext):
        h, L = self.h, self.gain
        integral, z0, z1 = self.block(INTEGRAL), self.block(Z0), self.block(Z1)
        integral[:] = integral + h * (w_prev + tau_prev)      # sigma = p - int (w + tau) dt
        e = z0 - (p - integral)
        # Levant: z0' = -1.5 L^(1/2) |e|^(1/2) sign(e) + z1,  z1' = -1.1 L sign(e)
        z0[:] = z0 + h * (-1.5 * np.sqrt(L) * np.sqrt(np.abs(e)) * np.sign(e) + z1)
        z1[:] = z1 + h * (-1.1 * L * np.sign(e))
        return z1.copy()


class Oracle(MomentumRateSource):
    """ABLATION ONLY: reads the true external torque (the paper's converged-differentiator
    idealization). Never a default; every output that used it is labelled ``oracle``.
    """

    name = "oracle"
    description = "ABLATION: reads the true external torque"
    mode = SOURCE_ORACLE
    is_oracle = True

    def reset(self, p: np.ndarray) -> None:
        self.state[:] = 0.0

    def reference_residual(self, p, w_prev, tau_prev, tau_ext):
        return np.array(tau_ext, dtype=float)


RATE_SOURCES: dict[str, type[MomentumRateSource]] = {
    c.name: c for c in (BackwardDifference, SlidingModeDifferentiator, Oracle)
}
