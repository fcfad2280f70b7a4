"""RobotModel and load_robot against independent references.

References: the closed-form 2R model of paper-notes §3, central finite differences, Pinocchio's
RNEA called directly on a fresh ``data`` workspace, and the twolink arm for its continuous-joint
twin. Every tolerance is explained where it is used.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from arbitrary_time.check import check_robot
from arbitrary_time.exceptions import ModelLoadError
from arbitrary_time.model import DynamicsTerms, RobotModel, load_robot
from arbitrary_time.robots import ROBOTS

IDENTITY_ROBOTS = ("twolink", "twolink_continuous", "panda", "ur5", "kinova")
STATES = 10  # random states per robot and identity

# Round-off of CRBA/RNEA/ABA is ~1e-15 relative for these arms (at most ~1e-13 after the ABA
# round trip, whose error grows with cond(M) <= 4e3 here); a modelling error is O(1).
ALGEBRAIC_RTOL = 1e-9
# Central difference with a 1e-6 s step: truncation ~1e-12, round-off ~2e-16 / 1e-6 = 2e-10,
# both relative to max|M| max|v|; a wrong C is off by O(1).
FD_STEP = 1e-6
FD_RTOL = 1e-5


@functools.cache
def robot(name: str) -> RobotModel:
    """A registered robot, loaded once per test session."""
    return load_robot(name)


def random_state(model: RobotModel, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """q uniform in the joint ranges, v standard normal [rad/s]."""
    return model.random_configuration(rng), rng.standard_normal(model.nv)


def max_rel(a: np.ndarray, b: np.ndarray, scale: float | None = None) -> float:
    """max|a - b| divided by ``scale`` (default: the larger of max|a|, max|b|)."""
    if scale is None:
        scale = max(np.abs(a).max(), np.abs(b).max())
    return float(np.abs(a - b).max() / scale)


# --- identities on random states ---------------------------------------------------------------
@pytest.mark.parametrize("name", IDENTITY_ROBOTS)
def test_mass_matrix_is_symmetric_positive_definite(name: str, rng: np.random.Generator) -> None:
    model = robot(name)
    for _ in range(STATES):
        q, v = random_state(model, rng)
        M = model.terms(q, v).M
        # crba's upper triangle is mirrored, so symmetry is exact (atol 0).
        np.testing.assert_array_equal(M, M.T)
        # Cholesky succeeds only for a positive-definite matrix; also bound the conditioning
        # well above round-off (eigvalsh is accurate to a few eps * lambda_max).
        np.linalg.cholesky(M)
        eig = np.linalg.eigvalsh(M)
        assert eig[0] > 1e-12 * eig[-1]


@pytest.mark.parametrize("name", IDENTITY_ROBOTS)
def test_coriolis_matches_finite_difference_of_mass_matrix(name: str,
                                                           rng: np.random.Generator) -> None:
    model = robot(name)
    for _ in range(STATES):
        q, v = random_state(model, rng)
        terms = model.terms(q, v)
        m_plus = model.terms(model.integrate(q, v, FD_STEP), v).M
        m_minus = model.terms(model.integrate(q, v, -FD_STEP), v).M
        m_dot = (m_plus - m_minus) / (2 * FD_STEP)
        scale = np.abs(terms.M).max() * np.abs(v).max()  # size of Mdot [kg m^2/s]
        assert max_rel(m_dot, terms.C + terms.C.T, scale) < FD_RTOL


@pytest.mark.parametrize("name", IDENTITY_ROBOTS)
def test_bias_equals_rnea_at_zero_acceleration(name: str, rng: np.random.Generator) -> None:
    model = robot(name)
    data = model.model.createData()  # Pinocchio directly, not through RobotModel
    for _ in range(STATES):
        q, v = random_state(model, rng)
        terms = model.terms(q, v)
        tau = pin.rnea(model.model, data, q, v, np.zeros(model.nv))
        assert max_rel(terms.C @ v + terms.G, tau) < ALGEBRAIC_RTOL


@pytest.mark.parametrize("name", IDENTITY_ROBOTS)
def test_forward_dynamics_inverts_inverse_dynamics(name: str, rng: np.random.Generator) -> None:
    model = robot(name)
    for _ in range(STATES):
        q, v = random_state(model, rng)
        a = rng.standard_normal(model.nv)
        back = model.forward_dynamics(q, v, model.inverse_dynamics(q, v, a))
        assert max_rel(back, a) < ALGEBRAIC_RTOL


# --- closed form of paper-notes §3 ----------------------------------------------------------
def closed_form(p: tuple[float, ...], g: float, q: np.ndarray,
                v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M, C, G of the planar 2R arm in paper-notes §3's (p1..p5, g) form, q from horizontal."""
    p1, p2, p3, p4, p5 = p
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    c1, c12 = np.cos(q[0]), np.cos(q[0] + q[1])
    M = np.array([[p1 + p2 + 2 * p3 * c2, p2 + p3 * c2], [p2 + p3 * c2, p2]])
    C = p3 * s2 * np.array([[-v[1], -(v[0] + v[1])], [v[0], 0.0]])
    G = np.array([p4 * g * c1 + p5 * g * c12, p5 * g * c12])
    return M, C, G


def set_a() -> tuple[float, ...]:
    """Set A (uniform rods) mapped from a, b, d of paper-notes §3 to p1..p5."""
    m, length, lc, inertia = 1.0, 1.0, 0.5, 1.0 / 12.0
    a = 2 * inertia + m * lc**2 + m * (length**2 + lc**2)
    b = m * length * lc
    d = inertia + m * lc**2
    return (a - d, d, b, m * lc + m * length, m * lc)


@pytest.mark.parametrize("name, p, g", [
    ("twolink", set_a(), 9.81),
    ("twolink_liu", (2.9, 0.76, 0.87, 3.04, 0.87), 9.8),
])
def test_two_link_matches_closed_form(name: str, p: tuple[float, ...], g: float,
                                      rng: np.random.Generator) -> None:
    model = robot(name)
    assert model.gravity == g
    for _ in range(STATES):
        q = rng.uniform(-np.pi, np.pi, 2)
        v = rng.standard_normal(2)
        terms = model.terms(q, v)
        # Entries are O(1..30); Pinocchio's round-off is ~1e-14, so 1e-10 absolute is far
        # from both round-off and any parameter or sign error.
        for got, want in zip((terms.M, terms.C, terms.G), closed_form(p, g, q, v)):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-10)


def test_continuous_arm_equals_twolink(twolink: RobotModel, twolink_continuous: RobotModel,
                                       rng: np.random.Generator) -> None:
    for _ in range(STATES):
        theta, q2 = rng.uniform(-np.pi, np.pi, 2)
        v = rng.standard_normal(2)
        tau = rng.standard_normal(2)
        q = np.array([theta, q2])
        qc = np.array([np.cos(theta), np.sin(theta), q2])
        ref, cont = twolink.terms(q, v), twolink_continuous.terms(qc, v)
        # Same arithmetic up to how cos/sin of theta enter: agreement to round-off (1e-12).
        for got, want in zip((cont.M, cont.C, cont.G), (ref.M, ref.C, ref.G)):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
        np.testing.assert_allclose(twolink_continuous.forward_dynamics(qc, v, tau),
                                   twolink.forward_dynamics(q, v, tau), rtol=0, atol=1e-10)


# --- registry, configuration space -------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_every_registered_robot_loads_and_passes_check(name: str) -> None:
    model = robot(name)
    assert model.name == name
    report = check_robot(model)
    assert report.passed, report.reason


@pytest.mark.parametrize("name, nq, nv", [("twolink_continuous", 3, 2), ("kinova", 9, 6)])
def test_continuous_joints_have_nq_different_from_nv(name: str, nq: int, nv: int) -> None:
    model = robot(name)
    assert (model.nq, model.nv) == (nq, nv)
    assert not model.is_vector_space
    assert "continuous" in model.joint_types
    assert check_robot(model).passed


@pytest.mark.parametrize("name", ["kinova", "twolink_continuous"])
def test_integrate_inverts_difference(name: str, rng: np.random.Generator) -> None:
    model = robot(name)
    for _ in range(STATES):
        q0, q1 = model.random_configuration(rng), model.random_configuration(rng)
        dq = model.difference(q1, q0)
        assert dq.shape == (model.nv,)
        # Angles recovered by atan2 and re-applied: exact up to round-off (1e-12).
        np.testing.assert_allclose(model.integrate(q0, dq), q1, rtol=0, atol=1e-12)


# --- load_robot errors and options -------------------------------------------------------------
def test_unknown_name_lists_registered_robots() -> None:
    with pytest.raises(ModelLoadError) as info:
        load_robot("no_such_robot")
    assert "no_such_robot" in str(info.value)
    assert all(name in str(info.value) for name in ROBOTS)


def test_missing_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "absent.urdf"
    with pytest.raises(ModelLoadError, match="not found") as info:
        load_robot(path)
    assert str(path) in str(info.value)


def test_locking_an_unknown_joint_lists_the_joints() -> None:
    with pytest.raises(ModelLoadError, match="elbow") as info:
        load_robot("twolink", lock=("elbow",))
    assert "joint1" in str(info.value) and "joint2" in str(info.value)


def test_panda_locks_its_fingers_by_default(panda: RobotModel) -> None:
    assert panda.nv == 7
    assert set(panda.locked_joints) == {"panda_finger_joint1", "panda_finger_joint2"}
    unlocked = load_robot("panda", lock=())
    assert unlocked.nv == 8  # the second finger mimics the first: no coordinate of its own
    assert unlocked.locked_joints == ()
    assert [(m.joint, m.leader) for m in unlocked.mimic_joints] == [
        ("panda_finger_joint2", "panda_finger_joint1")]
    leader_only = load_robot("panda", lock=("panda_finger_joint1",))
    assert leader_only.nv == 7 and "panda_finger_joint2" in leader_only.locked_joints


FLOATING_URDF = """<?xml version="1.0"?>
<robot name="floating_arm">
  <link name="world"/>
  <link name="base">
    <inertial><mass value="1"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
  </link>
  <link name="link1">
    <inertial><origin xyz="0.5 0 0"/><mass value="1"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.0833" iyz="0" izz="0.0833"/></inertial>
  </link>
  <joint name="root" type="floating">
    <parent link="world"/><child link="base"/>
  </joint>
  <joint name="joint1" type="revolute">
    <parent link="base"/><child link="link1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/>
  </joint>
</robot>
"""


def test_floating_base_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "floating.urdf"
    path.write_text(FLOATING_URDF)
    # The URDF validator or load_robot's own joint check may refuse it; both name the file.
    with pytest.raises(ModelLoadError) as info:
        load_robot(path)
    assert str(path) in str(info.value)
    assert "fixed-base" in str(info.value)


# --- DynamicsTerms -----------------------------------------------------------------------------
def test_terms_are_read_only_copies(panda: RobotModel, rng: np.random.Generator) -> None:
    q, v = random_state(panda, rng)
    terms = panda.terms(q, v)
    kept = terms.M.copy()
    panda.terms(*random_state(panda, rng))  # reuses the workspace
    np.testing.assert_array_equal(terms.M, kept)
    for array in terms:
        assert not array.flags.writeable
        with pytest.raises(ValueError):
            array[0] = 1.0
    # p is M v by definition; the same product, so exact.
    np.testing.assert_array_equal(terms.p, terms.M @ terms.dq)


def test_dynamics_terms_are_immutable(twolink: RobotModel) -> None:
    terms = twolink.terms(twolink.neutral(), np.zeros(2))
    assert isinstance(terms, DynamicsTerms)
    with pytest.raises(AttributeError):
        terms.M = np.eye(2)  # type: ignore[misc]


def test_terms_refuse_wrong_shapes(twolink_continuous: RobotModel) -> None:
    with pytest.raises(ModelLoadError, match="shape"):
        twolink_continuous.terms(np.zeros(2), np.zeros(2))
