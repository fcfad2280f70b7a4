"""Joint ranges: the default start offset in each joint's own unit, and excursions beyond them.

*Extension* (the paper starts its 2-link arm at a stated q(0)): without ``q0`` a run starts at
q(0) = q_d(0) ⊕ δ, with δ = ``initial_offset`` [rad] on revolute and continuous joints and
δ = ``initial_offset`` · (q_max − q_min) / (2π) [m] on prismatic joints (the same fraction of
the joint's range that the offset is of a full turn; 1 m stands for the range of a prismatic
joint without one). The default sinusoid reference scales a one-value amplitude the same way.
Every bounded joint then starts at least 1 % of its range inside its limits.
A joint is *bounded* when it is revolute or prismatic with finite limits q_min < q_max (URDFs
write ``lower = upper = 0`` for "no range"). See docs/paper-notes.md (the last section).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .model import RobotModel

START_MARGIN = 0.01
"""Fraction of a bounded joint's range kept between the default start and each limit."""
UNBOUNDED_PRISMATIC_RANGE = 1.0
"""[m] the range that scales the start offset of a prismatic joint without limits."""


@dataclass(frozen=True)
class JointRange:
    """One joint's position coordinate and limits (``lower``/``upper`` inf when unbounded)."""

    name: str
    kind: str
    q_index: int
    v_index: int
    lower: float
    upper: float

    @property
    def bounded(self) -> bool:
        """Whether the joint has a usable range (revolute or prismatic, lower < upper)."""
        return self.kind in ("revolute", "prismatic") and math.isfinite(self.lower) and \
            math.isfinite(self.upper) and self.lower < self.upper and \
            self.upper - self.lower < 1e6

    @property
    def unit(self) -> str:
        """The unit of the joint's coordinate."""
        return "m" if self.kind == "prismatic" else "rad"


def joint_ranges(model: RobotModel) -> list[JointRange]:
    """Every joint with a coordinate of its own (mimic joints excluded), in velocity order."""
    m = model.model
    lo, hi = model.lower_limit, model.upper_limit
    out = []
    for name, kind in zip(model.joint_names, model.joint_types):
        joint = m.joints[m.getJointId(name)]
        out.append(JointRange(name, kind, int(joint.idx_q), int(joint.idx_v),
                              float(lo[joint.idx_q]), float(hi[joint.idx_q])))
    return out


def rad_scale(model: RobotModel) -> np.ndarray:
    """What 1 rad of a per-joint offset or amplitude means in each joint's unit, shape (nv,):
    1 on rotating joints, (q_max − q_min) / (2π) [m/rad] on prismatic joints (1 m without a
    range).
    """
    scale = np.ones(model.nv)
    for joint in joint_ranges(model):
        if joint.kind == "prismatic":
            width = joint.upper - joint.lower if joint.bounded else UNBOUNDED_PRISMATIC_RANGE
            scale[joint.v_index] = width / (2.0 * math.pi)
    return scale


def start_offset(model: RobotModel, offset: float) -> np.ndarray:
    """δ of the default start, shape (nv,): ``offset`` [rad] on rotating joints, the same
    fraction of the range on prismatic joints [m] (see :func:`rad_scale`).
    """
    return float(offset) * rad_scale(model)


def clip_into_ranges(model: RobotModel, q: np.ndarray) -> np.ndarray:
    """``q`` with every bounded joint moved at least :data:`START_MARGIN` of its range inside
    its limits, shape (nq,).
    """
    q = np.array(q, dtype=float)
    for joint in joint_ranges(model):
        if joint.bounded:
            margin = START_MARGIN * (joint.upper - joint.lower)
            q[joint.q_index] = min(max(q[joint.q_index], joint.lower + margin),
                                   joint.upper - margin)
    return q


def default_start(model: RobotModel, q_start: np.ndarray, offset: float) -> np.ndarray:
    """q(0) = q_d(0) ⊕ δ kept inside the joint ranges, shape (nq,)."""
    return clip_into_ranges(model, model.integrate(q_start, start_offset(model, offset)))


def excursions(model: RobotModel, q: np.ndarray) -> dict[str, dict[str, Any]]:
    """The bounded joints that ``q`` (samples, nq) takes beyond their limits.

    Returns:
        ``{joint: {"lower", "upper", "min", "max", "beyond", "unit", "first_t_index"}}``:
        the limits, the recorded extremes, the largest distance beyond a limit and the index of
        the first sample outside; empty when every sample is inside. JSON-ready.
    """
    q = np.asarray(q, dtype=float)
    out: dict[str, dict[str, Any]] = {}
    if q.ndim != 2 or not q.shape[0]:
        return out
    for joint in joint_ranges(model):
        if not joint.bounded:
            continue
        x = q[:, joint.q_index]
        beyond = np.maximum(x - joint.upper, 0.0) + np.maximum(joint.lower - x, 0.0)
        if beyond.max() > 0.0:
            out[joint.name] = {"lower": joint.lower, "upper": joint.upper,
                               "min": float(x.min()), "max": float(x.max()),
                               "beyond": float(beyond.max()), "unit": joint.unit,
                               "first_t_index": int(np.argmax(beyond > 0.0))}
    return out


def format_excursions(found: dict[str, dict[str, Any]], t: np.ndarray | None = None) -> list[str]:
    """One line per joint beyond its range, e.g. ``joint panda_joint7 left its URDF range
    [-2.9, 2.9] rad by 2.5 rad (from t = 0.31 s)``.
    """
    lines = []
    for name, e in found.items():
        when = "" if t is None or not len(t) else \
            f" (from t = {float(t[e['first_t_index']]):.3g} s)"
        lines.append(f"joint {name} left its URDF range [{e['lower']:.4g}, {e['upper']:.4g}] "
                     f"{e['unit']} by {e['beyond']:.3g} {e['unit']}{when}")
    return lines
