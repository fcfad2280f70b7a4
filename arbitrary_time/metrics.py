"""Measured settling times and the designed bounds they are judged against.

The force-estimation error is the true one, ‖τ̂_ext − τ_ext‖, not the observer's own
s_o = v_F − τ_raw. The observer's bound assumes a smooth τ_ext (the paper's Assumption 2);
contact switches (a joint spring engaging, the end effector touching a plane) break it, so the
force measurement leaves out ``SWITCH_WINDOW`` seconds after each switch and reports the
largest error inside those windows separately.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .results import SimulationResult

BANDS: dict[str, tuple[float, str]] = {
    "e1": (1e-3, "rad"),
    "s_ec": (1e-3, "rad/s"),
    "force_error": (1e-2, "N m"),
    "e_vir": (1e-3, "N m s"),
}
SWITCH_WINDOW = 0.02  # [s] left out of the force claims after each contact switch
ACTIVE_THRESHOLD = 1e-9  # [N m] |τ_ext,i| above which joint i counts as in contact
MIN_SETTLED_SAMPLES = 5  # a final in-band run must last this many samples to count


def settling_time(t: np.ndarray, x: np.ndarray, band: float) -> float | None:
    """First time after which ‖x(t)‖ stays below ``band`` until the end [s].

    Args:
        t: sample times, shape (N,) [s].
        x: samples, shape (N,) or (N, k); rows are reduced with the Euclidean norm.
        band: the threshold, same unit as x.

    Returns:
        The time of the first sample of the final in-band run, or None if that run is
        shorter than ``MIN_SETTLED_SAMPLES`` samples (or the last sample is outside).
    """
    x = np.asarray(x, dtype=float)
    if len(t) == 0:
        return None
    norm = np.abs(x) if x.ndim == 1 else np.linalg.norm(x, axis=1)
    outside = np.nonzero(~(norm < band))[0]
    if outside.size == 0:
        return float(t[0])
    last = int(outside[-1])
    if last + MIN_SETTLED_SAMPLES >= len(t):
        return None  # in band for too few final samples to call it settled
    return float(t[last + 1])


def declared_bounds(result: Any) -> dict[str, tuple[float, str]]:
    """{quantity: (bound [s], how it is obtained)} declared by the run's observer and
    controller (each block's ``designed_bounds``, looked up in its registry by name).
    """
    from .controllers import CONTROLLERS
    from .observers import OBSERVERS

    bounds: dict[str, tuple[float, str]] = {}
    for kind, registry in (("observer", OBSERVERS), ("controller", CONTROLLERS)):
        block = result.metadata.get(kind, {})
        cls = registry.get(block.get("name"))
        if cls is not None:
            bounds.update(cls.designed_bounds(block.get("params", {}), result))
    return bounds


def designed_bounds(result: Any) -> dict[str, float]:
    """The settling-time bounds a run was designed to meet [s], by recorded quantity."""
    return {k: v[0] for k, v in declared_bounds(result).items()}


def error_norm(result: SimulationResult, quantity: str) -> np.ndarray:
    """‖x(t)‖ of a recorded error (``force_error`` is τ̂_ext − τ_ext), shape (N,)."""
    if quantity == "force_error":
        x = result["tau_ext_hat"] - result["tau_ext"]
    else:
        x = result[quantity]
    x = np.asarray(x, dtype=float)
    return np.linalg.norm(x.reshape(len(result["t"]), math.prod(x.shape[1:])), axis=1)


def switch_times(result: SimulationResult) -> np.ndarray:
    """Times at which the contact switches on or off [s].

    With a recorded contact force (``f_ext``, an end-effector contact) the contact is on
    while ‖f_ext‖ > 0 [N]; otherwise a joint is in contact while |τ_ext,i| > ACTIVE_THRESHOLD
    (a joint torque J^T f crosses zero without any switch, so it is not used for the former).
    """
    if "f_ext" in result:
        on = np.linalg.norm(result["f_ext"], axis=1) > ACTIVE_THRESHOLD
        return result["t"][1:][on[1:] != on[:-1]]
    active = np.abs(result["tau_ext"]) > ACTIVE_THRESHOLD
    changed = np.any(active[1:] != active[:-1], axis=1)
    return result["t"][1:][changed]


def switch_mask(result: SimulationResult, window: float = SWITCH_WINDOW) -> np.ndarray:
    """True for samples less than ``window`` seconds after a contact switch."""
    t = result["t"]
    switches = switch_times(result)
    if switches.size == 0:
        return np.zeros(t.shape, dtype=bool)
    last = np.searchsorted(switches, t, side="right") - 1
    return (last >= 0) & (t - switches[np.maximum(last, 0)] < window)


def bound_for(result: SimulationResult, quantity: str) -> tuple[float | None, str]:
    """The designed bound of ``quantity`` [s] and how it is obtained (None: the run's laws
    have no finite-time bound for it, e.g. the momentum observer's force error).
    """
    key = "s_o" if quantity == "force_error" else quantity
    return declared_bounds(result).get(key, (None, ""))


def measure(result: SimulationResult, quantity: str) -> dict[str, Any]:
    """Settling of one error against its band and designed bound.

    Returns:
        ``band``, ``unit``, ``measured_s`` (None if it never settles), ``first_entry_s``,
        ``bound_s``, ``bound_name``, ``peak_after_bound`` and ``pass`` (None without a
        bound). Force errors also give ``measured_unmasked_s``, ``switches`` and
        ``peak_in_switch_windows``; e1 and s_ec give ``force_error_while_outside``, the
        largest force error at the samples after the bound where they are outside the band.
    """
    band, unit = BANDS[quantity]
    t = result["t"]
    norm = error_norm(result, quantity)
    bound, bound_name = bound_for(result, quantity)
    out: dict[str, Any] = {"quantity": quantity, "band": band, "unit": unit,
                           "bound_s": bound, "bound_name": bound_name}
    after = t >= bound if bound is not None else np.zeros(t.shape, dtype=bool)
    if quantity == "force_error":
        mask = switch_mask(result)
        out["measured_unmasked_s"] = settling_time(t, norm, band)
        out["switches"] = int(switch_times(result).size)
        out["switch_window_s"] = SWITCH_WINDOW
        out["peak_in_switch_windows"] = max_or_none(norm[after & mask])
        norm = np.where(mask, 0.0, norm)
    measured = settling_time(t, norm, band)
    out.update({
        "measured_s": measured,
        "first_entry_s": first_entry(t, norm, band),
        "peak_after_bound": max_or_none(norm[after]),
        "pass": None if bound is None else bool(result.status == "completed"
                                                and measured is not None and measured <= bound),
        "run_ends_before_bound": bool(bound is not None and measured is None
                                      and (len(t) == 0 or t[-1] < bound)),
    })
    if quantity in ("e1", "s_ec"):
        outside = after & (norm >= band)
        out["force_error_while_outside"] = max_or_none(
            error_norm(result, "force_error")[outside])
    return out


def first_entry(t: np.ndarray, norm: np.ndarray, band: float) -> float | None:
    """First time the norm is inside the band after having been outside it [s]."""
    outside = np.nonzero(norm >= band)[0]
    start = int(outside[0]) if outside.size else 0
    inside = np.nonzero(norm[start:] < band)[0]
    return float(t[start + inside[0]]) if inside.size else None


def max_or_none(x: np.ndarray) -> float | None:
    """The largest element as a float, or None for an empty array."""
    return float(np.max(x)) if x.size else None


def incomplete_cause(status: str, t_end: float | None) -> str:
    """The cause of every FAIL of a run that stopped early (``status`` e.g. diverged)."""
    at = "" if t_end is None else f" at {t_end:.3f} s"
    return f"the run did not complete ({status}{at}), so no claim can hold"


def summarize(result: Any) -> dict[str, Any]:
    """Every measurable error of a run against its band and bound (see :func:`measure`),
    plus the peak torque [N m] (None for an empty run). JSON-ready.
    """
    from .causes import visible_causes
    from .premises import PREMISE_TEXT, theorem_verdict

    wanted = {"e1": "e1", "s_ec": "s_ec", "force_error": "tau_ext_hat", "e_vir": "e_vir"}
    settling = {q: measure(result, q) for q, key in wanted.items() if key in result}
    t = result["t"]
    switches = switch_times(result)
    theorem = {}
    for q, m in settling.items():
        m["t_end_s"] = float(t[-1]) if len(t) else None
        m["first_switch_s"] = float(switches[0]) if switches.size else None
        if q in ("e1", "s_ec"):
            m["mode"] = "exact_start"
            m["premise"] = "assumes an exact estimate from the start"
        if m["pass"] is False:
            m["cause"] = visible_causes(m) if result.status == "completed" else \
                [incomplete_cause(result.status, m["t_end_s"])]
        if q in ("e1", "s_ec", "force_error") and "tau_ext_hat" in result and len(t):
            v = theorem_verdict(result, q)
            if v["judged"] or v["pass"] is not None:
                theorem[q] = {"pass": v["pass"], "premise": PREMISE_TEXT[q],
                              "segments_judged": v["judged"], "segments_passed": v["passed"],
                              "segments": v["segments"]}
    tau = result["tau"]
    return {"settling": settling, "theorem": theorem,
            "peak_torque": float(np.max(np.abs(tau))) if tau.size else None}
