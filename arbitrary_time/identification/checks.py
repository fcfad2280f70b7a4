"""Refuse a recording that cannot identify the arm, before any fit (ConfigError, exit 3)."""

from __future__ import annotations

import numpy as np

from ..exceptions import ConfigError
from ..model import RobotModel
from .recording import Recording

MIN_SAMPLES_PER_UNKNOWN = 10
"""Rows (samples × joints) needed per identified parameter."""
MIN_MOTION = 1e-3
"""[rad or m]: a joint whose coordinate spans less than this never moves."""
MAX_CONDITION = 1e4
"""Above this condition number of the base regressor the recording is not exciting."""
UNIFORM_RTOL = 0.01
"""Sample intervals may differ from their median by this fraction."""
SATURATION_RTOL = 1e-3
"""A torque within this fraction of the URDF's effort limit is at the limit."""
SATURATION_RUN = 3
"""Consecutive samples at the limit that count as saturation."""


def check_signals(rec: Recording, model: RobotModel, min_duration: float) -> None:
    """Finite values, uniform increasing time, enough time, motion and no saturation.

    Raises:
        ConfigError: the first problem found, naming the joint or column.
    """
    where = rec.source
    for name, arr in (("t", rec.t), ("q", rec.theta), ("dq", rec.dq), ("tau", rec.tau)):
        if arr is None:
            continue
        bad = ~np.isfinite(arr)
        if bad.any():
            row = int(np.nonzero(bad.reshape(len(arr), -1).any(axis=1))[0][0])
            raise ConfigError(f"the recording has a NaN or infinite {name} value (sample "
                              f"{row}, t index {row}); remove or repair those samples", where)
    if rec.t.size < 3:
        raise ConfigError(f"the recording is too short: {rec.t.size} samples", where)
    dt = np.diff(rec.t)
    step = float(np.median(dt))
    if np.any(dt <= 0) or np.max(np.abs(dt - step)) > UNIFORM_RTOL * step:
        raise ConfigError("the recording's times must increase uniformly (resample it to a "
                          "fixed rate first)", where)
    duration = float(rec.t[-1] - rec.t[0])
    if duration < min_duration:
        raise ConfigError(f"the recording is too short: {duration:.3g} s, at least "
                          f"{min_duration:.3g} s needed (the filter's edges are trimmed; "
                          f"record longer, e.g. 'atc-sim excite --duration 30')", where)
    span = np.ptp(rec.theta, axis=0)
    still = [n for n, s in zip(model.joint_names, span) if s < MIN_MOTION]
    if still:
        raise ConfigError(f"joint(s) {still} never move (range below {MIN_MOTION:g}); every "
                          f"joint must be excited (run 'atc-sim excite')", where)
    if rec.saturated_steps:
        raise ConfigError(f"the run saturated the torque in {rec.saturated_steps} control "
                          f"steps: the recorded torque is not what the dynamics need; record "
                          f"again with a gentler trajectory or higher limits", where)
    _check_clipping(rec, model)


def _check_clipping(rec: Recording, model: RobotModel) -> None:
    """A torque held at the URDF's effort limit for SATURATION_RUN samples is saturated."""
    limit = model.effort_limit
    for i, name in enumerate(model.joint_names):
        if not limit[i] > 0:
            continue
        at = np.abs(rec.tau[:, i]) >= (1 - SATURATION_RTOL) * limit[i]
        run = np.convolve(at.astype(int), np.ones(SATURATION_RUN, int), mode="valid")
        if run.size and run.max() >= SATURATION_RUN:
            raise ConfigError(f"the torque of joint {name!r} sits at its effort limit "
                              f"({limit[i]:g}) for {int(at.sum())} samples (saturated torque)",
                              rec.source)


def check_rows(rows: int, unknowns: int, where: str) -> None:
    """Enough equations: MIN_SAMPLES_PER_UNKNOWN rows per parameter."""
    if rows < MIN_SAMPLES_PER_UNKNOWN * unknowns:
        raise ConfigError(f"the recording is too short: {rows} equations for {unknowns} "
                          f"parameters (at least {MIN_SAMPLES_PER_UNKNOWN * unknowns})", where)


def check_excitation(condition: float, limit: float, where: str) -> None:
    """The base regressor's condition number is at most ``limit``."""
    if not condition <= limit:
        raise ConfigError(f"the recording is not exciting: the condition number of its base "
                          f"regressor is {condition:.3g} (at most {limit:.3g} needed); record "
                          f"the trajectory of 'atc-sim excite' instead", where)
