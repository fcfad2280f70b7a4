"""Names and units of every recorded column, for metadata, ``to_pandas`` and CSV export.

Each recorded signal gets one label and one unit per column. Joint-space signals are labelled
by joint name (``q.panda_joint1``) and take the joint's units: rad for revolute and continuous
joints (a continuous joint's q has two columns, cos and sin, without unit), m for prismatic
ones. Cartesian signals (``f_ext``, ``f_hat``, ``contact_point``, ``x_tool`` and the task
references) are labelled x, y, z (a 6-row ``f_hat`` adds mx, my, mz in N m). A signal this
table does not know (a block's own diagnostic) keeps numbered columns and an empty unit.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

# quantity of each joint-space signal: (rotational unit, translational unit)
_JOINT_UNITS: dict[str, tuple[str, str]] = {
    "position": ("rad", "m"),
    "velocity": ("rad/s", "m/s"),
    "acceleration": ("rad/s^2", "m/s^2"),
    "torque": ("N m", "N"),
    "torque_rate": ("N m/s", "N/s"),
    "torque_rate2": ("N m/s^2", "N/s^2"),
    "momentum": ("N m s", "N s"),
}
JOINT_SIGNALS: dict[str, str] = {
    "q": "position", "q_d": "position", "q_r": "position",
    "e1": "position",
    "dq": "velocity", "dq_d": "velocity", "dq_r": "velocity", "s_ec": "velocity",
    "ddq_d": "acceleration", "ddq_r": "acceleration",
    "tau": "torque", "tau_ext": "torque", "tau_ext_hat": "torque", "s_o": "torque",
    "alpha_o": "torque_rate", "u_bar": "torque_rate", "r_o": "torque_rate2",
    "e_vir": "momentum",
}
CARTESIAN_SIGNALS: dict[str, str] = {
    "f_ext": "N", "contact_point": "m", "f_hat": "N", "x_tool": "m", "x_r": "m",
    "dx_r": "m/s", "x_d": "m", "e_task": "m", "f_tangent": "N"}
WRENCH_COLUMNS = (["x", "y", "z", "mx", "my", "mz"], ["N", "N", "N", "N m", "N m", "N m"])
"""Columns of a 6-row ``f_hat`` (``orientation = true``): force, then moment about the frame."""
DESCRIPTIONS: dict[str, str] = {
    "t": "time", "q": "joint configuration", "dq": "joint velocity",
    "q_d": "desired trajectory", "dq_d": "desired velocity",
    "q_r": "reference reshaped by the admittance model", "dq_r": "its velocity",
    "tau": "applied joint torque", "tau_ext": "true external joint torque",
    "tau_ext_hat": "observer's estimate of the external torque",
    "e1": "tracking error q - q_r", "s_ec": "controller's sliding variable",
    "s_o": "observer's sliding variable", "e_vir": "observer's virtual error",
    "alpha_o": "observer's adaptive gain", "r_o": "gain adaptation term",
    "u_bar": "observer's filtered switching term",
    "f_ext": "contact force (world frame)", "contact_point": "contact frame position",
    "f_hat": "estimated wrench at the tool (world axes)", "x_tool": "tool position",
    "x_r": "task-space reference position", "dx_r": "its velocity",
    "x_d": "desired tool position", "e_task": "task-space tracking error x_r - x(q_r)",
    "f_normal": "engine's normal contact force [N]",
    "f_tangent": "engine's tangential (friction) contact force (world frame)",
}


def _joint_columns(model: Any, nq_form: bool) -> tuple[list[str], list[int]]:
    """(labels, 0 = rotational / 1 = translational / -1 = no unit) of nv or nq columns."""
    labels: list[str] = []
    kinds: list[int] = []
    for joint, name, kind in zip(model.model.joints[1:], model.joint_names, model.joint_types):
        if nq_form and joint.nq == 2 and joint.nv == 1:  # continuous: (cos, sin)
            labels += [f"{name}.cos", f"{name}.sin"]
            kinds += [-1, -1]
        else:
            width = joint.nq if nq_form else joint.nv
            labels += [name] if width == 1 else [f"{name}.{i}" for i in range(width)]
            kinds += [1 if kind == "prismatic" else 0] * width
    return labels, kinds


def describe_signals(model: Any, arrays: Mapping[str, np.ndarray]) -> dict[str, dict[str, Any]]:
    """``{name: {"columns": [...], "units": [...], "description": str}}`` of each array."""
    by_width = {model.nv: _joint_columns(model, False), model.nq: _joint_columns(model, True)}
    out: dict[str, dict[str, Any]] = {}
    for name, array in arrays.items():
        width = 1 if array.ndim == 1 else int(np.prod(array.shape[1:]))
        if name == "t":
            columns, units = [""], ["s"]
        elif name in JOINT_SIGNALS and width in by_width:
            labels, kinds = by_width[width]
            pair = _JOINT_UNITS[JOINT_SIGNALS[name]]
            columns, units = labels, [pair[k] if k >= 0 else "" for k in kinds]
        elif name in JOINT_SIGNALS and width == 1:  # a scalar gain (alpha_o, r_o)
            columns, units = [""], [_JOINT_UNITS[JOINT_SIGNALS[name]][0]]
        elif name in CARTESIAN_SIGNALS and width == 3:
            columns, units = ["x", "y", "z"], [CARTESIAN_SIGNALS[name]] * 3
        elif name == "f_hat" and width == 6:
            columns, units = list(WRENCH_COLUMNS[0]), list(WRENCH_COLUMNS[1])
        else:
            columns = [""] if width == 1 else [str(i) for i in range(width)]
            units = [""] * width
        out[name] = {"columns": columns, "units": units,
                     "description": DESCRIPTIONS.get(name, "")}
    return out


def column_names(name: str, info: Mapping[str, Any] | None, width: int) -> list[str]:
    """Flat column names of one signal: ``q.joint1`` ..., or ``name`` alone for one column."""
    labels = list(info["columns"]) if info and len(info.get("columns", ())) == width else \
        ([""] if width == 1 else [str(i) for i in range(width)])
    return [f"{name}.{label}" if label else name for label in labels]
