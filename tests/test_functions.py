"""Unit tests of the stabilizing functions (paper-notes §1, §2, §9, §10) against closed forms."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from arbitrary_time.functions import (
    exact_phi_flow,
    f_scalar,
    f_scalar_prime,
    phi,
    phi_e1,
    phi_into,
    predefined_phi,
    predefined_phi_into,
    settling_time_bound,
    singularity_coefficients,
)

T_A = 1.5  # [s] the paper's T_ec
RHO = 1 / 3
BAND = 1e-3  # [rad] the paper's phi_i


def lemma1_v(v0: float, t: np.ndarray, T: float, rho: float) -> np.ndarray:
    """Lemma 1's closed form V(t) = [-ln(e^{-V0^rho} + t/T)]^{1/rho}, 0 after the bound."""
    z = math.exp(-(v0 ** rho)) + np.asarray(t) / T
    return np.where(z < 1.0, (-np.log(np.minimum(z, 1.0))) ** (1.0 / rho), 0.0)


def integrate_phi_flow(x0, T, rho, h, method, horizon):
    """Norms of x_k for x' = -Phi(x) with a fixed step h (explicit Euler or classical RK4)."""
    x = np.array(x0, dtype=float)
    k1, k2, k3, k4 = (np.empty_like(x) for _ in range(4))
    n = int(math.ceil(horizon / h))
    norms = np.empty(n + 1)
    norms[0] = np.linalg.norm(x)
    for k in range(n):
        phi_into(x, T, rho, k1)
        if method == "euler":
            x -= h * k1
        else:
            phi_into(x - 0.5 * h * k1, T, rho, k2)
            phi_into(x - 0.5 * h * k2, T, rho, k3)
            phi_into(x - h * k3, T, rho, k4)
            x -= h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        norms[k + 1] = np.linalg.norm(x)
    return norms


# --- Lemma 1 -----------------------------------------------------------------------------
@pytest.mark.parametrize("rho", [1 / 7, 1 / 3, 1 / 2])
@pytest.mark.parametrize("x0", [[1.0, 0.0], [3.0, -4.0], [0.01, 0.02, -0.02], [20.0, -10.0, 5.0]])
@pytest.mark.parametrize("method", ["euler", "rk4"])
def test_fixed_step_flow_meets_lemma1(rho, x0, method):
    """x' = -Phi(x; Ta, rho) reaches a step-sized band by Ta (1 - exp(-|x0|^rho)) and stays.

    Band: near 0, Phi ~ c |x|^(1-rho) x/|x| with c = 1/(Ta rho). An explicit step overshoots
    0 only once h c |x|^(-rho) > 1, i.e. inside |x| < (h c)^(1/rho), and its limit cycle sits
    at (h c / 2)^(1/rho) (paper-notes §13); we allow (2 h c)^(1/rho), which shrinks like
    h^(1/rho). Timing: the exact flow needs Ta (1 - exp(-B^rho)) ~ 2h/rho to cross the band
    B, so the measured entry may precede the bound by a few h/rho (measured: Euler <= 4.9 h/rho,
    RK4 <= 2 h/rho) and may not exceed it (Lemma 1's upper bound, one step of slack).
    """
    v0 = float(np.linalg.norm(x0))
    bound = settling_time_bound(v0, T_A, rho)
    assert bound == pytest.approx(T_A * (1.0 - math.exp(-(v0 ** rho))), rel=1e-14)
    slack = {"euler": 6.0, "rk4": 3.0}[method]
    for h in (1e-3, 2.5e-4):
        norms = integrate_phi_flow(x0, T_A, rho, h, method, 1.15 * T_A)
        band = (2.0 * h / (T_A * rho)) ** (1.0 / rho)
        outside = np.nonzero(norms > band)[0]
        entry = (outside[-1] + 1) * h  # first step after which |x| stays inside the band
        assert entry <= bound + h, (h, entry, bound)
        assert entry >= bound - slack * h / rho, (h, entry, bound)


def test_band_shrinks_with_step():
    """The residual |x| after settling falls faster than the step (like h^(1/rho))."""
    tails = []
    for h in (1e-3, 5e-4):
        norms = integrate_phi_flow([1.0, -2.0], T_A, RHO, h, "euler", 1.2 * T_A)
        tails.append(norms[-200:].max())
    # h^(1/rho) = h^3: halving h divides the band by 8; require at least 4.
    assert tails[1] < tails[0] / 4.0, tails


@pytest.mark.parametrize("rho", [1 / 7, 1 / 3, 1 / 2])
@pytest.mark.parametrize("x0", [[1.0], [0.3, -0.4], [5.0, 1.0, -2.0]])
def test_exact_flow_matches_closed_form(rho, x0):
    """Composing exact_phi_flow reproduces V(t) and keeps the direction of x0."""
    h = 1e-3
    x = np.array(x0, dtype=float)
    v0 = float(np.linalg.norm(x))
    bound = settling_time_bound(v0, T_A, rho)
    n = int(1.1 * T_A / h)
    t = np.arange(n + 1) * h
    traj = [x]
    for _ in range(n):
        x = exact_phi_flow(x, h, T_A, rho)
        traj.append(x)
    traj = np.array(traj)
    v = np.linalg.norm(traj, axis=1)
    # Rounding only: exp(-V^rho) is accumulated n times (~n eps relative), which near V = 0
    # costs ~1e-13 in V^rho, i.e. far below 1e-12 in V.
    np.testing.assert_allclose(v, lemma1_v(v0, t, T_A, rho), rtol=1e-9, atol=1e-12)
    assert np.all(v[t >= bound + h] == 0.0)
    assert np.all(v[t < bound - h] > 0.0)
    live = v > 0
    np.testing.assert_allclose(traj[live] / v[live, None],
                               np.broadcast_to(np.array(x0) / v0, traj[live].shape), atol=1e-12)


# --- values near 0 and for huge inputs ---------------------------------------------------
def _phi_reference(x: np.ndarray, T: float, rho: float) -> np.ndarray:
    """Phi computed in log space from a scaled norm (independent of the compiled code)."""
    m = np.max(np.abs(x))
    n = m * math.sqrt(float(np.sum((x / m) ** 2)))
    log_g = n ** rho - math.log(T * rho) - rho * math.log(n)
    return np.exp(log_g + np.log(np.abs(x))) * np.sign(x)


def test_phi_is_zero_at_origin():
    assert np.array_equal(phi(np.zeros(3), T_A, RHO), np.zeros(3))
    assert f_scalar(0.0, T_A, RHO) == 0.0
    assert np.array_equal(predefined_phi(np.zeros(2), T_A, RHO), np.zeros(2))
    out, _ = phi_e1(np.zeros(2), T_A, RHO, BAND)
    assert np.array_equal(out, np.zeros(2))


@pytest.mark.parametrize("scale", [1e-320, 1e-300, 1e-200, 1e-150, 1e-12, 1.0, 1e3, 1e8])
def test_phi_accurate_over_scales_without_warnings(scale):
    """Phi matches a log-space reference from subnormal to large inputs, warning-free.

    rtol 1e-12: the two evaluations differ by a few roundings of exp/pow.
    """
    x = scale * np.array([1.0, -0.5, 0.25])
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error")
        out = phi(x, T_A, RHO)
        scalars = [f_scalar(xi, T_A, RHO) for xi in x]
    if scale < 1e-300:  # below the guard TINY = 1e-300: treated as the origin
        assert np.array_equal(out, np.zeros(3))
        return
    np.testing.assert_allclose(out, _phi_reference(x, T_A, RHO), rtol=1e-12)
    for xi, fi in zip(x, scalars):  # the scalar guard is |e| < TINY = 1e-300, elementwise
        expected = _phi_reference(np.array([xi]), T_A, RHO)[0] if abs(xi) >= 1e-300 else 0.0
        assert fi == pytest.approx(expected, rel=1e-12, abs=0.0)


@pytest.mark.parametrize("scale", [1e10, 1e100, 1e154, 1e155, 1e200, 1e300, 1.7e308])
def test_functions_on_huge_inputs_keep_sign_and_grow(scale):
    """Huge inputs give no NaN and no warning; Phi keeps the direction and |Phi(x)| >= |x|.

    The exponential is clipped at exp(700), so the output may overflow to +-inf: that is the
    correct sign of a diverged value, which the simulator then reports. The predefined-time
    function clips |x| at 1e200 inside its superlinear term on purpose (it stays finite), so
    for it only |out| >= min(|x|, 1e200) holds.
    """
    x = scale * np.array([1.0, -0.5, 0.0])
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error")
        outs = {
            "phi": phi(x, T_A, RHO),
            "predefined": predefined_phi(x, T_A, RHO),
            "phi_e1": phi_e1(x, T_A, RHO, BAND)[0],
            "f": np.array([f_scalar(xi, T_A, RHO) for xi in x]),
        }
        slope = phi_e1(x, T_A, RHO, BAND)[1]
        fp = f_scalar_prime(scale, T_A, RHO)
    for name, out in outs.items():
        assert not np.any(np.isnan(out)), name
        assert np.array_equal(np.sign(out), np.sign(x)), (name, out)
        floor = np.minimum(np.abs(x[:2]), 1e200) if name == "predefined" else np.abs(x[:2])
        assert np.all(np.abs(out[:2]) >= floor), (name, out)
    assert not np.any(np.isnan(slope)) and np.all(slope > 0)
    assert fp > 0 and not math.isnan(fp)


def test_phi_monotone_in_norm():
    """|Phi(r u)| increases with r along a fixed direction u (d/dn of e^{n^rho} n^{1-rho} > 0)."""
    u = np.array([0.6, -0.8])
    r = np.logspace(-250, 8, 400)
    mags = [np.max(np.abs(phi(ri * u, T_A, RHO))) for ri in r]  # max-abs: no under/overflow
    assert np.all(np.diff(mags) > 0)


def test_vector_phi_of_one_element_is_scalar_f():
    for e in (-3.0, -1e-4, 2e-7, 0.5, 12.0):
        assert phi(np.array([e]), T_A, RHO)[0] == pytest.approx(f_scalar(e, T_A, RHO),
                                                                 rel=1e-14)


def test_f_prime_matches_finite_difference():
    """f' from paper-notes §2 against a central difference (relative step 1e-6: error ~1e-10)."""
    for e in (-2.0, -0.01, 3e-3, 0.4, 5.0):
        d = 1e-6 * abs(e)
        fd = (f_scalar(e + d, T_A, RHO) - f_scalar(e - d, T_A, RHO)) / (2 * d)
        assert f_scalar_prime(e, T_A, RHO) == pytest.approx(fd, rel=1e-7)


# --- Phi_e1 (paper-notes §9) ---------------------------------------------------------------------
def test_singularity_coefficients_match_spec_table():
    """paper-notes §9 table (Tec1 = 1.5, rho = 1/3, phi = 1e-3), to the digits it prints."""
    assert f_scalar(BAND, T_A, RHO) == pytest.approx(0.022103, abs=5e-7)
    assert f_scalar_prime(BAND, T_A, RHO) == pytest.approx(15.47, abs=5e-3)
    k1, k2 = singularity_coefficients(T_A, RHO, BAND, "paper")
    assert k1 == pytest.approx(36.84, abs=5e-3)
    assert k2 == pytest.approx(-14736, abs=0.5)
    assert k1 + 2 * k2 * BAND == pytest.approx(7.37, abs=5e-3)  # g'(phi), paper variant
    k1, k2 = singularity_coefficients(T_A, RHO, BAND, "c1")
    assert k1 == pytest.approx(28.73, abs=5e-3)
    assert k2 == pytest.approx(-6631, abs=0.5)
    assert k1 + 2 * k2 * BAND == pytest.approx(15.47, abs=5e-3)
    with pytest.raises(ValueError, match="variant"):
        singularity_coefficients(T_A, RHO, BAND, "bogus")


@pytest.mark.parametrize("variant", ["paper", "c1"])
@pytest.mark.parametrize("band", [1e-3, 0.05])
def test_phi_e1_continuity_at_band(variant, band):
    """Both variants are continuous at |e| = phi; only "c1" has a continuous slope there."""
    d = 1e-9 * band
    e = np.array([band - d, band + d, -band + d, -band - d])
    out, slope = phi_e1(e, T_A, RHO, band, variant)
    # Continuity: the jump across the switch is O(d * slope) ~ 1e-9 relative.
    assert out[0] == pytest.approx(out[1], rel=1e-7)
    assert out[2] == pytest.approx(out[3], rel=1e-7)
    assert out[1] == pytest.approx(f_scalar(band, T_A, RHO), rel=1e-7)
    inner, outer = slope[0], slope[1]
    if variant == "c1":
        assert inner == pytest.approx(outer, rel=1e-6)
    else:
        # paper: g'(phi) = zeta rho / phi against f'(phi) (paper-notes §9: 7.37 vs 15.47 at 1e-3)
        zeta = f_scalar(band, T_A, RHO)
        assert inner == pytest.approx(zeta * RHO / band, rel=1e-6)
        assert abs(inner - outer) > 0.1 * outer
    # odd function
    assert out[2] == -out[0] and out[3] == -out[1]


@pytest.mark.parametrize("variant", ["paper", "c1"])
def test_phi_e1_slope_matches_finite_difference_off_switch(variant):
    """The slope Phi_e1' (polynomial or f') equals a central difference away from |e| = phi.

    Steps: 1e-6 |e| relative (truncation ~1e-12 relative, rounding ~1e-10).
    """
    e = np.array([-0.7, -4e-3, -9e-4, -3e-4, 1e-5, 5e-4, 9.9e-4, 1.2e-3, 0.2, 2.0])
    _, slope = phi_e1(e, T_A, RHO, BAND, variant)
    d = 1e-6 * np.abs(e)
    fd = (phi_e1(e + d, T_A, RHO, BAND, variant)[0]
          - phi_e1(e - d, T_A, RHO, BAND, variant)[0]) / (2 * d)
    np.testing.assert_allclose(slope, fd, rtol=1e-6)


def test_phi_e1_branches():
    """Outside the band Phi_e1 = f; inside it is k1 e + k2 sign(e) e^2 (per joint bands)."""
    bands = np.array([1e-3, 1e-2])
    e = np.array([5e-3, 5e-3])
    out, _ = phi_e1(e, T_A, RHO, bands)
    assert out[0] == f_scalar(5e-3, T_A, RHO)
    k1, k2 = singularity_coefficients(T_A, RHO, 1e-2)
    assert out[1] == pytest.approx(k1 * 5e-3 + k2 * 25e-6, rel=1e-14)


# --- predefined-time function (paper-notes §10) ------------------------------------------------
def test_predefined_phi_closed_form():
    x = np.array([-2.0, 0.3, 7.0])
    eta, T = 1 / 3, 1.5
    c = math.pi / (eta * T)
    expected = c * (np.abs(x) ** (1 - eta / 2) + np.abs(x) ** (1 + eta / 2)) * np.sign(x)
    np.testing.assert_allclose(predefined_phi(x, T, eta), expected, rtol=1e-14)


@pytest.mark.parametrize("eta", [1 / 3, 1 / 2])
def test_predefined_time_flow_settles_within_tc(eta):
    """s' = -Phi_pt(s) (explicit Euler) settles within T_c from any s0, at the closed form.

    With z = |s|^(eta/2), z' = -(eta a / 2)(1 + z^2), a = pi/(eta Tc): the time to go from s0
    to a band b is (2 Tc/pi)(atan(s0^(eta/2)) - atan(b^(eta/2))) < Tc. Explicit Euler at
    h = 1e-4 is stable up to s0 = 1e8: the linearized rate a (1 + eta/2) |s|^(eta/2) is at
    most ~520 1/s there (h * rate << 2). The entry time is compared with 2 ms (20 steps) of
    slack for the method's O(h) error.
    """
    Tc, h, band = 1.5, 1e-4, 1e-3
    s0 = np.array([0.1, -1.0, 10.0, -1e3, 1e6, -1e8])
    s = s0.copy()
    tmp = np.empty_like(s)
    n = int(Tc / h) + 1
    inside_since = np.full(s.shape, -1)
    for k in range(1, n + 1):
        predefined_phi_into(s, Tc, eta, tmp)
        s -= h * tmp
        now = np.abs(s) < band
        inside_since[~now] = -1
        inside_since[now & (inside_since < 0)] = k
    assert np.all(inside_since > 0), s
    measured = inside_since * h
    expected = 2 * Tc / math.pi * (np.arctan(np.abs(s0) ** (eta / 2))
                                   - math.atan(band ** (eta / 2)))
    assert np.all(measured <= Tc)
    np.testing.assert_allclose(measured, expected, atol=2e-3)
