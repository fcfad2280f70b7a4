"""Running a block offline: an observer over recorded samples (a saved run or a robot's log).

:func:`observe_recording` feeds recorded q, q̇ and the applied torque to an observer sample by
sample, exactly as the simulator does online: at sample k the observer receives q_k, q̇_k and
the torque applied over the period that just ended, τ_{k−1}. On a run saved with
``record_every = 1`` and without sensor noise (the recorded q, q̇ are then what the observer
measured), the offline estimate equals the recorded ``tau_ext_hat`` bit for bit.

The observer is a discrete-time block of period h: fed samples spaced by anything else, its
integrators and ṗ difference would be wrong (at 1 ms spacing with h = 1e-4 s the paper's
observer drifts into NaN). So the sample times are checked first and any other spacing is
refused with a :class:`~arbitrary_time.exceptions.ConfigError`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .exceptions import ConfigError
from .model import RobotModel
from .observers import Observer, make_observer
from .results import SimulationResult

PERIOD_TOLERANCE = 1e-9  # relative: sample spacing must equal h to this (t = k h in floats)


def check_sample_period(t: np.ndarray, h: float) -> None:
    """Refuse sample times ``t`` [s] that are not spaced by the observer's period ``h`` [s]."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ConfigError("need at least two sample times", "t")
    dt = np.diff(t)
    bad = np.flatnonzero(np.abs(dt - h) > PERIOD_TOLERANCE * h)
    if bad.size:
        k = int(bad[0])
        raise ConfigError(
            f"samples {k} and {k + 1} are {dt[k]:.6g} s apart but the observer's period is "
            f"{h:g} s; an observer must be fed every period (record the run with "
            f"record_every = 1, or build the observer with control_period = {dt[k]:.6g})",
            "sample period")


def observe(observer: Observer, t: np.ndarray, q: np.ndarray, dq: np.ndarray,
            tau: np.ndarray, tau_ext: np.ndarray | None = None) -> np.ndarray:
    """Run ``observer`` over recorded samples; return τ̂_ext at each sample, shape (n, nv).

    Args:
        observer: any observer (it is reset to the first sample).
        t: sample times (n,) [s], spaced by the observer's period.
        q: configurations (n, nq).
        dq: velocities (n, nv) [rad/s].
        tau: the torque applied from each sample to the next (n, nv) [N m].
        tau_ext: the true external torque (n, nv), read only by the ``oracle`` ablation.

    Raises:
        ConfigError: sample spacing differs from the observer's period, or shapes differ.
    """
    check_sample_period(t, observer.h)
    n = len(t)
    nv = observer.nv
    for name, array, width in (("q", q, observer.model.nq), ("dq", dq, nv), ("tau", tau, nv)):
        if np.shape(array) != (n, width):
            raise ConfigError(f"{name} has shape {np.shape(array)}; expected ({n}, {width})",
                              name)
    if observer.reads_true_torque and tau_ext is None:
        raise ConfigError("the oracle ablation needs the true external torque", "tau_ext")
    out = np.empty((n, nv))
    observer.reset(q[0], dq[0])
    out[0] = observer.tau_ext_hat
    for k in range(1, n):
        true = tau_ext[k] if observer.reads_true_torque and tau_ext is not None else None
        out[k] = observer.update(q[k], dq[k], tau[k - 1], tau_ext=true)
    return out


def observer_of(result: SimulationResult, model: RobotModel) -> Observer:
    """A fresh copy of the observer a saved run used (name, parameters, control period)."""
    meta = result.metadata
    name = meta.get("observer", {}).get("name") or meta["config"]["observer"]
    params: dict[str, Any] = meta.get("observer", {}).get("params") or \
        meta["config"].get("observer_params", {})
    return make_observer(name, model, float(meta["control_period"]), params)


def observe_recording(result: SimulationResult, model: RobotModel,
                      observer: Observer | None = None) -> np.ndarray:
    """Run an observer (default: the run's own) over a saved run; return τ̂_ext (n, nv)."""
    observer = observer or observer_of(result, model)
    tau_ext = result["tau_ext"] if "tau_ext" in result else None
    return observe(observer, result.t, result["q"], result["dq"], result["tau"], tau_ext)
