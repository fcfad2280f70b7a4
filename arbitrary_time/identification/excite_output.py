"""``atc-sim excite``'s folder: ``config.toml`` (a free-space run tracking the trajectory) and
``excitation.csv`` (the joint reference it names, sampled every millisecond).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..config import SimulationConfig, to_toml
from ..files import output_lock, publish_directory
from .excitation import FourierTrajectory

TRAJECTORY_FILE = "excitation.csv"
CONFIG_FILE = "config.toml"
SAMPLE_PERIOD = 1e-3  # [s]


def trajectory_csv(traj: FourierTrajectory, duration: float, joint_names: tuple[str, ...]) -> str:
    """The reference CSV: a header ``t, <joint>...``, then θ at every millisecond [s, rad]."""
    t = np.arange(int(round(duration / SAMPLE_PERIOD)) + 1) * SAMPLE_PERIOD
    theta, _, _ = traj.sample(t)
    out = io.StringIO()
    out.write(",".join(["t", *joint_names]) + "\n")
    np.savetxt(out, np.column_stack([t, theta]), delimiter=",", fmt="%.17g")
    return out.getvalue()


def excitation_config(base: SimulationConfig, duration: float) -> SimulationConfig:
    """``base`` (robot, lock, gravity ...) set to track the trajectory in free space: no
    admittance, no contact, starting at rest on the trajectory.
    """
    return base.replace(duration=duration, reference="csv",
                        reference_params={"path": TRAJECTORY_FILE}, environment="none",
                        environment_params={}, admittance=False, initial_offset=0.0,
                        q0=(), dq0=())


def write_excitation(out: str | Path, config: SimulationConfig, traj: FourierTrajectory,
                     joint_names: tuple[str, ...]) -> Path:
    """Publish ``out`` with both files (as one unit)."""
    files = {CONFIG_FILE: to_toml(config).encode(),
             TRAJECTORY_FILE: trajectory_csv(traj, config.duration, joint_names).encode()}
    with output_lock(out):
        return publish_directory(out, files)
