r"""A recording to identify from: a run folder of this toolkit, or a CSV of a real robot's log.

CSV format (the column names of ``atc-sim export``, so an exported run is accepted as is): a
header row, then one row per sample, uniformly sampled, comma-separated:

=================  =======================  ====================================
column             unit                     meaning
=================  =======================  ====================================
``t``              s                        time, strictly increasing, uniform
``q.<joint>``      rad (revolute), m        joint coordinate, one per joint
``dq.<joint>``     rad/s, m/s               joint velocity (optional)
``tau.<joint>``    N m (revolute), N        joint torque the drives applied
=================  =======================  ====================================

``<joint>`` is the URDF joint name; every moving joint of the model needs its ``q`` and ``tau``
column (other columns are ignored; a real log has no ``tau_ext``). A continuous joint's q is
its unwrapped angle. A run folder gives the measured q and q̇ when ``[sensor]`` recorded them
(``q_meas``, ``dq_meas``), else the true ones.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import ConfigError
from ..files import read_text_bounded
from ..model import RobotModel

MAX_RECORDING_BYTES = 1024 * 2**20


@dataclass(frozen=True)
class Recording:
    """Sampled joint signals: t (N,) [s], theta (N, nv) joint coordinates [rad or m],
    dq (N, nv) or None [rad/s], tau (N, nv) [N m]; ``saturated_steps`` as recorded (run folders).
    """

    source: str
    joint_names: tuple[str, ...]
    t: np.ndarray
    theta: np.ndarray
    dq: np.ndarray | None
    tau: np.ndarray
    saturated_steps: int = 0


def read_recording(path: str | Path, model: RobotModel) -> Recording:
    """A run folder (holding ``result.npz``) or a CSV file, for ``model``'s joints.

    Raises:
        ConfigError: unreadable, a missing column, mismatched joint names.
    """
    path = Path(path)
    if path.is_dir():
        return _from_run(path, model)
    return _from_csv(path, model)


def _from_run(path: Path, model: RobotModel) -> Recording:
    from ..results import SimulationResult

    result = SimulationResult.load(path)
    names = tuple(result.metadata.get("robot", {}).get("joint_names", ()))
    _check_names(names, model, str(path))
    q = result["q_meas"] if "q_meas" in result else result["q"]
    dq = result["dq_meas"] if "dq_meas" in result else result["dq"]
    return Recording(str(path), names, np.array(result["t"], float),
                     joint_coordinates(model, np.asarray(q, float)), np.array(dq, float),
                     np.array(result["tau"], float),
                     int(result.metadata.get("saturated_steps", 0)))


def _from_csv(path: Path, model: RobotModel) -> Recording:
    text = read_text_bounded(path, MAX_RECORDING_BYTES, "recording", ConfigError)
    lines = text.splitlines()
    if not lines:
        raise ConfigError("the recording is empty", str(path))
    header = [h.strip() for h in next(csv.reader([lines[0]]))]
    try:
        data = np.loadtxt(io.StringIO("\n".join(lines[1:])), delimiter=",", ndmin=2)
    except ValueError as exc:
        raise ConfigError(f"the recording has a non-numeric or missing value: {exc}",
                          str(path)) from exc
    if data.shape[1] != len(header):
        raise ConfigError(f"{len(header)} column names but {data.shape[1]} values per row",
                          str(path))
    col = {name: i for i, name in enumerate(header)}
    logged = tuple(h[2:] for h in header if h.startswith("q."))
    _check_names(logged, model, str(path))
    missing = [c for c in ["t", *(f"{k}.{j}" for k in ("q", "tau") for j in model.joint_names)]
               if c not in col]
    if missing:
        raise ConfigError(f"the recording lacks column(s) {missing}; expected t, q.<joint>, "
                          f"tau.<joint> (and optionally dq.<joint>)", str(path))

    def block(kind: str) -> np.ndarray:
        return data[:, [col[f"{kind}.{j}"] for j in model.joint_names]]

    has_dq = all(f"dq.{j}" in col for j in model.joint_names)
    return Recording(str(path), model.joint_names, data[:, col["t"]], block("q"),
                     block("dq") if has_dq else None, block("tau"))


def _check_names(names: tuple[str, ...], model: RobotModel, where: str) -> None:
    if sorted(names) != sorted(model.joint_names):
        raise ConfigError(f"the recording's joints {list(names)} are not the model's "
                          f"{list(model.joint_names)} (mismatched joint names)", where)


def joint_coordinates(model: RobotModel, q: np.ndarray) -> np.ndarray:
    """θ (N, nv) of configurations q (N, nq): q itself, or q ⊖ neutral unwrapped in time."""
    if model.is_vector_space:
        return np.array(q, dtype=float)
    neutral = model.neutral()
    theta = np.array([model.difference(x, neutral) for x in q])
    return np.unwrap(theta, axis=0)


def configurations(model: RobotModel, theta: np.ndarray) -> np.ndarray:
    """q (N, nq) of joint coordinates θ (N, nv): neutral ⊕ θ."""
    if model.is_vector_space:
        return theta
    neutral = model.neutral()
    return np.array([model.integrate(neutral, x) for x in theta])
