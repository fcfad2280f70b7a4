"""Mimic joints: the dynamics of a model with mimic joints against the same URDF without them.

Independent reference: with the mimic joints made independent (the *expanded* model, built by
Pinocchio from the URDF with ``mimic=False``) and the constraint q_e = E q + c (E constant), the
reduced Lagrangian gives M = Eᵀ M_e E, τ = Eᵀ rnea_e(q_e, E v, E a), G = Eᵀ G_e, and
Ṁ = C + Cᵀ with C v = Eᵀ C_e E v. Each is compared at 1e-12 relative (round-off of a few
recursive passes over ten bodies is ~1e-15). A passive simulation (no torque, no contact)
must conserve the expanded model's energy to RK4's truncation error. Panda's finger pair uses
multiplier -0.7 and offset 0.01 so that neither is the identity.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import arbitrary_time as at
from arbitrary_time.check import check_robot
from arbitrary_time.environments import make_environment
from arbitrary_time.exceptions import URDFDefectWarning, URDFValidationError
from arbitrary_time.integrators import Plant

PANDA = Path(__file__).parent / "urdf_thirdparty" / "pybullet" / "franka_panda" / "panda.urdf"
A, B = -0.7, 0.01
TEXT = PANDA.read_text().replace(
    '<mimic joint="panda_finger_joint1"/>',
    f'<mimic joint="panda_finger_joint1" multiplier="{A}" offset="{B}"/>')
RTOL = 1e-12


def load(text: str = TEXT, **kwargs) -> at.RobotModel:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", URDFDefectWarning)
        return at.load_robot(text, **kwargs)


@pytest.fixture(scope="module")
def robot() -> at.RobotModel:
    return load()


@pytest.fixture(scope="module")
def expanded() -> tuple[pin.Model, np.ndarray]:
    """Pinocchio's model of the same URDF with the second finger independent, and E."""
    model = pin.buildModelFromXML(TEXT, mimic=False)
    E = np.zeros((9, 8))
    E[:8, :8] = np.eye(8)
    E[8, 7] = A
    return model, E


def states(robot: at.RobotModel, n: int = 4):
    rng = np.random.default_rng(1)
    for _ in range(n):
        yield (robot.random_configuration(rng), rng.standard_normal(robot.nv),
               rng.standard_normal(robot.nv))


def q_expanded(q: np.ndarray) -> np.ndarray:
    return np.r_[q, A * q[7] + B]


def test_mimic_joint_has_no_coordinate(robot: at.RobotModel) -> None:
    assert robot.nq == robot.nv == 8
    assert "panda_finger_joint2" not in robot.joint_names
    (mimic,) = robot.mimic_joints
    assert (mimic.joint, mimic.leader, mimic.multiplier, mimic.offset) == \
        ("panda_finger_joint2", "panda_finger_joint1", A, B)
    q, v, _ = next(states(robot))
    assert np.array_equal(robot.integrate(q, v, 0.1), q + 0.1 * v)
    assert np.allclose(robot.difference(q + v, q), v, rtol=0, atol=1e-15)


def test_dynamics_equal_the_reduced_expanded_model(robot, expanded) -> None:
    model, E = expanded
    data = model.createData()
    for q, v, a in states(robot):
        qe = q_expanded(q)
        M, C, G = robot.compute_mcg(q, v)
        M_ref = E.T @ pin.crba(model, data, qe) @ E
        C_ref = E.T @ pin.computeCoriolisMatrix(model, data, qe, E @ v) @ E
        G_ref = E.T @ pin.computeGeneralizedGravity(model, data, qe)
        tau_ref = E.T @ pin.rnea(model, data, qe, E @ v, E @ a)
        scale = np.abs(M_ref).max()
        assert np.abs(M - M_ref).max() <= RTOL * scale
        assert np.abs(C - C_ref).max() <= RTOL * max(np.abs(C_ref).max(), scale)
        assert np.abs(G - G_ref).max() <= RTOL * np.abs(G_ref).max()
        tau = robot.inverse_dynamics(q, v, a)
        assert np.abs(tau - tau_ref).max() <= RTOL * np.abs(tau_ref).max()
        acc = robot.forward_dynamics(q, v, tau_ref)
        assert np.abs(acc - a).max() <= 1e-10 * np.abs(a).max()


def test_check_passes_with_the_fingers_unlocked(robot) -> None:
    report = check_robot(robot, samples=3)
    assert report.passed, report.reason
    assert report.identity("kinematics").value < 1e-9  # yourdfpy moves the follower itself


def test_passive_motion_conserves_the_expanded_energy(robot, expanded) -> None:
    model, E = expanded
    data = model.createData()
    plant = Plant(robot, make_environment("none", robot, {}), "rk4", 1e-4)
    q, v, _ = next(states(robot))
    v *= 0.5

    def energy(q, v):
        qe, ve = q_expanded(q), E @ v
        return pin.computeKineticEnergy(model, data, qe, ve) + \
            pin.computePotentialEnergy(model, data, qe)

    start = energy(q, v)
    for _ in range(500):
        plant.step(0.0, q, v, np.zeros(robot.nv), 1)
    assert abs(energy(q, v) - start) <= 1e-7 * abs(start)


def test_locking_the_leader_freezes_the_follower_at_its_offset(robot) -> None:
    locked = load(lock=("panda_finger_joint1",))
    assert locked.nv == 7 and set(locked.locked_joints) == {"panda_finger_joint1",
                                                           "panda_finger_joint2"}
    free = robot.home()
    free[7] = 0.0
    frame = "panda_rightfinger"
    for model, q in ((robot, free), (locked, free[:7])):
        data = model.model.createData()
        pin.framesForwardKinematics(model.model, data, q)
        if model is robot:
            reference = data.oMf[model.frame_id(frame)].translation.copy()
        else:
            assert np.allclose(data.oMf[model.frame_id(frame)].translation, reference,
                               rtol=0, atol=1e-12)
    assert check_robot(locked, samples=2).passed


def test_chains_resolve_to_the_independent_leader() -> None:
    text = PANDA.read_text().replace(  # finger 2 mimics joint 7's follower chain: 2 -> 1 -> 7
        '<limit effort="20" lower="0.0" upper="0.04" velocity="0.2"/>\n  </joint>',
        '<limit effort="20" lower="0.0" upper="0.04" velocity="0.2"/>\n'
        '    <mimic joint="panda_joint7" multiplier="0.01" offset="0.02"/>\n  </joint>', 1)
    text = text.replace('<mimic joint="panda_finger_joint1"/>',
                        '<mimic joint="panda_finger_joint1" multiplier="2" offset="0.001"/>')
    chained = load(text)
    by_joint = {m.joint: m for m in chained.mimic_joints}
    assert by_joint["panda_finger_joint1"].leader == "panda_joint7"
    second = by_joint["panda_finger_joint2"]
    assert second.leader == "panda_joint7"
    assert second.multiplier == pytest.approx(0.02) and second.offset == pytest.approx(0.041)
    assert chained.nv == 7 and check_robot(chained, samples=2).passed


@pytest.mark.parametrize("mimic, reason", [
    ('<mimic joint="panda_joint99"/>', "not defined"),
    ('<mimic joint="panda_finger_joint2"/>', "the joint itself"),
    ('<mimic/>', "no joint attribute"),
    ('<mimic joint="panda_finger_joint1" multiplier="nan"/>', "not a finite number"),
])
def test_bad_mimic_is_an_error(mimic: str, reason: str) -> None:
    text = PANDA.read_text().replace('<mimic joint="panda_finger_joint1"/>', mimic)
    with pytest.raises(URDFValidationError, match=reason) as info:
        at.load_robot(text)
    assert info.value.element == "panda_finger_joint2" and info.value.line == 323


def test_mimic_cycle_is_an_error() -> None:
    text = PANDA.read_text().replace(
        '<limit effort="20" lower="0.0" upper="0.04" velocity="0.2"/>\n  </joint>',
        '<limit effort="20" lower="0.0" upper="0.04" velocity="0.2"/>\n'
        '    <mimic joint="panda_finger_joint2"/>\n  </joint>', 1)
    with pytest.raises(URDFValidationError, match="form a cycle"):
        at.load_robot(text)
