r"""The identified model in the loop (``atc-sim run --identified DIR``).

The observer and the controller use ``DIR/model.urdf`` as their model and its friction
:math:`\hat\tau_f(\dot q)` (``DIR/friction.toml``) is compensated: the controller's torque
:math:`\tau_c` (for the rigid-body model) is applied as :math:`\tau = \tau_c - \hat\tau_f(\dot
q_k)`, and the observer, whose model is then :math:`M\ddot q + C\dot q + G = \tau + \hat\tau_f +
\tau_{ext}`, receives :math:`\tau + \hat\tau_f(\dot q_k)` (= τ_c unless saturated). The arm
itself stays what ``[plant]`` says.

The compensated Coulomb term is smoothed over at least COMPENSATION_VELOCITY: its slope
:math:`f_c / v_s` at rest acts as a negative damping evaluated once per control period, and
with the plant's v_s = 1e-3 rad/s, f_c = 0.5 N m and h = 1e-4 s it exceeds what a light wrist
joint (I ≈ 0.01 kg m², h f_c / (v_s I) = 5) can take; the friction left near a velocity
reversal, :math:`f_c(\tanh(\dot q/v_s) - \tanh(\dot q/v_c))`, is seen by the observer.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ConfigError
from ..model import RobotModel, load_robot
from .friction import FRICTION_FILE, FrictionModel, read_friction
from .outputs import URDF_FILE

COMPENSATION_VELOCITY = 0.01  # [rad/s] smallest smoothing of the compensated Coulomb term


def load_identified(folder: str | Path, robot: RobotModel) -> tuple[RobotModel, FrictionModel]:
    """The identified model (loaded like ``robot``: same locked joints, gravity, package
    folders) and its friction.

    Raises:
        ConfigError: not an identification folder, or other joints than ``robot``'s.
    """
    folder = Path(folder)
    urdf = folder / URDF_FILE
    if not urdf.is_file() or not (folder / FRICTION_FILE).is_file():
        raise ConfigError(f"{folder} is not an 'atc-sim identify' folder (model.urdf and "
                          f"friction.toml expected)", "identified")
    model = load_robot(urdf, lock=list(robot.locked_joints), gravity=robot.gravity,
                       package_dirs=robot.package_dirs)
    if model.joint_names != robot.joint_names:
        raise ConfigError(f"the identified model has joints {list(model.joint_names)}, the "
                          f"robot {list(robot.joint_names)}", "identified")
    return model, read_friction(folder / FRICTION_FILE, model.joint_names)


class FrictionCompensation:
    """The two steps of the module docstring, on the simulator's buffers."""

    def __init__(self, friction: FrictionModel) -> None:
        self.friction = dataclasses.replace(
            friction, coulomb_velocity=max(friction.coulomb_velocity, COMPENSATION_VELOCITY))
        self.estimate = np.zeros(len(friction.joint_names))
        self.model_torque = np.zeros(len(friction.joint_names))

    def compensate(self, tau: np.ndarray, dq: np.ndarray) -> None:
        """τ ← τ_c − τ̂_f(q̇) in place."""
        self.estimate[:] = self.friction.torque(dq)
        tau -= self.estimate

    def observed(self, tau: np.ndarray) -> None:
        """The observer's input of the next step: the applied τ + τ̂_f."""
        self.model_torque[:] = tau + self.estimate

    def metadata(self, folder: str, model: RobotModel) -> dict[str, Any]:
        """What the run's metadata records of the identified model."""
        f = self.friction
        return {"folder": str(folder), "urdf": str(model.urdf_path),
                "dynamics_sha256": model.dynamics_checksum(), "total_mass": model.total_mass,
                "friction": {"viscous": f.viscous.tolist(), "coulomb": f.coulomb.tolist(),
                             "offset": f.offset.tolist(),
                             "coulomb_velocity": f.coulomb_velocity}}
