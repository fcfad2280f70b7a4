"""Levant's arbitrary-order and filtering differentiators: gains, discrete form, accuracy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arbitrary_time.config import SimulationConfig
from arbitrary_time.exceptions import ParameterError
from arbitrary_time.metrics import measure
from arbitrary_time.observers.momentum_rate import levant_coefficients, levant_gains, levant_update
from arbitrary_time.simulation import simulate

# Non-recursive coefficients as published (Levant, Livne and Yu 2017; two decimals).
PUBLISHED = {1: (1.1, 1.5), 2: (1.1, 2.12, 2.0), 3: (1.1, 3.06, 4.16, 3.0),
             4: (1.1, 4.57, 9.30, 10.03, 5.0), 5: (1.1, 6.75, 20.26, 32.24, 23.72, 7.0)}


@pytest.mark.parametrize("n", sorted(PUBLISHED))
def test_coefficients_match_the_published_table(n):
    np.testing.assert_allclose(levant_coefficients(n), PUBLISHED[n], atol=0.006)


def test_orders_beyond_the_table_are_refused():
    with pytest.raises(ParameterError):
        levant_coefficients(8)
    with pytest.raises(ParameterError):
        simulate(SimulationConfig(duration=0.01, observer_params={
            "rate_source": "levant_filtering", "differentiator_order": 5, "filtering_order": 3}))


def reference_update(x, f, L, nf, h):
    """The discrete differentiator written from its equations, numpy on whole vectors.

    e = w_1 (or z_0 - f); filter states: w_j += h(-λ̃ L^{(j+1)/(n+1)} |e|^{(n-j)/(n+1)} sign e
    + next), next = w_{j+1} (z_0 - f for the last); derivative states: the same injection
    times h plus the Taylor terms Σ_l h^l/l! z_{i+l}.
    """
    n = len(x) - 1
    lam = levant_coefficients(n)
    j = np.arange(n + 1)
    e = x[0] - (f if nf == 0 else 0.0)
    inj = -lam[n - j] * L ** ((j + 1) / (n + 1)) * np.abs(e) ** ((n - j) / (n + 1)) * np.sign(e)
    new = x.copy()
    for i in range(n + 1):
        if i < nf:
            new[i] = x[i] + h * (inj[i] + (x[i + 1] - f if i == nf - 1 else x[i + 1]))
        else:
            taylor = sum(h ** m / math.factorial(m) * x[i + m] for m in range(1, n - i + 1))
            new[i] = x[i] + h * inj[i] + taylor
    return new


@pytest.mark.parametrize("n, nf", [(1, 0), (2, 0), (3, 0), (3, 1), (4, 2)])
def test_compiled_update_matches_the_reference(n, nf):
    """2000 steps on a noisy sine: compiled and numpy twins agree to 1e-12 (they do the same
    arithmetic in a different order; the sign switches are not near rounding here).
    """
    rng = np.random.default_rng(1)
    h, L = 1e-3, 2.0
    kappa, expo = levant_gains(n, L)
    x = np.zeros(n + 1)
    x_ref = x.copy()
    for k in range(2000):
        f = math.sin(k * h) + 1e-3 * rng.standard_normal()
        levant_update(x, f, kappa, expo, nf, h)
        x_ref = reference_update(x_ref, f, L, nf, h)
        assert np.abs(x - x_ref).max() <= 1e-12 * max(1.0, np.abs(x_ref).max()), k


def differentiate(samples, h, n, nf, L, z0=None):
    """Run the differentiator over samples; returns z_1 read before each update (at t_k)."""
    kappa, expo = levant_gains(n + nf, L)
    x = np.zeros(n + nf + 1)
    if z0 is None:
        x[nf] = samples[0]
    else:
        x[nf:] = z0
    out = np.empty(len(samples))
    for k, f in enumerate(samples):
        out[k] = x[nf + 1]
        levant_update(x, f, kappa, expo, nf, h)
    return out


@pytest.mark.parametrize("n", [2, 3])
def test_exact_on_polynomials_of_degree_n(n):
    """On a polynomial of degree n (f^(n+1) = 0), started on the exact derivatives, the
    Taylor-discretized differentiator's only error is its sliding-mode chattering, of order
    L h^n on z_1 (rounding makes e ≠ 0 and the last injection then acts for a step): the
    error stays below 20 L h^n (measured 3.8 and 9.8 L h^n for n = 2, 3) while f' grows
    past 15, i.e. it does not scale with the signal (a first-order finite difference errs
    by h f''/2, ~1e-2 here).
    """
    h = 1e-2
    c = np.arange(1.0, n + 2.0)  # f = Σ c_m t^m / m!
    t = np.arange(500) * h

    def deriv(i):
        return sum(c[m] * t ** (m - i) / math.factorial(m - i) for m in range(i, n + 1))

    z0 = [deriv(i)[0] for i in range(n + 1)]
    z1 = differentiate(deriv(0), h, n, 0, 1.0, z0=z0)
    assert np.abs(deriv(1)).max() > 15
    assert np.abs(z1 - deriv(1)).max() < 20 * h ** n


@pytest.mark.parametrize("n", [1, 2, 3])
def test_sampling_accuracy_order(n):
    """|z_1 - f'| = O(L h^n) on f = sin t (L = 1): halving h divides the converged error by
    about 2^n; accepted between 2^n / 1.6 and 2^n * 1.6 (the constant is not exact at these
    steps).
    """
    errors = []
    for h in (2e-3, 1e-3):
        t = np.arange(int(20 / h)) * h
        z1 = differentiate(np.sin(t), h, n, 0, 1.0)
        errors.append(np.abs(z1 - np.cos(t))[t > 10].max())
    ratio = errors[0] / errors[1]
    assert 2 ** n / 1.6 < ratio < 2 ** n * 1.6, (errors, ratio)


@pytest.mark.parametrize("n, nf", [(1, 0), (2, 0), (3, 0), (2, 2)])
def test_noise_accuracy_exponent(n, nf):
    """With bounded noise ε the first derivative errs by O(L^{1/(n+1)} ε^{n/(n+1)}) (Levant's
    accuracy ε^{(n+1-i)/(n+1)} for the i-th derivative of an order-n differentiator; the
    filtering variant of differentiation order n keeps the same exponent for bounded noise).
    Measured over ε = 1e-6 … 1e-4 at h = 1e-4, L = 1 (sampling error far below): the fitted
    exponent is within 0.12 of n/(n+1) (max-norm errors over 1e5 samples fluctuate; measured
    0.45, 0.65, 0.74 and, filtering 2 + 2, 0.56).
    """
    h = 1e-4
    t = np.arange(int(20 / h)) * h
    rng = np.random.default_rng(3)
    errs = []
    epsilons = (1e-6, 1e-5, 1e-4)
    for eps in epsilons:
        noisy = np.sin(t) + eps * rng.uniform(-1, 1, t.size)
        z1 = differentiate(noisy, h, n, nf, 1.0)
        errs.append(np.abs(z1 - np.cos(t))[t > 10].max())
    slope = np.polyfit(np.log(epsilons), np.log(errs), 1)[0]
    assert abs(slope - n / (n + 1)) < 0.12, (errs, slope)


def test_levant_source_in_the_paper_loop():
    """Order 2 on σ with L = 1000 N m/s² (the defaults): the paper's claims hold without the
    backward difference (measured: e1 in 1.24 s against 3 s, force error settled by 0.52 s).
    """
    cfg = SimulationConfig(reference="paper", q0=(3 * math.pi / 4, math.pi / 4), duration=4.0,
                           environment_params={"sign": "paper"},
                           observer_params={"rate_source": "levant"})
    r = simulate(cfg)
    e1 = measure(r, "e1")
    force = measure(r, "force_error")
    assert e1["pass"] and e1["measured_s"] < 1.5
    assert force["pass"]


@pytest.mark.parametrize("params", [
    {"rate_source": "levant", "differentiator_input": "p"},
    {"rate_source": "levant_filtering", "differentiator_input": "p", "filtering_order": 2},
    {"rate_source": "levant", "differentiator_order": 3},
    {"freeze_on_saturation": True},
])
def test_observer_twin_for_the_levant_inputs_and_the_frozen_adaptation(twolink, params):
    """The combinations the registry-driven twin test does not reach (it varies one switch at
    a time from the defaults): the compiled step against ``reference_step`` at 1e-12, with
    every other period saturated so that the freeze acts.
    """
    from arbitrary_time.observers import ArbitraryTimeObserver

    h = 1e-4
    block, twin = (ArbitraryTimeObserver(twolink, h, params) for _ in range(2))

    def state(k):
        t = k * h
        q = np.array([0.4 * math.sin(3 * t + 1), 0.4 * math.sin(6 * t + 2)])
        dq = np.array([1.2 * math.cos(3 * t + 1), 2.4 * math.cos(6 * t + 2)])
        tau = 5.0 * np.sin(7.0 * t + np.array([1.0, 2.0]))
        return q, dq, twolink.terms(q, dq), tau, 2.0 * np.cos([5.0 * t, 10.0 * t])

    q, dq, terms, _, _ = state(0)
    block.reset(q, dq, terms)
    for k in range(1, 200):
        q, dq, terms, tau, tau_ext = state(k)
        twin.signals.data[:] = block.signals.data
        twin.source.state[:] = block.source.state
        block.saturated[0] = twin.saturated[0] = float(k % 2)
        block.step(q, dq, tau, terms.M, terms.C, terms.G, tau_ext)
        twin.reference_step(q, dq, tau, terms.M, terms.C, terms.G, tau_ext)
        scale = max(1.0, float(np.abs(block.signals.data).max()))
        np.testing.assert_allclose(twin.signals.data, block.signals.data, rtol=0,
                                   atol=1e-12 * scale, err_msg=f"step {k}")
        np.testing.assert_allclose(twin.source.state, block.source.state, rtol=0,
                                   atol=1e-12 * max(1.0, np.abs(block.source.state).max()))
