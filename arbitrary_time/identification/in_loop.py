r"""The identified model in the loop (``atc-sim run --identified DIR``).

The observer and the controller use ``DIR/model.urdf`` as their model and its friction
:math:`\hat\tau_f(\dot q) = -\hat b\dot q - \hat f_c\tanh(\dot q/v_s)` (``DIR/friction.toml``)
is compensated. The controller's torque :math:`\tau_c` (for the rigid-body model) is applied
as :math:`\tau = \tau_c + \hat b\dot q_k + \hat f_c\tanh(\dot q_{r,k}/v_s) + \hat o`: the
Coulomb part in the direction of the reference velocity :math:`\dot q_r` (feedforward). With
the measured velocity instead, its slope :math:`f_c/v_s` at rest is a negative damping
evaluated once per period (h f_c/(v_s I) = 5 on Panda's wrist at h = 1e-4 s), and smoothing it
enough lets a joint stick near a reversal with too little compensation: measured on the Panda
free-space run, e1 0.07 rad at v_c = 0.01 rad/s; with q̇_r, 3e-6 rad after 3 s.
The observer, whose model is :math:`M\ddot q + C\dot q + G = \tau + \tau_f + \tau_{ext}`,
receives :math:`\tau + \hat\tau_f(\dot q_k)`, the identified friction at the measured
velocity. The arm itself stays what ``[plant]`` says.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ConfigError
from ..model import RobotModel, load_robot
from .friction import FRICTION_FILE, FrictionModel, read_friction
from .outputs import URDF_FILE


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
        self.friction = friction
        self.estimate = np.zeros(len(friction.joint_names))
        self.model_torque = np.zeros(len(friction.joint_names))

    def compensate(self, tau: np.ndarray, dq: np.ndarray, dq_r: np.ndarray) -> None:
        """τ ← τ_c + b̂ q̇ + f̂_c tanh(q̇_r / v_s) + ô in place; keeps τ̂_f(q̇) for the observer."""
        f = self.friction
        tau += f.viscous * dq + f.coulomb * np.tanh(dq_r / f.coulomb_velocity) + f.offset
        self.estimate[:] = f.torque(dq)

    def observed(self, tau: np.ndarray) -> None:
        """The observer's input of the next step: the applied τ + τ̂_f(q̇)."""
        self.model_torque[:] = tau + self.estimate

    def metadata(self, folder: str, model: RobotModel) -> dict[str, Any]:
        """What the run's metadata records of the identified model."""
        f = self.friction
        return {"folder": str(folder), "urdf": str(model.urdf_path),
                "dynamics_sha256": model.dynamics_checksum(), "total_mass": model.total_mass,
                "friction": {"viscous": f.viscous.tolist(), "coulomb": f.coulomb.tolist(),
                             "offset": f.offset.tolist(),
                             "coulomb_velocity": f.coulomb_velocity}}
