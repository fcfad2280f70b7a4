r"""Arbitrary-time and predefined-time stabilizing functions (paper-notes §1, §2, §9, §10).

All functions are compiled with numba, take and return float64 numpy arrays and never emit a
NaN or a floating-point warning: the origin is guarded and ``exp`` is clipped at ``EXP_CLIP``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

EXP_CLIP = 700.0  # exp(700) ~ 1e304: beyond it a run has diverged anyway
TINY = 1e-300


@njit(cache=True)
def phi_gain(norm: float, T: float, rho: float) -> float:
    r"""Scalar factor g of :math:`\Phi(x) = g\,x`: :math:`e^{n^\rho}/(T\rho n^\rho)`, n = ‖x‖.

    Returns 0 at the origin (where :math:`\Phi(0) = 0`), with unit [1/s].
    """
    if norm < TINY:
        return 0.0
    nr = norm ** rho
    return math.exp(min(nr, EXP_CLIP)) / (T * rho * nr)


@njit(cache=True)
def phi_into(x: np.ndarray, T: float, rho: float, out: np.ndarray) -> None:
    r"""Vector arbitrary-time function, written into ``out``.

    .. math:: \Phi(x; T, \rho) = \frac{1}{T\rho}\, e^{\|x\|^\rho}\, \frac{x}{\|x\|^\rho},
              \qquad \Phi(0) = 0

    Used for :math:`\Phi_1, \Phi_2` (Eqs. 7-8) and :math:`\Phi_{e2}` (Eq. 15).
    """
    s = 0.0
    for i in range(x.shape[0]):
        s += x[i] * x[i]
    norm = math.sqrt(s)
    if not (1e-150 < norm < 1e150):  # x*x under/overflowed: rescale by max|x_i|
        m = 0.0
        for i in range(x.shape[0]):
            m = max(m, abs(x[i]))
        if 0.0 < m < math.inf:
            s = 0.0
            for i in range(x.shape[0]):
                s += (x[i] / m) * (x[i] / m)
            norm = min(m * math.sqrt(s), 1.7976931348623157e308)  # finite: keeps g > 0
    g = phi_gain(norm, T, rho)
    for i in range(x.shape[0]):
        out[i] = g * x[i]


def phi(x: np.ndarray, T: float, rho: float) -> np.ndarray:
    r"""Vector arbitrary-time function :math:`\Phi(x; T, \rho)` of paper-notes §1 (a new array)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    out = np.empty_like(x)
    phi_into(x, T, rho, out)
    return out


@njit(cache=True)
def f_scalar(e: float, T: float, rho: float) -> float:
    r"""Scalar arbitrary-time function.

    :math:`f(e) = e^{|e|^\rho} |e|^{1-\rho} \mathrm{sign}(e)/(T\rho)`, used per joint in Φe1.
    """
    a = abs(e)
    if a < TINY:
        return 0.0
    return math.exp(min(a ** rho, EXP_CLIP)) * a ** (1.0 - rho) * (1.0 if e > 0 else -1.0) \
        / (T * rho)


@njit(cache=True)
def f_scalar_prime(e: float, T: float, rho: float) -> float:
    r"""Slope :math:`f'(e) = e^{|e|^\rho}(\rho + (1-\rho)|e|^{-\rho})/(T\rho)`.

    Singular at 0 (returns inf): the reason for Φe1's polynomial band.
    """
    a = abs(e)
    if a < TINY:
        return math.inf
    ar = a ** rho
    return math.exp(min(ar, EXP_CLIP)) * (rho + (1.0 - rho) / ar) / (T * rho)


def singularity_coefficients(T: float, rho: float, band: float,
                             variant: str = "paper") -> tuple[float, float]:
    r"""Coefficients :math:`k_1, k_2` of :math:`\Phi_{e1}`'s polynomial branch (paper-notes §9).

    ``"paper"``: :math:`\zeta = f(\varphi)`, :math:`k_1 = \zeta(2-\rho)/\varphi`,
    :math:`k_2 = \zeta(\rho-1)/\varphi^2` (continuous at :math:`|e| = \varphi`).
    ``"c1"``: :math:`k_1 = 2f(\varphi)/\varphi - f'(\varphi)`,
    :math:`k_2 = (f'(\varphi) - f(\varphi)/\varphi)/\varphi` (continuous slope too).
    """
    zeta = f_scalar(band, T, rho)
    if variant == "paper":
        return zeta * (2.0 - rho) / band, zeta * (rho - 1.0) / band ** 2
    if variant == "c1":
        fp = f_scalar_prime(band, T, rho)
        return 2.0 * zeta / band - fp, (fp - zeta / band) / band
    raise ValueError(f"unknown variant {variant!r}; expected 'paper' or 'c1'")


@njit(cache=True)
def phi_e1_into(e: np.ndarray, T: float, rho: float, band: np.ndarray, k1: np.ndarray,
                k2: np.ndarray, out: np.ndarray, slope: np.ndarray) -> None:
    r"""Per-joint singularity-avoiding :math:`\Phi_{e1}` and its slope (paper-notes §9).

    .. math:: \Phi_{e1,i} = f(e_i) \text{ if } |e_i| > \varphi_i, \quad
              k_{1i} e_i + k_{2i}\,\mathrm{sign}(e_i)\, e_i^2 \text{ otherwise}

    ``slope`` receives :math:`d\Phi_{e1,i}/de_i` (:math:`f'` or :math:`k_1 + 2k_2|e_i|`).
    """
    for i in range(e.shape[0]):
        x = e[i]
        a = abs(x)
        if a > band[i]:
            out[i] = f_scalar(x, T, rho)
            slope[i] = f_scalar_prime(x, T, rho)
        else:
            out[i] = k1[i] * x + k2[i] * a * x
            slope[i] = k1[i] + 2.0 * k2[i] * a


def phi_e1(e: np.ndarray, T: float, rho: float, band: float | np.ndarray,
           variant: str = "paper") -> tuple[np.ndarray, np.ndarray]:
    r""":math:`\Phi_{e1}(e)` and :math:`d\Phi_{e1}/de` elementwise (new arrays)."""
    e = np.ascontiguousarray(e, dtype=np.float64)
    bands = np.broadcast_to(np.asarray(band, dtype=np.float64), e.shape).copy()
    k = [singularity_coefficients(T, rho, float(b), variant) for b in bands]
    k1 = np.array([c[0] for c in k])
    k2 = np.array([c[1] for c in k])
    out, slope = np.empty_like(e), np.empty_like(e)
    phi_e1_into(e, T, rho, bands, k1, k2, out, slope)
    return out, slope


@njit(cache=True)
def predefined_phi_into(x: np.ndarray, T: float, eta: float, out: np.ndarray) -> None:
    r"""Predefined-time function of [13] (paper-notes §10), elementwise.

    .. math:: \Phi(x) = \frac{\pi}{\eta T}\left(\mathrm{sig}(x)^{1-\eta/2}
              + \mathrm{sig}(x)^{1+\eta/2}\right)

    :math:`\dot s = -\Phi(s)` settles within T whatever s(0).
    """
    c = math.pi / (eta * T)
    for i in range(x.shape[0]):
        a = abs(x[i])
        if a < TINY:
            out[i] = 0.0
        else:
            out[i] = c * (a ** (1.0 - 0.5 * eta) + min(a, 1e200) ** (1.0 + 0.5 * eta)) \
                * (1.0 if x[i] > 0 else -1.0)


def predefined_phi(x: np.ndarray, T: float, eta: float) -> np.ndarray:
    """Predefined-time function of [13] (a new array)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    out = np.empty_like(x)
    predefined_phi_into(x, T, eta, out)
    return out


def settling_time_bound(v0: float, T: float, rho: float) -> float:
    r"""Lemma 1's bound :math:`T(x_0) \le T(1 - e^{-V_0^\rho})` [s] for ẋ = −Φ(x; T, ρ)."""
    return float(T * -math.expm1(-(float(v0) ** rho)))


def exact_phi_flow(x: np.ndarray, h: float, T: float, rho: float) -> np.ndarray:
    r"""Exact solution of :math:`\dot x = -\Phi(x; T, \rho)` after h seconds (paper-notes §2).

    .. math:: V_{k+1} = [-\ln \min(1, e^{-V_k^\rho} + h/T)]^{1/\rho},\quad x_{k+1} = x_k V_{k+1}/V_k
    """
    x = np.asarray(x, dtype=np.float64)
    v = float(np.linalg.norm(x))
    if v < TINY:
        return np.zeros_like(x)
    z = min(1.0, math.exp(-(v ** rho)) + h / T)
    v_next = (-math.log(z)) ** (1.0 / rho) if z < 1.0 else 0.0
    return x * (v_next / v)


# --- plain numpy forms, as the paper writes them (used by the blocks' reference twins) -------
def phi_reference(x: np.ndarray, T: float, rho: float) -> np.ndarray:
    r""":math:`\Phi(x; T, \rho) = e^{\|x\|^\rho} x / (T\rho\|x\|^\rho)`, :math:`\Phi(0) = 0`."""
    n = float(np.sqrt(np.sum(x * x)))
    if n < TINY:
        return np.zeros_like(x)
    return math.exp(min(n ** rho, EXP_CLIP)) / (T * rho * n ** rho) * x


def phi_e1_reference(e: np.ndarray, T: float, rho: float, band: np.ndarray, k1: np.ndarray,
                     k2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r""":math:`\Phi_{e1}(e)` and its slope per joint (paper-notes §9), plain numpy.

    .. math:: \Phi_{e1,i} = f(e_i) \text{ if } |e_i| > \varphi_i, \text{ else }
              k_{1i} e_i + k_{2i} \mathrm{sign}(e_i) e_i^2
    """
    a = np.abs(e)
    outside = a > band
    safe = np.where(outside, a, 1.0)  # f and f' only evaluated outside the band
    ar = safe ** rho
    grow = np.exp(np.minimum(ar, EXP_CLIP)) / (T * rho)
    f = grow * safe ** (1.0 - rho) * np.sign(e)
    f_prime = grow * (rho + (1.0 - rho) / ar)
    value = np.where(outside, f, k1 * e + k2 * a * e)
    slope = np.where(outside, f_prime, k1 + 2.0 * k2 * a)
    return value, slope


def predefined_phi_reference(x: np.ndarray, T: float, eta: float) -> np.ndarray:
    r""":math:`\frac{\pi}{\eta T}(\mathrm{sig}(x)^{1-\eta/2} + \mathrm{sig}(x)^{1+\eta/2})`,
    plain numpy (paper-notes §10).
    """
    a = np.abs(x)
    return math.pi / (eta * T) * (a ** (1.0 - 0.5 * eta) + np.minimum(a, 1e200)
                                  ** (1.0 + 0.5 * eta)) * np.sign(x)


@njit(cache=True)
def phi_flow_rate_into(x: np.ndarray, h: float, T: float, rho: float, cap: float,
                       out: np.ndarray) -> None:
    r"""The mean rate :math:`(x - x^+)/h` of the exact flow of ẋ = −Φ(x) over h (extension).

    :math:`x^+ = x V^+/V` with, for u = V^ρ, the flow of paper-notes §2
    (:math:`e^{-u^+} = \min(1, e^{-u} + h/T)`) and, with the bounded exponential (cap c > 0,
    paper-notes §17), :math:`\dot u = -e^c/T` while u > c before it. Written where an
    explicit step takes :math:`\Phi(x)`, it puts x exactly where the flow would be one step
    later (the consistent discretization of Jiménez-Rodríguez et al., arXiv 2001.08318).
    """
    s = 0.0
    for i in range(x.shape[0]):
        s += x[i] * x[i]
    v = math.sqrt(s)
    if not (TINY < v < 1e150):
        for i in range(x.shape[0]):
            out[i] = 0.0 if v <= TINY else x[i] / h  # beyond range: lands on 0
        return
    u = v ** rho
    t_left = h
    if cap > 0.0 and u > cap:
        rate = math.exp(cap) / T  # du/dt on the capped branch
        if u - cap >= rate * t_left:
            u -= rate * t_left
            t_left = 0.0
        else:
            t_left -= (u - cap) / rate
            u = cap
    if t_left > 0.0:
        z = math.exp(-u) + t_left / T
        u = -math.log(z) if z < 1.0 else 0.0
    v_next = u ** (1.0 / rho) if u > 0.0 else 0.0
    factor = (1.0 - v_next / v) / h
    for i in range(x.shape[0]):
        out[i] = factor * x[i]


@njit(cache=True)
def capped_phi_into(x: np.ndarray, T: float, rho: float, cap: float, out: np.ndarray) -> None:
    r"""Φ with its exponential bounded (extension, paper-notes §17), written into ``out``:
    :math:`\Phi_c(x) = e^{\min(\|x\|^\rho, c)} x/(T\rho\|x\|^\rho)`, so that
    :math:`\|\Phi_c\| = e^{c}\|x\|^{1-\rho}/(T\rho)` where :math:`\|x\|^\rho > c`.
    """
    phi_into(x, T, rho, out)
    s = 0.0
    for i in range(x.shape[0]):
        s += x[i] * x[i]
    v = math.sqrt(s)
    if v < 1e150 and v ** rho > cap:
        g = math.exp(cap) / (T * rho * v ** rho)
        for i in range(x.shape[0]):
            out[i] = g * x[i]


def capped_settling_time_bound(v0: float, T: float, rho: float, cap: float) -> float:
    r"""Settling bound of ẋ = −Φ_c(x) with the exponential bounded at :math:`e^c`
    (paper-notes §17): Lemma 1's :math:`T(1 - e^{-V_0^\rho})` while :math:`V_0^\rho \le c`,
    else :math:`T(1 - e^{-c}) + T e^{-c}(V_0^\rho - c)` [s].
    """
    u0 = float(v0) ** rho
    if cap <= 0.0 or u0 <= cap:
        return settling_time_bound(v0, T, rho)
    return float(T * (-math.expm1(-cap)) + T * math.exp(-cap) * (u0 - cap))


def euler_stability_radius(h: float, T: float, rho: float) -> float:
    r"""The largest ‖x‖ at which explicit Euler of ẋ = −Φ(x) still contracts (paper-notes §17).

    One step multiplies x by 1 − h g(‖x‖), g = e^{u}/(Tρu), u = ‖x‖^ρ; it contracts while
    h g < 2. g is smallest at u = 1 and grows beyond, so the radius solves h e^u = 2Tρu for
    u > 1 (bisection); 0 when even g(1) = e/(Tρ) is too large.
    """
    if h * math.e / (T * rho) >= 2.0:
        return 0.0
    lo, hi = 1.0, EXP_CLIP
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if h * math.exp(mid) / (T * rho * mid) < 2.0:
            lo = mid
        else:
            hi = mid
    return lo ** (1.0 / rho)


def capped_phi_flow(x: np.ndarray, h: float, T: float, rho: float, cap: float) -> np.ndarray:
    r""":func:`exact_phi_flow` of Φ with its exponential bounded at :math:`e^c` (c = 0: none).

    With u = ‖x‖^ρ above c, u falls at the constant rate e^c/T until it reaches c (or h
    runs out); from there :func:`exact_phi_flow` takes the rest of h (paper-notes §17).
    """
    x = np.asarray(x, dtype=np.float64)
    v = float(np.linalg.norm(x))
    if cap <= 0.0 or v < TINY or v ** rho <= cap:
        return exact_phi_flow(x, h, T, rho)
    u, rate = v ** rho, math.exp(cap) / T
    if u - cap >= rate * h:
        return x * ((u - rate * h) ** (1.0 / rho) / v)
    at_cap = x * (cap ** (1.0 / rho) / v)
    return exact_phi_flow(at_cap, h - (u - cap) / rate, T, rho)
