r"""The identified joint friction: viscous, Coulomb (smoothed as the plant's) and an offset.

.. math::
    \tau_{f,i}(\dot q_i) = -b_i \dot q_i - f_{c,i}\tanh(\dot q_i / v_s) - o_i \quad [N m],

the sign convention of :mod:`arbitrary_time.plant_model` (friction opposes motion; the plant's
Eq. (1) gets :math:`\tau + \tau_f + \tau_{ext}`); :math:`o_i` is a constant torque (a sensor
offset or an unmodelled bias; 0 unless identified). ``friction.toml`` holds one table::

    coulomb_velocity = 0.001
    [joints.<name>]
    viscous = 0.3      # b [N m s/rad]
    coulomb = 0.5      # f_c [N m]
    offset = 0.0       # o [N m]
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from ..exceptions import ConfigError
from ..files import read_bytes_bounded

FRICTION_FILE = "friction.toml"
MAX_FRICTION_BYTES = 2**20


@dataclass(frozen=True)
class FrictionModel:
    """Per-joint friction of the module docstring (arrays of shape (nv,))."""

    joint_names: tuple[str, ...]
    viscous: np.ndarray
    coulomb: np.ndarray
    offset: np.ndarray
    coulomb_velocity: float

    def torque(self, v: np.ndarray) -> np.ndarray:
        """τ_f at joint velocity v (nv,) or (N, nv) [N m]."""
        return -self.viscous * v - self.coulomb * np.tanh(v / self.coulomb_velocity) \
            - self.offset

    def to_toml(self) -> str:
        """The text of ``friction.toml`` (read back by :func:`read_friction`)."""
        lines = ["# identified joint friction: tau_f = -b v - f_c tanh(v / v_s) - offset",
                 f"coulomb_velocity = {self.coulomb_velocity!r}", ""]
        for i, name in enumerate(self.joint_names):
            lines += [f'[joints."{name}"]', f"viscous = {float(self.viscous[i])!r}",
                      f"coulomb = {float(self.coulomb[i])!r}",
                      f"offset = {float(self.offset[i])!r}", ""]
        return "\n".join(lines)


def read_friction(path: Path, joint_names: Sequence[str]) -> FrictionModel:
    """``friction.toml`` for the given joints, in their order.

    Raises:
        ConfigError: unreadable, malformed, a joint missing or extra, a non-finite value.
    """
    raw = read_bytes_bounded(path, MAX_FRICTION_BYTES, "friction file", ConfigError)
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"invalid friction file: {exc}", str(path)) from exc
    joints = data.get("joints")
    vs = data.get("coulomb_velocity")
    if not isinstance(joints, dict) or not isinstance(vs, (int, float)) or not vs > 0:
        raise ConfigError("expected coulomb_velocity > 0 and a [joints.<name>] table per "
                          "joint", str(path))
    if sorted(joints) != sorted(joint_names):
        raise ConfigError(f"the friction file has joints {sorted(joints)}, the model "
                          f"{sorted(joint_names)}", str(path))
    values = np.zeros((3, len(joint_names)))
    for i, name in enumerate(joint_names):
        for k, key in enumerate(("viscous", "coulomb", "offset")):
            x = joints[name].get(key, 0.0) if isinstance(joints[name], dict) else None
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not np.isfinite(x):
                raise ConfigError(f"joints.{name}.{key} = {x!r} is not a finite number",
                                  str(path))
            values[k, i] = float(x)
    return FrictionModel(tuple(joint_names), values[0], values[1], values[2], float(vs))
