"""Registered robots: the project's own URDFs and the arms shipped by example-robot-data."""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

from .exceptions import ModelLoadError

GRAVITY = 9.81  # [m/s^2]


@dataclass(frozen=True)
class RobotEntry:
    """A registered robot.

    Attributes:
        name: registry key.
        description: one line for `atc-sim list`.
        relpath: URDF path, relative to the project's `robots/` folder (``origin="project"``) or
            to example-robot-data's ``robots/`` folder (``origin="erd"``).
        origin: ``"project"`` or ``"erd"``.
        lock: joints frozen by default (e.g. grippers).
        home: a posture the default reference oscillates about [rad or m], or () for mid-range.
        ee_frame: the end-effector frame used by contact environments.
        gravity: magnitude of gravity along -z [m/s^2].
    """

    name: str
    description: str
    relpath: str
    origin: str
    lock: tuple[str, ...] = ()
    home: tuple[float, ...] = ()
    ee_frame: str = ""
    gravity: float = GRAVITY
    tags: frozenset[str] = field(default_factory=frozenset)


ROBOTS: dict[str, RobotEntry] = {
    e.name: e
    for e in (
        RobotEntry("twolink", "the paper's 2-link planar arm, Set A (uniform 1 kg, 1 m rods)",
                   "twolink.urdf", "project", ee_frame="tool"),
        RobotEntry("twolink_liu", "2-link planar arm, Set B (J. Liu's textbook, g = 9.8)",
                   "twolink_liu.urdf", "project", ee_frame="tool", gravity=9.8),
        RobotEntry("twolink_continuous", "Set A arm with a continuous first joint (nq = 3, nv = 2)",
                   "twolink_continuous.urdf", "project", ee_frame="tool"),
        RobotEntry("panda", "Franka Emika Panda, 7 joints (fingers locked)",
                   "panda_description/urdf/panda.urdf", "erd",
                   lock=("panda_finger_joint1", "panda_finger_joint2"),
                   home=(0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785), ee_frame="panda_hand_tcp"),
        RobotEntry("ur3", "Universal Robots UR3, 6 joints", "ur_description/urdf/ur3_robot.urdf",
                   "erd", home=(0.0, -1.571, 1.571, -1.571, -1.571, 0.0), ee_frame="tool0"),
        RobotEntry("ur5", "Universal Robots UR5, 6 joints", "ur_description/urdf/ur5_robot.urdf",
                   "erd", home=(0.0, -1.571, 1.571, -1.571, -1.571, 0.0), ee_frame="tool0"),
        RobotEntry("ur10", "Universal Robots UR10, 6 joints", "ur_description/urdf/ur10_robot.urdf",
                   "erd", home=(0.0, -1.571, 1.571, -1.571, -1.571, 0.0), ee_frame="tool0"),
        RobotEntry("kinova", "Kinova Jaco 2 (j2s6s200), 6 joints, three continuous",
                   "kinova_description/robots/kinova.urdf", "erd",
                   ee_frame="j2s6s200_end_effector"),
        RobotEntry("z1", "Unitree Z1, 6 joints (gripper locked)", "z1_description/urdf/z1.urdf",
                   "erd", lock=("jointGripper",), home=(0.0, 1.0, -1.0, 0.0, 0.0, 0.0),
                   ee_frame="link06"),
        RobotEntry("xarm7", "UFactory xArm7, 7 joints", "xarm_description/urdf/xarm7.urdf", "erd",
                   home=(0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0), ee_frame="link_eef"),
        RobotEntry("so100", "SO-100 low-cost arm, 6 joints (the gripper jaw included)",
                   "so_arm_description/urdf/so100.urdf", "erd", ee_frame="jaw"),
        RobotEntry("double_pendulum", "example-robot-data double pendulum, 2 joints",
                   "double_pendulum_description/urdf/double_pendulum.urdf", "erd",
                   ee_frame="link2"),
    )
}


def project_robots_dir() -> Path:
    """The folder of the project's own URDFs (inside the wheel, or `robots/` in a checkout)."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "_robots", here.parent / "robots"):
        if (candidate / "twolink.urdf").is_file():
            return candidate
    raise ModelLoadError("the project's robots/ folder is missing from this installation",
                         str(here))


def example_robot_data_share() -> Path:
    """The `share/` folder that holds `example-robot-data/robots/` (cmeel wheel layout).

    URDFs there reference meshes as ``package://example-robot-data/...``; this folder is the
    package directory that resolves them.
    """
    for entry in sys.path:
        share = Path(entry) / "cmeel.prefix" / "share"
        if (share / "example-robot-data" / "robots").is_dir():
            return share
    raise ModelLoadError(
        "example-robot-data is not installed (pip install example-robot-data)", "sys.path"
    )


def resolve_robot(name: str) -> tuple[RobotEntry, Path, list[Path]]:
    """URDF path and mesh package directories of a registered robot.

    Raises:
        ModelLoadError: the name is not registered; the message lists the names that are.
    """
    try:
        entry = ROBOTS[name]
    except KeyError:
        raise ModelLoadError(
            f"unknown robot {name!r}; registered robots: {', '.join(sorted(ROBOTS))}", "--robot"
        ) from None
    if entry.origin == "project":
        root = project_robots_dir()
        return entry, root / entry.relpath, [root]
    share = example_robot_data_share()
    return entry, share / "example-robot-data" / "robots" / entry.relpath, [share]
