r"""Theorem 1 and Lemma 1 judged under their own premises (docs/paper-notes.md §19).

The run is cut into *segments* at its contact switches (its start is the first). In each
segment the theorem's chain is a cascade:

1. the observer: once its adaptive gain exceeds the bound τ̄1 on ‖τ̇_ext‖ (the allowance T_α
   of §19), s_o reaches 0 within T_o2, so the force error ‖τ̂_ext − τ_ext‖ must be in its
   band by ``start + T_α + T_o2`` and stay there to the segment's end;
2. the controller: from t0, the time the force error has entered its band for good in the
   segment, ṡ_ec = −Φ_e2(s_ec) holds up to the estimate's in-band residual, so s_ec must be
   in its band by ``t0 + T_ec2 (1 − exp(−‖s_ec(t0)‖^ρ_ec2))``, and e1 by that time
   + T_ec1, both staying to the segment's end.

A segment whose estimate never enters its band does not meet the controller's premise, and a
segment that ends before a bound cannot show it: both are *not judged* (verdict None, with
the reason). Every time here is absolute [s].
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .functions import settling_time_bound
from .metrics import BANDS, error_norm, settling_time, switch_times
from .results import SimulationResult

THEOREM_QUANTITIES = ("force_error", "s_ec", "e1")
PREMISE_TEXT = {
    "force_error": "Theorem 1: from the observer's start and from each contact switch, once "
                   "the adaptive gain exceeds ‖τ̇_ext‖ (allowance T_α, paper-notes §19)",
    "s_ec": "cascade: counted from t0, the time the force estimate has entered its band "
            "(from its start and from each contact switch)",
    "e1": "cascade: counted from t0, the time the force estimate has entered its band "
          "(from its start and from each contact switch)",
}


def segments(result: SimulationResult) -> list[tuple[int, int]]:
    """Sample ranges [a, b) between contact switches (the start begins the first)."""
    t = result["t"]
    cuts = [0] + [int(np.searchsorted(t, s)) for s in switch_times(result)] + [len(t)]
    return [(a, b) for a, b in zip(cuts, cuts[1:]) if b > a]


def gain_allowance(shortfall: float, beta: float, gamma: float, eps: float) -> float:
    r"""Time T_α for the adaptive gain α_o to close a ``shortfall`` τ̄1 − α_o(t_s) [s].

    While α_o < τ̄1 and the gain's target ‖ū‖/a_o + ε_o exceeds τ̄1 + ε_o (the dual-layer
    premise), D = τ̄1 − α_o obeys Eqs. (10)-(13): Ḋ = −β_o = −(β_od + r_o) and
    ṙ_o = γ_o |δ_o| ≥ γ_o (D + ε_o), so D'' ≤ −γ_o (D + ε_o) with D(0) = shortfall and
    Ḋ(0) = −``beta``. The comparison solution D + ε_o = A cos ωτ − (β/ω) sin ωτ, ω = √γ_o,
    A = shortfall + ε_o, reaches D = 0 at τ = (arccos(ε_o/R) − atan2(β/ω, A))/ω,
    R = √(A² + (β/ω)²): never later than π/(2ω) (paper-notes §19).
    """
    if shortfall <= 0.0:
        return 0.0
    if gamma <= 0.0:
        return math.inf if beta <= 0.0 else shortfall / beta
    omega = math.sqrt(gamma)
    a, b = shortfall + eps, beta / omega
    r = math.hypot(a, b)
    return max(0.0, (math.acos(min(1.0, eps / r)) - math.atan2(b, a)) / omega)


def _params(result: SimulationResult, kind: str) -> dict[str, Any]:
    return dict(result.metadata.get(kind, {}).get("params", {}))


def _observer_times(result: SimulationResult) -> dict[str, float] | None:
    p = _params(result, "observer")
    needed = {"T_o2", "beta_od", "gamma_o", "eps_o"}
    if result.metadata.get("observer", {}).get("name") != "arbitrary_time" or \
            not needed <= set(p) or "alpha_o" not in result:
        return None
    return {k: float(p[k]) for k in needed}


def _controller_times(result: SimulationResult) -> dict[str, float] | None:
    p = _params(result, "controller")
    if not {"T_ec1", "T_ec2", "rho_ec2"} <= set(p) or "s_ec" not in result:
        return None
    return {k: float(p[k]) for k in ("T_ec1", "T_ec2", "rho_ec2")}


def _settled_in(t: np.ndarray, norm: np.ndarray, a: int, b: int, band: float) -> float | None:
    """First time after which ``norm`` stays in ``band`` until sample b (None: never)."""
    return settling_time(t[a:b], norm[a:b], band)


def _verdict(measured: float | None, bound: float, end: float) -> tuple[bool | None, str]:
    if measured is not None and measured <= bound:
        return True, ""
    if end < bound:
        return None, "the segment ends before its bound"
    return False, ""


def force_segments(result: SimulationResult) -> list[dict[str, Any]]:
    """Per segment: the force error's settling time against start + T_α + T_o2 (Theorem 1).

    Without the arbitrary-time observer the segments carry no bound (verdict None) but still
    the force error's settling time, the controller's t0.
    """
    t = result["t"]
    norm = error_norm(result, "force_error")
    band = BANDS["force_error"][0]
    obs = _observer_times(result)
    tau_ext = np.asarray(result["tau_ext"], dtype=float)
    out = []
    for a, b in segments(result):
        start, end = float(t[a]), float(t[b - 1])
        seg: dict[str, Any] = {"start_s": start, "end_s": end,
                               "measured_s": _settled_in(t, norm, a, b, band)}
        if obs is not None:
            # ‖τ̇_ext‖ inside the segment: the jump at its first sample is the switch itself
            rates = np.linalg.norm(np.diff(tau_ext[a:b], axis=0), axis=1) / \
                np.maximum(np.diff(t[a:b]), 1e-300) if b - a > 2 else np.zeros(1)
            tau_bar = float(np.max(rates[1:])) if rates.size > 1 else 0.0
            alpha = float(np.min(np.atleast_1d(result["alpha_o"][a])))
            r_o = float(np.min(np.atleast_1d(result["r_o"][a]))) if "r_o" in result else 0.0
            allowance = gain_allowance(tau_bar - alpha, obs["beta_od"] + r_o,
                                       obs["gamma_o"], obs["eps_o"])
            above = np.nonzero(np.min(np.atleast_2d(result["alpha_o"][a:b].T), axis=0)
                               >= tau_bar)[0]
            bound = start + allowance + obs["T_o2"]
            seg.update({"tau_dot_bound": tau_bar, "alpha_at_start": alpha,
                        "gain_allowance_s": allowance, "bound_s": bound,
                        "gain_reached_s": float(t[a + above[0]]) if above.size else None})
            seg["pass"], seg["why_not_judged"] = _verdict(seg["measured_s"], bound, end)
        else:
            seg.update({"bound_s": None, "pass": None,
                        "why_not_judged": "the observer has no finite-time bound"})
        out.append(seg)
    return out


def controller_segments(result: SimulationResult, quantity: str,
                        force: list[dict[str, Any]] | None = None) -> list[dict[str, Any]]:
    """Per segment: s_ec (or e1) settling against its Lemma-1 bound counted from t0, the time
    the force error has entered its band for good in that segment (the cascade premise).
    """
    ctrl = _controller_times(result)
    if ctrl is None:
        return []
    force = force if force is not None else force_segments(result)
    t = result["t"]
    norm = error_norm(result, quantity)
    s_ec = error_norm(result, "s_ec")
    band = BANDS[quantity][0]
    out = []
    for (a, b), f in zip(segments(result), force):
        end = float(t[b - 1])
        seg: dict[str, Any] = {"start_s": float(t[a]), "end_s": end, "t0_s": f["measured_s"]}
        if f["measured_s"] is None:
            seg.update({"bound_s": None, "measured_s": None, "pass": None,
                        "why_not_judged": "the force estimate never enters its band in it"})
            out.append(seg)
            continue
        k0 = int(np.searchsorted(t, f["measured_s"]))
        s0 = float(s_ec[k0])
        bound = f["measured_s"] + settling_time_bound(s0, ctrl["T_ec2"], ctrl["rho_ec2"])
        if quantity == "e1":
            bound += ctrl["T_ec1"]
        measured = _settled_in(t, norm, k0, b, band)
        seg.update({"s_ec_at_t0": s0, "bound_s": bound, "measured_s": measured})
        seg["pass"], seg["why_not_judged"] = _verdict(measured, bound, end)
        out.append(seg)
    return out


def theorem_verdict(result: SimulationResult, quantity: str) -> dict[str, Any]:
    """The theorem's claim on ``quantity`` under its premises, over every segment.

    Returns ``segments`` (see :func:`force_segments`, :func:`controller_segments`),
    ``judged`` and ``passed`` counts, ``pass`` (None when nothing could be judged or the
    run did not complete) and ``first`` (the segment from t = 0).
    """
    force = force_segments(result)
    segs = force if quantity == "force_error" else controller_segments(result, quantity, force)
    judged = [s for s in segs if s["pass"] is not None]
    ok: bool | None = None
    if judged:
        ok = bool(result.status == "completed" and all(s["pass"] for s in judged))
    elif result.status != "completed":
        ok = False
    return {"segments": segs, "judged": len(judged),
            "passed": sum(bool(s["pass"]) for s in judged), "pass": ok,
            "first": segs[0] if segs else None}


def theorem_summary(result: SimulationResult) -> dict[str, dict[str, Any]]:
    """Per quantity (force error, s_ec, e1) the theorem's verdict in a few JSON-ready numbers:
    ``pass``, segments ``judged``, ``t0_s`` and ``bound_s`` of the first segment, and
    ``after_t0_s``, the longest settling time counted from its segment's t0 (force error:
    from the segment's start; None when a judged segment never settles).
    """
    if len(result["t"]) == 0:
        return {}
    out: dict[str, dict[str, Any]] = {}
    force = force_segments(result)
    for quantity in THEOREM_QUANTITIES:
        if quantity != "force_error" and _controller_times(result) is None:
            continue
        segs = force if quantity == "force_error" else \
            controller_segments(result, quantity, force)
        v = theorem_verdict(result, quantity)
        origin = "start_s" if quantity == "force_error" else "t0_s"
        delays: list[float | None] = [
            None if s["measured_s"] is None or s.get(origin) is None
            else float(s["measured_s"] - s[origin]) for s in segs
            if s["pass"] is not None or s["measured_s"] is not None]
        known = [d for d in delays if d is not None]
        out[quantity] = {"pass": v["pass"], "judged": v["judged"],
                         "t0_s": segs[0].get("t0_s") if segs else None,
                         "bound_s": segs[0].get("bound_s") if segs else None,
                         "after_t0_s": (max(known) if known and len(known) == len(delays)
                                        else None)}
    return out
