"""A saved run made ready to replay: its metadata checked field by field, its robot reloaded and
compared with the URDF the run recorded.

:func:`load_for_replay` refuses (``CorruptResultError``, exit 3) a ``metadata.json`` whose
fields have the wrong type (``robot`` as a list, ``config`` as a string, ``lock = 5``, gravity
as text), a recording with no ``q`` or no samples, and a URDF on disk whose SHA-256 differs
from ``robot.urdf_sha256`` (an edited file, or ``robot.source`` pointed at another arm).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

from .exceptions import CorruptResultError
from .model import RobotModel
from .results import METADATA_FILE, SimulationResult

_SHA256 = re.compile(r"[0-9a-f]{64}")


def load_for_replay(directory: str | Path) -> tuple[SimulationResult, RobotModel]:
    """The verified result in ``directory`` and the robot it was recorded on.

    Raises:
        InputFileError, CorruptResultError: see :meth:`SimulationResult.load`; also a
            metadata field of the wrong type, no ``q``, zero samples, a URDF whose hash
            differs from the recorded one, or ``q`` of the wrong width for the robot.
        ModelLoadError: the recorded robot cannot be loaded.
    """
    from .simulation import robot_from_metadata

    result = SimulationResult.load(directory)
    where = str(Path(directory) / METADATA_FILE)
    meta = result.metadata
    robot = _field(meta, "robot", dict, where)
    config = _field(meta, "config", dict, where)
    _field(robot, "source", str, where, "robot.")
    recorded_hash = _field(robot, "urdf_sha256", str, where, "robot.")
    if not _SHA256.fullmatch(recorded_hash):
        raise CorruptResultError("robot.urdf_sha256 is not a SHA-256 hex digest", where)
    for table, prefix in ((config, "config."), (robot.get("load", {}), "robot.load.")):
        if not isinstance(table, dict):
            raise CorruptResultError(f"field {prefix.rstrip('.')} must be a JSON object", where)
        _check_load_options(table, prefix, where)
    env = config.get("environment_params", {})
    if not isinstance(env, dict) or not isinstance(env.get("frame") or "", str):
        raise CorruptResultError("config.environment_params must be a table with a text "
                                 "'frame' (or none)", where)
    if "q" not in result:
        raise CorruptResultError("the recording has no 'q': nothing to replay", where)
    if result.n_samples == 0:
        raise CorruptResultError("the recording has no samples (the run stopped at its first "
                                 "step): nothing to replay", where)
    model = robot_from_metadata(meta)
    if model.checksum != recorded_hash:
        raise CorruptResultError(
            f"the URDF {model.urdf_path or model.source} is not the one this run recorded "
            f"(SHA-256 {model.checksum[:12]}... now, {recorded_hash[:12]}... recorded); replay "
            f"would show a different arm", where)
    if result["q"].ndim != 2 or result["q"].shape[1] != model.nq:
        raise CorruptResultError(f"'q' has shape {result['q'].shape}; the robot needs "
                                 f"{model.nq} columns", where)
    return result, model


def _check_load_options(table: dict[str, Any], prefix: str, where: str) -> None:
    """The types of the load options a replay passes to load_robot (lock, gravity, ...)."""
    lock = table.get("lock")
    if lock is not None and not (isinstance(lock, list) and all(isinstance(n, str) for n in lock)):
        raise CorruptResultError(f"{prefix}lock must be a list of joint names or null, not "
                                 f"{lock!r:.60}", where)
    gravity = table.get("gravity")
    if gravity is not None and (isinstance(gravity, bool) or not isinstance(gravity, (int, float))
                                or not math.isfinite(gravity)):
        raise CorruptResultError(f"{prefix}gravity must be a finite number or null, not "
                                 f"{gravity!r:.60}", where)
    for flag in ("strict", "repair_inertia"):
        if flag in table and not isinstance(table[flag], bool):
            raise CorruptResultError(f"{prefix}{flag} must be true or false", where)
    dirs = table.get("package_dirs")
    if dirs is not None and not (isinstance(dirs, list) and all(isinstance(d, str) for d in dirs)):
        raise CorruptResultError(f"{prefix}package_dirs must be a list of folders", where)


def _field(mapping: dict[str, Any], key: str, kind: type, where: str, prefix: str = "") -> Any:
    value = mapping.get(key)
    if not isinstance(value, kind):
        raise CorruptResultError(f"field {prefix}{key} must be a {_KIND_NAMES[kind]}, not "
                                 f"{type(value).__name__}", where)
    return value


_KIND_NAMES: dict[type, str] = {dict: "JSON object", str: "string", list: "list"}
