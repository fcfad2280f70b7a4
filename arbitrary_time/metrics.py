"""Measured settling times and the designed bounds they are judged against."""

from __future__ import annotations

from typing import Any

import numpy as np

from .functions import settling_time_bound


def settling_time(t: np.ndarray, x: np.ndarray, band: float) -> float | None:
    """First time after which ‖x(t)‖ stays below ``band`` until the end [s].

    Args:
        t: sample times, shape (N,) [s].
        x: samples, shape (N,) or (N, k); rows are reduced with the Euclidean norm.
        band: the threshold, same unit as x.

    Returns:
        The time of the first sample of the final in-band run, or None if the last sample is
        still outside the band.
    """
    x = np.asarray(x, dtype=float)
    if len(t) == 0:
        return None
    norm = np.abs(x) if x.ndim == 1 else np.linalg.norm(x, axis=1)
    outside = np.nonzero(~(norm < band))[0]
    if outside.size == 0:
        return float(t[0])
    last = int(outside[-1])
    if last + 1 >= len(t):
        return None
    return float(t[last + 1])


def designed_bounds(result: Any) -> dict[str, float]:
    """The settling-time bounds a run was designed to meet [s], from its metadata and data.

    Keys present depend on the laws: ``s_o`` (T_o2), ``e_vir`` (T_o1 + T_o2), ``s_ec``
    (Lemma 1 from ‖s_ec(0)‖), ``e1`` (T_ec1 + T_ec2) for the arbitrary-time blocks, ``s_ec`` (T_c)
    for the predefined-time SMC.
    """
    meta = result.metadata
    bounds: dict[str, float] = {}
    obs = meta.get("observer", {})
    if obs.get("name") == "arbitrary_time":
        p = obs["params"]
        bounds["s_o"] = float(p["T_o2"])
        bounds["e_vir"] = float(p["T_o1"] + p["T_o2"])
    ctrl = meta.get("controller", {})
    p = ctrl.get("params", {})
    if ctrl.get("name") == "arbitrary_time" and "s_ec" in result and len(result["s_ec"]):
        s0 = float(np.linalg.norm(result["s_ec"][0]))
        bounds["s_ec"] = settling_time_bound(s0, float(p["T_ec2"]), float(p["rho_ec2"]))
        bounds["e1"] = float(p["T_ec1"] + p["T_ec2"])
    elif ctrl.get("name") == "predefined_time":
        bounds["s_ec"] = float(p["T_c"])
    return bounds


def summarize(result: Any, bands: dict[str, float] | None = None) -> dict[str, Any]:
    """Settling times of the recorded errors against their bounds, and peak torque.

    Returns a dict ``{"settling": {key: {"band", "measured_s", "bound_s", "pass"}},
    "peak_torque": float, ...}`` (JSON-ready; None where not measurable).
    """
    bands = {"e1": 1e-3, "s_ec": 1e-3, "s_o": 1e-2, "e_vir": 1e-3, **(bands or {})}
    bounds = designed_bounds(result)
    t = result["t"]
    settling: dict[str, Any] = {}
    for key, band in bands.items():
        if key not in result:
            continue
        measured = settling_time(t, result[key], band)
        bound = bounds.get(key)
        if bound is None or (measured is None and (len(t) == 0 or t[-1] < bound)):
            ok = None  # no bound, or the run ends before the bound: nothing to judge
        else:
            ok = measured is not None and measured <= bound
        settling[key] = {"band": band, "measured_s": measured, "bound_s": bound, "pass": ok}
    tau = result["tau"]
    peak = float(np.max(np.abs(tau))) if tau.size else None
    force_err = None
    if "tau_ext_hat" in result and "tau_ext" in result and len(t):
        tail = t >= t[-1] / 2
        err = np.linalg.norm(result["tau_ext_hat"][tail] - result["tau_ext"][tail], axis=1)
        force_err = float(np.max(err)) if err.size else None
    return {"settling": settling, "peak_torque": peak,
            "max_force_error_second_half": force_err}
