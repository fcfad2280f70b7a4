r"""Sources of the momentum rate :math:`\dot p` for the force observer (paper-notes §7).

Each source returns the raw torque residual

.. math:: \tau_{raw,k} = \dot p - w_{k-1} - \tau_{k-1}, \qquad w = C^T(q,\dot q)\dot q - G(q),

which equals :math:`\tau_{ext}` when :math:`\dot p` is exact (Eq. 5). The residual is paired with
the torque and state of the same control period ("synchronized").

Levant's arbitrary-order robust exact differentiator (``levant``) and its filtering variant
(``levant_filtering``) are the paper's "robust exact differentiator [20]" family; their
equations, gains and discrete form are in :class:`LevantSource` and ``docs/differentiators.md``.
"""

from __future__ import annotations

import abc
import math
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from numba import njit

from ..exceptions import ParameterError

if TYPE_CHECKING:
    from .arbitrary_time import ArbitraryTimeParams

#: Levant's parameter sequence λ_0 … λ_7 (valid for differentiators of order n ≤ 7).
LEVANT_LAMBDA = (1.1, 1.5, 2.0, 3.0, 5.0, 7.0, 10.0, 12.0)
LEVANT_MAX_ORDER = len(LEVANT_LAMBDA) - 1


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
SOURCE_LEVANT = 3
#: a source's state is three blocks of nv values; what each holds, per source
BACKWARD_DIFFERENCE_STATE = ("p_prev",)
P_PREV = 0
SLIDING_MODE_STATE = ("integral", "z0", "z1")
INTEGRAL, Z0, Z1 = range(3)


@njit(inline="always")
def state_block(state, n, block):
    """The ``block``-th group of n values of a source's state."""
    return state[block * n:(block + 1) * n]


def levant_coefficients(n: int) -> np.ndarray:
    r"""The non-recursive gains :math:`\tilde\lambda_0 … \tilde\lambda_n` of order n.

    :math:`\tilde\lambda_n = \lambda_n`, :math:`\tilde\lambda_m = \lambda_m
    \tilde\lambda_{m+1}^{m/(m+1)}` (so :math:`\tilde\lambda_0 = \lambda_0 = 1.1`); e.g. order 2:
    1.1, 2.12, 2; order 3: 1.1, 3.06, 4.16, 3.
    """
    if not 1 <= n <= LEVANT_MAX_ORDER:
        raise ParameterError("differentiator order", n, f"1 … {LEVANT_MAX_ORDER}", "levant")
    lam = np.zeros(n + 1)
    lam[n] = LEVANT_LAMBDA[n]
    for m in range(n - 1, -1, -1):
        lam[m] = LEVANT_LAMBDA[m] * lam[m + 1] ** (m / (m + 1))
    return lam


def levant_gains(n: int, L: float) -> tuple[np.ndarray, np.ndarray]:
    r"""Per state j = 0 … n: gain :math:`\tilde\lambda_{n-j} L^{(j+1)/(n+1)}` and exponent
    :math:`(n-j)/(n+1)` of the injection :math:`\lfloor e\rceil^{(n-j)/(n+1)}`.
    """
    lam = levant_coefficients(n)
    j = np.arange(n + 1)
    return lam[n - j] * L ** ((j + 1) / (n + 1)), (n - j) / (n + 1)


@njit(cache=True)
def levant_update(x, f, kappa, expo, nf, h) -> None:
    r"""One period h of the (filtering) differentiator on the sample f, state x (n + 1,).

    x = (w_1 … w_{nf}, z_0 … z_{nd}), n = nf + nd, e = w_1 (nf > 0) or z_0 - f (nf = 0).
    Filter states by explicit Euler, derivative states with their Taylor terms
    z_i += Σ_{l=1}^{nd-i} h^l / l! z_{i+l} (the homogeneous discretization); every state is
    updated from the old values.
    """
    n = x.shape[0] - 1
    e = x[0] - (f if nf == 0 else 0.0)
    sgn = 1.0 if e > 0 else (-1.0 if e < 0 else 0.0)
    ae = abs(e)
    for j in range(n + 1):
        inj = -kappa[j] * ae ** expo[j] * sgn
        if j < nf:
            nxt = x[j + 1] - f if j == nf - 1 else x[j + 1]
            x[j] += h * (inj + nxt)
        else:
            acc = h * inj
            term = 1.0
            for m in range(1, n - j + 1):
                term *= h / m
                acc += term * x[j + m]
            x[j] += acc


@njit(cache=True)
def _levant_residual(p, w, w_prev, tau_prev, state, sc, h, out) -> None:
    """τ_raw from the order-n differentiator on p (sc[0] = 0) or on σ (sc[0] = 1), σ aligned
    to a measured state ``sc[5 + 2n]`` seconds old (0: the paper's).
    """
    nv = p.shape[0]
    on_sigma = sc[0] == 1.0
    n, nf = int(sc[1]), int(sc[2])
    kappa, expo = sc[3:4 + n], sc[4 + n:5 + 2 * n]
    lag = sc[5 + 2 * n]
    width = n + 1
    integral = state[nv * width:nv * (width + 1)]
    for i in range(nv):
        x = state[i * width:(i + 1) * width]
        if on_sigma:
            integral[i] += h * (w_prev[i] + tau_prev[i])
            f = p[i] - integral[i] + lag * (w[i] + tau_prev[i])
            out[i] = x[nf + 1]
        else:
            f = p[i]
            out[i] = x[nf + 1] - w[i] - tau_prev[i]
        levant_update(x, f, kappa, expo, nf, h)


@njit(cache=True)
def source_residual(mode, p, w, w_prev, tau_prev, tau_ext, state, sc, h, L, out) -> None:
    """τ_raw of the selected source (see the classes below) into ``out``."""
    n = p.shape[0]
    if mode == SOURCE_BACKWARD_DIFFERENCE:
        _backward_difference(p, state_block(state, n, P_PREV), w_prev, tau_prev, h, out)
    elif mode == SOURCE_SLIDING_MODE:
        _levant_step(p, w_prev, tau_prev, h, L, state_block(state, n, INTEGRAL),
                     state_block(state, n, Z0), state_block(state, n, Z1), out)
    elif mode == SOURCE_LEVANT:
        _levant_residual(p, w, w_prev, tau_prev, state, sc, h, out)
    else:
        for i in range(n):
            out[i] = tau_ext[i]


class MomentumRateSource(abc.ABC):
    """Turns measured momentum into the raw residual τ_raw ≈ τ_ext.

    A source is a mode of the compiled observer step (:func:`source_residual`) plus its state.

    Attributes:
        is_oracle: True only for the ablation that reads the true torque.
        state: the source's own state.
        consts: the source's constants for the compiled step.
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    mode: ClassVar[int] = -1
    #: what each block of nv values of :attr:`state` holds (index constants of the same names)
    STATE: ClassVar[tuple[str, ...]] = ()
    is_oracle: ClassVar[bool] = False

    def __init__(self, nv: int, h: float, params: "ArbitraryTimeParams") -> None:
        self.nv = nv
        self.h = h
        self.gain = params.differentiator_gain
        self.state = np.zeros(3 * nv)
        self.consts = np.zeros(1)

    def block(self, index: int) -> np.ndarray:
        """The ``index``-th group of nv values of :attr:`state` (a view)."""
        return self.state[index * self.nv:(index + 1) * self.nv]

    @abc.abstractmethod
    def reset(self, p: np.ndarray) -> None:
        """Start from the momentum measured at t = 0."""

    @abc.abstractmethod
    def reference_residual(self, p: np.ndarray, w: np.ndarray, w_prev: np.ndarray,
                           tau_prev: np.ndarray, tau_ext: np.ndarray | None) -> np.ndarray:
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

    def reference_residual(self, p, w, w_prev, tau_prev, tau_ext):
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

    def reference_residual(self, p, w, w_prev, tau_prev, tau_ext):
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

    def reference_residual(self, p, w, w_prev, tau_prev, tau_ext):
        return np.array(tau_ext, dtype=float)


class LevantSource(MomentumRateSource):
    r"""Levant's arbitrary-order robust exact differentiator of order n on f = p (or on σ).

    Continuous form (non-recursive, Levant 2003; gains of Levant, Livne and Yu 2017),
    :math:`\lfloor e\rceil^{\gamma} = |e|^\gamma \mathrm{sign}(e)`, :math:`e = z_0 - f`:

    .. math::
        \dot z_j = -\tilde\lambda_{n-j} L^{\frac{j+1}{n+1}} \lfloor e\rceil^{\frac{n-j}{n+1}}
        + z_{j+1}\ (j < n), \qquad \dot z_n = -\tilde\lambda_0 L\, \mathrm{sign}(e),

    exact after a finite time when :math:`|f^{(n+1)}| \le L` (``levant_bound``); on p and
    order 1 that is a bound on :math:`|\ddot p|` [N m/s]; on σ (the default input) it bounds
    :math:`|\tau_{ext}^{(n)}|`, the part of :math:`p^{(n+1)}` the model does not explain. With
    samples of noise ε and step h its i-th output errs by
    :math:`O(L^{i/(n+1)}\varepsilon^{(n+1-i)/(n+1)})` and :math:`O(L h^{n+1-i})`.
    Discrete form: :func:`levant_update` (Taylor terms, Livne and Levant 2014). Extension
    (``residual_delay`` d > 0, paper-notes §16): when the measured velocity is d seconds old
    (a differenced or filtered q̇), σ = p − ∫(w + τ) dt + d (w_k + τ_{k−1}) ends its integral
    at t − d too, so that σ̇ = τ_ext(t − d) without the bias d (ṗ)' of a misaligned σ. ṗ ≈ z_1 is
    read at t_k before the update with p_k, so τ_raw = z_1 − w_k − τ_{k−1}; on
    σ = p − ∫(w + τ) dt (σ̇ = τ_ext), τ_raw = z_1.
    """

    name = "levant"
    description = "Levant arbitrary-order robust exact differentiator (order 2 on sigma default)"
    mode = SOURCE_LEVANT
    filtering = False

    def __init__(self, nv: int, h: float, params: "ArbitraryTimeParams") -> None:
        super().__init__(nv, h, params)
        nd = params.differentiator_order
        nf = params.filtering_order if self.filtering else 0
        if nd < 1 or nd + nf > LEVANT_MAX_ORDER:
            raise ParameterError("differentiator_order", nd,
                                 f">= 1 with differentiator_order + filtering_order <= "
                                 f"{LEVANT_MAX_ORDER}", "observer.arbitrary_time")
        if self.filtering and nf < 1:
            raise ParameterError("filtering_order", nf, ">= 1 for levant_filtering",
                                 "observer.arbitrary_time")
        n = nd + nf
        self.gain = params.levant_bound
        kappa, expo = levant_gains(n, self.gain)
        self.order, self.filtering_order = n, nf
        self.consts = np.concatenate(
            [[1.0 if params.differentiator_input == "sigma" else 0.0, n, nf], kappa, expo,
             [params.residual_delay]])
        self.state = np.zeros(nv * (n + 2))

    def reset(self, p: np.ndarray) -> None:
        width = self.order + 1
        self.state[:] = 0.0
        for i in range(self.nv):
            self.state[i * width + self.filtering_order] = p[i]  # z_0 = f(0) (σ(0) = p(0))

    def reference_residual(self, p, w, w_prev, tau_prev, tau_ext):
        nv, n, nf, h = self.nv, self.order, self.filtering_order, self.h
        x = self.state[: nv * (n + 1)].reshape(nv, n + 1)  # rows: joints; w_1.., z_0..
        integral = self.state[nv * (n + 1):]
        if self.consts[0] == 1.0:
            integral[:] = integral + h * (w_prev + tau_prev)   # sigma = p - int (w + tau) dt
            # extension (paper-notes §16): p measured d s ago, the integral taken to t - d
            f = p - integral + self.consts[-1] * (w + tau_prev)
            tau_raw = x[:, nf + 1].copy()                       # z_1 ~ sigma' = tau_ext
        else:
            f = p
            tau_raw = x[:, nf + 1] - w - tau_prev              # z_1 ~ p' in (5)
        lam = levant_coefficients(n)
        e = x[:, 0] - (f if nf == 0 else 0.0)                   # e = z_0 - f, or w_1
        new = x.copy()
        for j in range(n + 1):
            # injection -lam~_{n-j} L^{(j+1)/(n+1)} |e|^{(n-j)/(n+1)} sign(e)
            inj = -lam[n - j] * self.gain ** ((j + 1) / (n + 1)) \
                * np.abs(e) ** ((n - j) / (n + 1)) * np.sign(e)
            if j < nf:   # filter states, explicit Euler; the last one is driven by z_0 - f
                nxt = x[:, j + 1] - f if j == nf - 1 else x[:, j + 1]
                new[:, j] = x[:, j] + h * (inj + nxt)
            else:        # derivative states with their Taylor terms
                taylor = sum(h ** m / math.factorial(m) * x[:, j + m]
                             for m in range(1, n - j + 1))
                new[:, j] = x[:, j] + h * inj + taylor
        x[:] = new
        return tau_raw


class LevantFilteringSource(LevantSource):
    r"""Levant's filtering differentiator: order nd on the nf-fold integral of f.

    States :math:`w_1 … w_{n_f}, z_0 … z_{n_d}`, :math:`n = n_d + n_f`, error :math:`e = w_1`:

    .. math::
        \dot w_j = -\tilde\lambda_{n-j+1} L^{\frac{j}{n+1}} \lfloor w_1\rceil^{\frac{n-j+1}{n+1}}
        + w_{j+1}\ (j < n_f), \quad
        \dot w_{n_f} = \ldots + z_0 - f, \quad
        \dot z_i = -\tilde\lambda_{n_d-i} L^{\frac{n_f+i+1}{n+1}}
        \lfloor w_1\rceil^{\frac{n_d-i}{n+1}} + z_{i+1},

    the same gains as the order-n differentiator (Levant and Livne 2020); noise is integrated
    n_f times before it is differentiated, so zero-mean noise of large amplitude is filtered.
    """

    name = "levant_filtering"
    description = "Levant filtering differentiator (order n_d, filtering order n_f)"
    filtering = True


RATE_SOURCES: dict[str, type[MomentumRateSource]] = {
    c.name: c for c in (BackwardDifference, SlidingModeDifferentiator, LevantSource,
                        LevantFilteringSource, Oracle)
}
