"""Environments: contact torque J^T f, potentials, the paper's joint spring, prescribed torques."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from arbitrary_time.environments import make_environment

ROBOTS = ["twolink", "panda", "twolink_continuous"]
DELTA = 1e-6  # finite-difference step [rad]


def frame_position(model, q, frame_id, data=None):
    data = data or model.model.createData()
    pin.framesForwardKinematics(model.model, data, q)
    return data.oMf[frame_id].translation.copy()


def fd_jacobian(model, q, frame_id):
    """Linear Jacobian dx/dv of a frame by central differences along each tangent direction.

    Truncation ~DELTA^2 |x'''| ~ 1e-12 m, rounding ~eps/DELTA ~ 1e-10: entries good to 1e-8.
    """
    J = np.zeros((3, model.nv))
    for i in range(model.nv):
        e = np.zeros(model.nv)
        e[i] = DELTA
        J[:, i] = (frame_position(model, model.integrate(q, e), frame_id)
                   - frame_position(model, model.integrate(q, -e), frame_id)) / (2 * DELTA)
    return J


def env_torque(env, model, q, dq, t=0.0):
    out = np.full(model.nv, np.nan)
    env.torque(t, q, dq, out)
    return out


@pytest.mark.parametrize("robot", ROBOTS)
def test_spring_contact_is_jacobian_transpose_force(request, rng, robot):
    """kind = spring: f = -k (x - x0) - c x', tau = J^T f with an independently built J."""
    model = request.getfixturevalue(robot)
    k, c = 800.0, 12.0
    anchor = (0.3, -0.2, 0.4)
    env = make_environment("contact", model, {"kind": "spring", "stiffness": k, "damping": c,
                                              "point": anchor})
    for _ in range(5):
        q = model.random_configuration(rng)
        dq = rng.normal(size=model.nv)
        J = fd_jacobian(model, q, env.frame_id)
        x = frame_position(model, q, env.frame_id)
        f = -k * (x - np.array(anchor)) - c * (J @ dq)
        tau = env_torque(env, model, q, dq)
        # J is good to ~1e-8 per entry, |f| <~ 1e3 N: 1e-4 N m absolute is a safe margin.
        np.testing.assert_allclose(tau, J.T @ f, atol=1e-4 * max(1.0, np.abs(f).max() / 1e3))
        np.testing.assert_allclose(env.signals["f_ext"], f, rtol=1e-7, atol=1e-6)
        np.testing.assert_allclose(env.signals["contact_point"], x, atol=1e-12)


@pytest.mark.parametrize("robot", ROBOTS)
def test_plane_contact_is_jacobian_transpose_force(request, rng, robot):
    """kind = plane: f = max(0, k d + c d') n with depth d = (x0 - x) . n > 0 (d' = -x'.n);
    no force once the frame is outside the wall.
    """
    model = request.getfixturevalue(robot)
    k, c = 1500.0, 20.0
    for _ in range(5):
        q = model.random_configuration(rng)
        dq = 0.1 * rng.normal(size=model.nv)
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        env0 = make_environment("contact", model, {})
        x = frame_position(model, q, env0.frame_id)
        depth = 0.02  # [m]
        env = make_environment("contact", model, {
            "kind": "plane", "stiffness": k, "damping": c, "normal": tuple(n),
            "point": tuple(x + depth * n)})
        J = fd_jacobian(model, q, env.frame_id)
        mag = max(0.0, k * depth - c * float(n @ (J @ dq)))
        np.testing.assert_allclose(env_torque(env, model, q, dq), J.T @ (mag * n), atol=1e-5)
        outside = make_environment("contact", model, {
            "kind": "plane", "normal": tuple(n), "point": tuple(x - depth * n)})
        assert np.array_equal(env_torque(outside, model, q, dq), np.zeros(model.nv))


@pytest.mark.parametrize("robot", ROBOTS)
def test_hunt_crossley_plane_is_jacobian_transpose_force(request, rng, robot):
    """law = hunt_crossley: f = max(0, k d^n (1 + alpha d')) n, against a finite-difference
    Jacobian (1e-8 entries: 1e-5 N m tolerance on torques of ~10 N m).
    """
    model = request.getfixturevalue(robot)
    k, alpha, n_exp = 1500.0, 8.0, 1.5
    for _ in range(5):
        q = model.random_configuration(rng)
        dq = 0.1 * rng.normal(size=model.nv)
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        fid = make_environment("contact", model, {}).frame_id
        x, depth = frame_position(model, q, fid), 0.02
        env = make_environment("contact", model, {
            "kind": "plane", "law": "hunt_crossley", "stiffness": k, "dissipation": alpha,
            "exponent": n_exp, "normal": tuple(n), "point": tuple(x + depth * n)})
        J = fd_jacobian(model, q, fid)
        rate = -float(n @ (J @ dq))
        mag = max(0.0, k * depth ** n_exp * (1.0 + alpha * rate))
        np.testing.assert_allclose(env_torque(env, model, q, dq), J.T @ (mag * n), atol=1e-5)


def test_hunt_crossley_force_is_continuous_at_touch_and_never_pulls(twolink):
    """At touch (d -> 0) Kelvin-Voigt jumps by c d' while Hunt-Crossley starts from 0; leaving
    fast (alpha d' < -1) Hunt-Crossley gives 0, not a pull.
    """
    env = make_environment("contact", twolink, {"law": "hunt_crossley", "stiffness": 1e4,
                                                "dissipation": 10.0})
    kv = make_environment("contact", twolink, {"stiffness": 1e4, "damping": 100.0})
    for d in (1e-9, 1e-6):
        assert env.plane_force(d, 0.02) == pytest.approx(1e4 * d * 1.2, rel=1e-12)
        assert kv.plane_force(d, 0.02) == pytest.approx(1e4 * d + 2.0, rel=1e-12)
    assert env.plane_force(0.0, 0.02) == 0.0 and env.plane_force(-1e-3, 0.02) == 0.0
    assert env.plane_force(1e-3, -0.2) == 0.0  # 1 + alpha d' = -1: would pull
    # at the pressing depth F*/k = 1 mm, alpha = c / F* gives Kelvin-Voigt's damping c
    assert env.plane_force(1e-3, 0.01) == pytest.approx(kv.plane_force(1e-3, 0.01), rel=1e-12)


def _fd_gradient(model, q, U):
    g = np.zeros(model.nv)
    for i in range(model.nv):
        e = np.zeros(model.nv)
        e[i] = DELTA
        g[i] = (U(model.integrate(q, e)) - U(model.integrate(q, -e))) / (2 * DELTA)
    return g


@pytest.mark.parametrize("robot", ROBOTS)
def test_contact_torque_is_minus_potential_gradient(request, rng, robot):
    """With damping 0 both contacts are conservative: tau = -dU/dq with
    U = k/2 |x(q) - x0|^2 (spring) and U = k/2 max(0, d(q))^2 (plane). Central differences of
    U at DELTA = 1e-6: rounding ~ eps U / DELTA ~ 1e-9 N m, truncation ~1e-10.
    """
    model = request.getfixturevalue(robot)
    k = 1000.0
    fid = make_environment("contact", model, {}).frame_id
    for _ in range(4):
        q = model.random_configuration(rng)
        x = frame_position(model, q, fid)
        x0 = x + rng.normal(scale=0.05, size=3)
        spring = make_environment("contact", model, {"kind": "spring", "stiffness": k,
                                                     "damping": 0.0, "point": tuple(x0)})

        def U_spring(qq):
            return 0.5 * k * float(np.sum((frame_position(model, qq, fid) - x0) ** 2))

        np.testing.assert_allclose(env_torque(spring, model, q, np.zeros(model.nv)),
                                   -_fd_gradient(model, q, U_spring), atol=1e-6)
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        p = x + 0.03 * n
        plane = make_environment("contact", model, {"kind": "plane", "stiffness": k,
                                                    "damping": 0.0, "normal": tuple(n),
                                                    "point": tuple(p)})

        def U_plane(qq):
            d = float((p - frame_position(model, qq, fid)) @ n)
            return 0.5 * k * max(0.0, d) ** 2

        np.testing.assert_allclose(env_torque(plane, model, q, np.zeros(model.nv)),
                                   -_fd_gradient(model, q, U_plane), atol=1e-6)


def test_default_contact_point_is_frame_at_home(twolink):
    """point = () puts the plane at the end-effector's home position shifted by -offset n."""
    env = make_environment("contact", twolink, {"offset": 0.1})
    x_home = frame_position(twolink, twolink.home(), env.frame_id)
    np.testing.assert_allclose(env.point, x_home - 0.1 * np.array([0, 0, 1.0]), atol=1e-15)
    assert env.frame == "tool"


def test_joint_spring_paper_value_and_sign(twolink):
    """paper-notes §4: tau_ext(q(0) = (3pi/4, pi/4)) = (23.56, 7.85) N m, positive for q > q_e."""
    env = make_environment("joint_spring", twolink, {"qe": [0.0, 0.0], "sign": "paper"})
    tau = env_torque(env, twolink, np.array([3 * math.pi / 4, math.pi / 4]), np.zeros(2))
    np.testing.assert_allclose(tau, [23.56, 7.85], atol=5e-3)  # the digits of paper-notes §4
    np.testing.assert_allclose(tau, [7.5 * math.pi, 2.5 * math.pi], rtol=1e-15)


@pytest.mark.parametrize("q,expected", [
    ((0.3, -0.2), (3.0, 0.0)),  # one joint beyond q_e, one not: elementwise, one-sided
    ((-0.3, 0.2), (0.0, 2.0)),
    ((-1.0, -1.0), (0.0, 0.0)),
    ((0.0, 0.0), (0.0, 0.0)),  # at q_e exactly
])
def test_joint_spring_elementwise_one_sided(twolink, q, expected):
    env = make_environment("joint_spring", twolink, {"qe": [0.0, 0.0], "sign": "paper"})
    np.testing.assert_allclose(env_torque(env, twolink, np.array(q), np.ones(2)), expected,
                               rtol=1e-15, atol=0)


def test_joint_spring_per_joint_stiffness_and_home_default(twolink, panda):
    env = make_environment("joint_spring", twolink, {"ke": [5.0, 20.0], "qe": [0.1, -0.1],
                                                    "sign": "paper"})
    np.testing.assert_allclose(env_torque(env, twolink, np.array([0.3, 0.0]), np.zeros(2)),
                               [5.0 * 0.2, 20.0 * 0.1], rtol=1e-14)
    env = make_environment("joint_spring", panda, {"sign": "paper"})  # q_e = () means home
    home = panda.home()
    d = np.array([0.1, -0.1, 0.2, -0.2, 0.0, 0.05, -0.05])
    np.testing.assert_allclose(env_torque(env, panda, home + d, np.zeros(7)),
                               10.0 * np.maximum(d, 0.0), atol=1e-14)


def test_joint_spring_on_continuous_joint(twolink_continuous):
    """The continuous joint's displacement is the wrapped angle of q ⊖ q_e."""
    m = twolink_continuous
    env = make_environment("joint_spring", m, {"qe": [1.0, 0.0, 0.0], "sign": "paper"})

    def q_of(a1, a2):
        return np.array([math.cos(a1), math.sin(a1), a2])

    np.testing.assert_allclose(env_torque(env, m, q_of(3 * math.pi / 4, math.pi / 4),
                                          np.zeros(2)), [7.5 * math.pi, 2.5 * math.pi],
                               rtol=1e-12)
    np.testing.assert_allclose(env_torque(env, m, q_of(-3 * math.pi / 4, -0.1), np.zeros(2)),
                               [0.0, 0.0], atol=0)
    # 2 pi + 0.3 wraps to 0.3
    np.testing.assert_allclose(env_torque(env, m, q_of(2 * math.pi + 0.3, 0.0), np.zeros(2)),
                               [3.0, 0.0], rtol=1e-12, atol=1e-12)


def test_prescribed_torque_profiles(twolink):
    q, dq = np.zeros(2), np.zeros(2)
    const = make_environment("torque", twolink, {"torque": [2.0, -1.0]})
    for t in (0.0, 0.5, 100.0):
        assert np.array_equal(env_torque(const, twolink, q, dq, t), [2.0, -1.0])
    step = make_environment("torque", twolink, {"profile": "step", "t0": 0.5, "torque": [3.0]})
    assert np.array_equal(env_torque(step, twolink, q, dq, 0.4999), [0.0, 0.0])
    assert np.array_equal(env_torque(step, twolink, q, dq, 0.5), [3.0, 3.0])
    assert np.array_equal(env_torque(step, twolink, q, dq, 9.0), [3.0, 3.0])
    imp = make_environment("torque", twolink, {"profile": "impulse", "t0": 0.5, "width": 0.1,
                                               "torque": [1.0, 2.0]})
    for t, on in ((0.49, False), (0.5, True), (0.59, True), (0.6, False), (1.0, False)):
        assert np.array_equal(env_torque(imp, twolink, q, dq, t), [1.0, 2.0] if on else [0, 0])


def test_no_contact_is_zero(panda):
    env = make_environment("none", panda)
    assert np.array_equal(env_torque(env, panda, panda.home(), np.ones(7)), np.zeros(7))
