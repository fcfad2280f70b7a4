"""Reference trajectories: closed forms and derivatives consistent with sample()."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arbitrary_time.exceptions import ConfigError
from arbitrary_time.references import make_reference
from arbitrary_time.testing import dense_natural_curvatures

D = 1e-5  # [s] central-difference step: truncation D^2/6 |x'''| ~ 1e-10, rounding ~1e-11


def tangent_fd(model, q_plus, q_minus, dt):
    """(q(t+D) ⊖ q(t-D)) / (2D) on the configuration manifold, row by row."""
    return np.array([model.difference(a, b) for a, b in zip(q_plus, q_minus)]) / (2 * dt)


def check_derivatives(ref, model, t, rtol=1e-6):
    """dq_d and ddq_d equal central differences of sample() (tolerance scaled by the signal)."""
    q, dq, ddq = ref.sample(t)
    qp, dqp, _ = ref.sample(t + D)
    qm, dqm, _ = ref.sample(t - D)
    fd_dq = tangent_fd(model, qp, qm, D)
    fd_ddq = (dqp - dqm) / (2 * D)
    np.testing.assert_allclose(dq, fd_dq, rtol=rtol, atol=rtol * max(1.0, np.abs(dq).max()))
    np.testing.assert_allclose(ddq, fd_ddq, rtol=rtol,
                               atol=rtol * max(1.0, np.abs(ddq).max()))
    return q, dq, ddq


@pytest.mark.parametrize("robot", ["twolink", "panda", "twolink_continuous"])
def test_sinusoid_closed_form_and_derivatives(request, robot):
    model = request.getfixturevalue(robot)
    n = model.nv
    amp = tuple(0.1 + 0.05 * np.arange(n))
    freq = tuple(0.2 + 0.1 * np.arange(n))
    phase = tuple(0.3 * np.arange(n))
    ref = make_reference("sinusoid", model, {"amplitude": amp, "frequency": freq,
                                             "phase": phase})
    t = np.linspace(0.05, 3.0, 37)
    q, dq, ddq = check_derivatives(ref, model, t)
    center = model.difference(model.home(), model.neutral())
    w = 2 * np.pi * np.array(freq)
    theta = center + np.array(amp) * np.sin(np.outer(t, w) + phase)
    # q_d = neutral ⊕ theta (abelian joints: exact up to rounding)
    np.testing.assert_allclose([model.difference(qi, model.neutral()) for qi in q],
                               theta, atol=1e-12)
    np.testing.assert_allclose(ddq, -(w ** 2) * (theta - center), atol=1e-12)
    if not model.is_vector_space:  # (cos, sin) pairs stay on the unit circle
        np.testing.assert_allclose(q[:, 0] ** 2 + q[:, 1] ** 2, 1.0, atol=1e-14)


def test_paper_reference_closed_form(twolink):
    ref = make_reference("paper", twolink)
    t = np.linspace(0.0, 10.0, 101)
    q, dq, ddq = check_derivatives(ref, twolink, t[1:])
    q, dq, ddq = ref.sample(t)
    w = np.array([0.35 * math.pi, 0.2 * math.pi])
    np.testing.assert_allclose(q, 0.5 * np.sin(np.outer(t, w)), atol=1e-15)
    np.testing.assert_allclose(dq, 0.5 * w * np.cos(np.outer(t, w)), atol=1e-15)
    np.testing.assert_allclose(ddq, -0.5 * w ** 2 * np.sin(np.outer(t, w)), atol=1e-15)


def test_paper_reference_on_continuous_arm(twolink_continuous):
    ref = make_reference("paper", twolink_continuous)
    t = np.linspace(0.1, 5.0, 23)
    q, _, _ = check_derivatives(ref, twolink_continuous, t)
    np.testing.assert_allclose(np.arctan2(q[:, 1], q[:, 0]), 0.5 * np.sin(0.35 * math.pi * t),
                               atol=1e-14)


def test_paper_reference_needs_two_joints(panda):
    with pytest.raises(ConfigError, match="2-joint"):
        make_reference("paper", panda)


def write_csv(path, t, theta, header=True):
    lines = ["t," + ",".join(f"j{i}" for i in range(theta.shape[1]))] if header else []
    lines += [",".join(repr(float(v)) for v in (ti, *row)) for ti, row in zip(t, theta)]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


@pytest.mark.parametrize("robot", ["twolink", "twolink_continuous"])
def test_csv_spline_interpolates_and_is_c2(request, tmp_path, robot):
    """Natural cubic spline: through every knot, C2 across knots, zero curvature at the ends,
    derivatives consistent with sample() inside the intervals, O(h^4) accurate for smooth data.
    """
    model = request.getfixturevalue(robot)
    knots = np.linspace(0.0, 2.0, 41)  # h = 0.05 s
    theta = np.column_stack([0.4 * np.sin(1.3 * knots), 0.2 * np.cos(2.1 * knots) - 0.1])
    ref = make_reference("csv", model, {"path": write_csv(tmp_path / "r.csv", knots, theta)})
    # through the knots
    q, dq, ddq = ref.joint_coordinates(knots)
    np.testing.assert_allclose(q, theta, atol=1e-14)
    np.testing.assert_allclose(ddq[[0, -1]], 0.0, atol=1e-12)  # natural end conditions
    # C2: values just left and right of interior knots agree to O(eps) * slope
    eps = 1e-9
    inner = knots[1:-1]
    for k, name in enumerate(("q", "dq", "ddq")):
        left = ref.joint_coordinates(inner - eps)[k]
        right = ref.joint_coordinates(inner + eps)[k]
        np.testing.assert_allclose(left, right, atol=1e-6, err_msg=name)
    # derivatives vs finite differences of sample(), away from the knots (third derivative
    # jumps there)
    t = knots[3:-3] + 0.0173
    check_derivatives(ref, model, t)
    # accuracy against the function sampled: O(h^4 |f''''|) ~ 1e-5 in the interior (natural
    # end conditions cost O(h^2) near the ends, so the first and last 0.3 s are skipped)
    tt = np.linspace(0.3, 1.7, 50)
    qq = ref.joint_coordinates(tt)[0]
    exact = np.column_stack([0.4 * np.sin(1.3 * tt), 0.2 * np.cos(2.1 * tt) - 0.1])
    np.testing.assert_allclose(qq, exact, atol=2e-5)


def _dense_natural_spline(knots, y, t):
    """Independent reference: the textbook natural spline, its knot curvatures by a dense
    solve (:func:`~arbitrary_time.testing.dense_natural_curvatures`), evaluated piecewise.
    """
    n, m = len(knots), dense_natural_curvatures(knots, y)
    i = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, n - 2)
    hi = (knots[i + 1] - knots[i])[:, None]
    a = (knots[i + 1][:, None] - t[:, None]) / hi
    b = 1.0 - a
    q = a * y[i] + b * y[i + 1] + ((a ** 3 - a) * m[i] + (b ** 3 - b) * m[i + 1]) * hi ** 2 / 6
    dq = (y[i + 1] - y[i]) / hi + ((1 - 3 * a ** 2) * m[i] + (3 * b ** 2 - 1) * m[i + 1]) * hi / 6
    return q, dq, a * m[i] + b * m[i + 1]


def test_csv_matches_the_dense_natural_spline(twolink, tmp_path):
    """The O(n) Thomas solve agrees with the dense n x n solution to rounding (values of O(1),
    so 1e-12 absolute is a few ulps; measured 3e-15, 6e-14 and 9e-13: the second derivative
    carries the 1/h^2 ~ 400 of the curvature system, hence 1e-11 for it).
    """
    rng = np.random.default_rng(7)
    knots = np.cumsum(rng.uniform(0.05, 0.3, 15))  # non-uniform knots
    theta = rng.normal(size=(15, 2))
    ref = make_reference("csv", twolink, {"path": write_csv(tmp_path / "r.csv", knots, theta)})
    t = np.linspace(knots[0], knots[-1], 301)
    q, dq, ddq = ref.sample(t)
    dense = _dense_natural_spline(knots, theta, t)
    np.testing.assert_allclose(q, dense[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(dq, dense[1], rtol=0, atol=1e-11)
    np.testing.assert_allclose(ddq, dense[2], rtol=0, atol=1e-11)


def test_csv_errors(twolink, tmp_path):
    t = np.linspace(0, 1, 5)
    good = np.zeros((5, 2))
    ref = make_reference("csv", twolink, {"path": write_csv(tmp_path / "g.csv", t, good)})
    with pytest.raises(ConfigError, match="CSV covers"):
        ref.sample(np.array([0.0, 1.5]))
    with pytest.raises(ConfigError, match="not found"):
        make_reference("csv", twolink, {"path": str(tmp_path / "missing.csv")})
    with pytest.raises(ConfigError, match="columns"):
        make_reference("csv", twolink, {"path": write_csv(tmp_path / "c.csv", t,
                                                          np.zeros((5, 3)))})
    with pytest.raises(ConfigError, match="increasing"):
        make_reference("csv", twolink, {"path": write_csv(tmp_path / "i.csv", t[::-1], good)})
    bad = tmp_path / "n.csv"
    bad.write_text("t,a,b\n0,1,x\n1,2,3\n")
    with pytest.raises(ConfigError, match="non-numeric"):
        make_reference("csv", twolink, {"path": str(bad)})
