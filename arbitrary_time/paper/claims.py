"""Measured settling times, checked against the paper's designed bounds.

Every claim is a JSON-ready dict with at least ``id``, ``section``, ``text``, ``kind`` and
``pass``. Settling claims measure, with :func:`~arbitrary_time.metrics.settling_time`, the time
after which the Euclidean norm of an error stays inside a band until the end of the run. They
compare it with the bound of :func:`~arbitrary_time.metrics.designed_bounds`.

The force-estimation error is the true one, ‖τ̂_ext − τ_ext‖, and not the observer's own
s_o = v_F − τ_raw. The paper's observer bound assumes a smooth τ_ext (Assumption 2). Contact
switches (a joint spring engaging, or the end effector touching the plane) make τ_ext
non-smooth. The force claims therefore leave out ``SWITCH_WINDOW`` seconds after each
switch, and report the largest error inside those windows separately.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping, Sequence

import numpy as np

from ..config import SimulationConfig
from ..exceptions import ConfigError
from ..metrics import (
    BANDS,
    bound_for,
    error_norm,
    max_or_none,
    measure,
    settling_time,
    switch_mask,
    switch_times,
)
from ..premises import PREMISE_TEXT, THEOREM_QUANTITIES, force_segments, theorem_verdict
from ..results import SimulationResult

RATIO_TIME = 2.0  # [s] Fig. 5(d): where |e1| of ours and of [13] are compared
RATIO_FACTOR = 10.0  # Fig. 5(d): [13]'s |e1(RATIO_TIME)| must be this many times ours
FLATTENING_TOLERANCE = 0.25  # Fig. 2(d): allowed relative deviation from the quasi-static value
SCALAR_BAND = 1e-6  # Fig. 5(a): |e| band of the scalar test
SENSITIVITY_BANDS = (1e-3, 1e-4)  # s_ec and force verdicts are also shown at these bands
EFFORT_TOLERANCE = 0.1  # Fig. 5(a, b): "the same control force" = peak |u| within ±10 %


def band_sensitivity(result: SimulationResult, quantity: str,
                     bands: Sequence[float] = SENSITIVITY_BANDS) -> list[dict[str, Any]]:
    """The settling time and verdict of ``quantity`` at each of ``bands`` (same bound, same
    switch windows as the claim), so that a reader sees how much a verdict hangs on its band.
    """
    t = result["t"]
    norm = error_norm(result, quantity)
    if quantity == "force_error":
        norm = np.where(switch_mask(result), 0.0, norm)
    bound = bound_for(result, quantity)[0]
    out = []
    for band in bands:
        measured = settling_time(t, norm, band)
        ok = None if bound is None else bool(result.status == "completed"
                                             and measured is not None and measured <= bound)
        out.append({"band": band, "measured_s": measured, "pass": ok})
    return out


def not_applicable(claim: dict[str, Any], reason: str) -> dict[str, Any]:
    """Mark a claim not applicable (verdict None), keeping what it measured and why."""
    claim["measured_pass"] = claim["pass"]
    claim["pass"] = None
    claim["not_applicable"] = reason
    return claim


EXACT_START = "assumes an exact estimate from the start"
PREMISES = {**PREMISE_TEXT, "e_vir": "Theorem 1: from the observer's start"}


def settling_claim(claim_id: str, section: str, text: str, experiment: str,
                   result: SimulationResult, quantity: str,
                   premise: str = "theorem") -> dict[str, Any]:
    """A claim that ``quantity`` settles into its band within its designed bound.

    ``premise = "theorem"`` judges it under the theorem's premises
    (:func:`~arbitrary_time.premises.theorem_verdict` for the force error, s_ec and e1: per
    segment between contact switches, the controller's bound counted from t0);
    ``"exact_start"`` judges s_ec and e1 from t = 0 (:data:`EXACT_START`). The claim keeps the
    numbers measured from t = 0 (:func:`~arbitrary_time.metrics.measure`) either way.
    """
    claim: dict[str, Any] = {"id": claim_id, "section": section, "text": text,
                             "kind": "settling", "claim_type": "theorem",
                             "experiment": experiment, "runs": [experiment],
                             "status": result.status, "mode": premise}
    claim.update(measure(result, quantity))
    switches = switch_times(result)
    claim["t_end_s"] = float(result["t"][-1]) if len(result["t"]) else None
    claim["first_switch_s"] = float(switches[0]) if switches.size else None
    if quantity in ("s_ec", "force_error"):
        claim["at_bands"] = band_sensitivity(result, quantity)
    own_law = quantity != "force_error" and "T_ec2" not in \
        result.metadata.get("controller", {}).get("params", {})
    if premise == "exact_start" or quantity not in THEOREM_QUANTITIES or own_law:
        claim["premise"] = EXACT_START if premise == "exact_start" else \
            "from t = 0, the law's own bound" if own_law else PREMISES.get(quantity, "from t = 0")
        return claim
    verdict = theorem_verdict(result, quantity)
    first = verdict["first"] or {}
    claim.update({"premise": PREMISES[quantity], "segments": verdict["segments"],
                  "segments_judged": verdict["judged"], "segments_passed": verdict["passed"],
                  "pass": verdict["pass"], "from_t0": {k: claim[k] for k in
                                                      ("measured_s", "bound_s", "pass")}})
    if quantity != "force_error" or first.get("bound_s") is not None:
        claim.update({"measured_s": first.get("measured_s"), "bound_s": first.get("bound_s"),
                      "t0_s": first.get("t0_s")})
        claim["bound_name"] = {"force_error": "T_α + T_o2",
                               "s_ec": "t0 + T_ec2 (1 − exp(−‖s_ec(t0)‖^ρ_ec2))",
                               "e1": "t0 + T_ec2 (1 − exp(−‖s_ec(t0)‖^ρ_ec2)) + T_ec1"
                               }[quantity]
    if verdict["pass"] is None:
        claim["not_applicable"] = "no segment could be judged: " + "; ".join(
            sorted({s["why_not_judged"] for s in verdict["segments"]} - {""}))
        claim["measured_pass"] = None
    return claim


def controller_claims(claim_id: str, section: str, text: str, experiment: str,
                      result: SimulationResult, quantity: str) -> list[dict[str, Any]]:
    """A controller claim twice: under the cascade premise (``claim_id``) and from t = 0,
    which assumes an exact estimate from the start (``claim_id.exact_start``).
    """
    return [settling_claim(claim_id, section, text + " (from t0)", experiment, result,
                           quantity),
            settling_claim(f"{claim_id}.exact_start", section, text + " (from t = 0)",
                           experiment, result, quantity, premise="exact_start")]


def recovery_claim(claim_id: str, section: str, text: str, experiment: str,
                   result: SimulationResult, requirement: float) -> dict[str, Any]:
    """A task requirement: after each contact switch the force error is back in its band
    (for good, until the next switch) within ``requirement`` seconds.
    """
    segs = force_segments(result)[1:]
    times = [None if s["measured_s"] is None else s["measured_s"] - s["start_s"] for s in segs]
    ok = bool(result.status == "completed" and all(x is not None and x <= requirement
                                                   for x in times))
    return {"id": claim_id, "section": section, "text": text, "kind": "recovery",
            "claim_type": "task", "experiment": experiment, "runs": [experiment],
            "premise": "task requirement (not a claim of the theorem)",
            "requirement_s": requirement, "switch_times_s": [s["start_s"] for s in segs],
            "observer_T_o2_s": result.metadata.get("observer", {}).get("params", {}).get("T_o2"),
            "recovery_s": times, "pass": ok if segs else None,
            **({} if segs else {"not_applicable": "the run has no contact switch",
                                "measured_pass": None})}


def ordering_claim(claim_id: str, section: str, text: str, labels: Sequence[str],
                   times: Sequence[float | None]) -> dict[str, Any]:
    """A claim that measured settling times strictly increase in the given order."""
    known = [x for x in times if x is not None]
    ok = len(known) == len(times) and all(a < b for a, b in zip(known, known[1:]))
    return {"id": claim_id, "section": section, "text": text, "kind": "ordering",
            "claim_type": "figure",
            "labels": list(labels), "measured_s": list(times), "pass": bool(ok)}


def ratio_claim(claim_id: str, section: str, text: str, ours: SimulationResult,
                other: SimulationResult, quantity: str = "e1") -> dict[str, Any]:
    """A claim that ``other``'s error at RATIO_TIME is at least RATIO_FACTOR times ours."""
    ours_value = _value_at(ours, quantity, RATIO_TIME)
    other_value = _value_at(other, quantity, RATIO_TIME)
    ratio = None
    ok = False
    if ours_value is not None and other_value is not None:
        if ours_value > 0:
            ratio = other_value / ours_value
        ok = other_value >= RATIO_FACTOR * ours_value
    return {"id": claim_id, "section": section, "text": text, "kind": "ratio",
            "claim_type": "figure",
            "quantity": quantity, "unit": BANDS[quantity][1], "time_s": RATIO_TIME,
            "ours": ours_value, "other": other_value, "ratio": ratio, "factor": RATIO_FACTOR,
            "pass": ok}


def _value_at(result: SimulationResult, quantity: str, time: float) -> float | None:
    """‖x(time)‖, or None when the run ended before ``time``."""
    t = result["t"]
    k = int(np.searchsorted(t, time))
    return float(error_norm(result, quantity)[k]) if k < len(t) else None


def faster_claim(claim_id: str, section: str, text: str, ours: SimulationResult,
                 other: SimulationResult, quantity: str = "e1") -> dict[str, Any]:
    """A claim that ours settles into the band of ``quantity`` before ``other`` does."""
    band, unit = BANDS[quantity]
    times = [settling_time(r["t"], error_norm(r, quantity), band) for r in (ours, other)]
    ok = times[0] is not None and (times[1] is None or times[0] < times[1])
    return {"id": claim_id, "section": section, "text": text, "kind": "faster",
            "claim_type": "figure",
            "quantity": quantity, "band": band, "unit": unit, "ours_s": times[0],
            "other_s": times[1], "pass": bool(ok)}


def flattening_claim(claim_id: str, section: str, text: str, result: SimulationResult,
                     ke: float, Kd: float) -> dict[str, Any]:
    """Fig. 2(d): the admittance lowers q1r's positive peak by about ke / (Kd + ke).

    Quasi-statically, K_d (q_r − q_d) = −k_e q on q > 0 with q ≈ q_r gives
    q_r = q_d K_d / (K_d + k_e).
    """
    q_d, q_r = result["q_d"][:, 0], result["q_r"][:, 0]
    reduction = 1.0 - float(np.max(q_r)) / float(np.max(q_d))
    predicted = ke / (Kd + ke)
    ok = abs(reduction - predicted) <= FLATTENING_TOLERANCE * predicted
    return {"id": claim_id, "section": section, "text": text, "kind": "flattening",
            "claim_type": "figure",
            "measured": reduction, "predicted": predicted, "tolerance": FLATTENING_TOLERANCE,
            "pass": bool(ok)}


def scalar_claim(claim_id: str, section: str, text: str, t: np.ndarray, e: np.ndarray,
                 bound: float, bound_name: str, u: np.ndarray) -> dict[str, Any]:
    """A claim that the scalar test's |e| settles into SCALAR_BAND within ``bound``; records
    the peak control effort max |u| beside it.
    """
    measured = settling_time(t, e, SCALAR_BAND)
    return {"id": claim_id, "section": section, "text": text, "kind": "settling",
            "claim_type": "theorem", "premise": "Lemma 1 on ẋ = u from the assumed e(0)",
            "quantity": "e", "band": SCALAR_BAND, "unit": "", "measured_s": measured,
            "bound_s": bound, "bound_name": bound_name, "first_entry_s": None,
            "peak_after_bound": max_or_none(np.abs(e[t >= bound])),
            "peak_abs_u": float(np.max(np.abs(u))),
            "pass": bool(measured is not None and measured <= bound)}


def effort_claim(claim_id: str, section: str, text: str, ours: np.ndarray,
                 other: np.ndarray) -> dict[str, Any]:
    """Fig. 5(a, b)'s premise: both laws use the same control force, i.e. their peak |u|
    agree within EFFORT_TOLERANCE (relative to the larger).
    """
    peaks = float(np.max(np.abs(ours))), float(np.max(np.abs(other)))
    spread = abs(peaks[0] - peaks[1]) / max(peaks)
    return {"id": claim_id, "section": section, "text": text, "kind": "effort",
            "claim_type": "figure",
            "ours": peaks[0], "other": peaks[1], "spread": spread,
            "tolerance": EFFORT_TOLERANCE, "pass": bool(spread <= EFFORT_TOLERANCE)}


def aggregate_claim(claim_id: str, section: str, text: str, values: Sequence[float | None],
                    bound: float, bound_name: str, quantity: str) -> dict[str, Any]:
    """A claim that the largest of several measured settling times is within ``bound``.

    ``worst_sample`` is the index of the largest (or of the first unsettled) value.
    """
    values = list(values)
    known = [v for v in values if v is not None]
    worst = max(known) if len(known) == len(values) and known else None
    index = values.index(worst if worst is not None else None) if values else None
    return {"id": claim_id, "section": section, "text": text, "kind": "aggregate",
            "claim_type": "theorem",
            "quantity": quantity, "band": BANDS[quantity][0], "unit": BANDS[quantity][1],
            "samples": len(values), "unsettled": len(values) - len(known),
            "measured_s": worst, "worst_sample": index, "bound_s": bound,
            "bound_name": bound_name, "pass": bool(worst is not None and worst <= bound)}


def count_claim(claim_id: str, section: str, text: str,
                passes: Sequence[bool | None]) -> dict[str, Any]:
    """A claim that every sample meets its own bound; records how many do (None: a sample
    whose premise is not met, left out of the verdict and counted as ``not_judged``).
    """
    judged = [p for p in passes if p is not None]
    return {"id": claim_id, "section": section, "text": text, "kind": "count",
            "claim_type": "theorem", "samples": len(passes),
            "passed_samples": int(sum(judged)), "not_judged": len(passes) - len(judged),
            "failing_samples": [i for i, p in enumerate(passes) if p is False],
            "pass": bool(judged) and all(judged)}


@dataclasses.dataclass(frozen=True)
class Bounds:
    """The designed bounds of one tuning [s]: T_ec1 + T_ec2, T_ec2 and T_o2."""

    t_ec: float
    t_ec2: float
    t_o2: float | None

    @classmethod
    def of(cls, config: SimulationConfig) -> "Bounds":
        """The bounds of a configuration's arbitrary-time controller (and observer)."""
        from ..controllers.arbitrary_time_smc import ArbitraryTimeSMCParams
        from ..observers.arbitrary_time import ArbitraryTimeParams

        if config.controller != "arbitrary_time":
            raise ConfigError("a certificate judges the arbitrary-time controller's bounds; "
                              f"the spec uses {config.controller!r}", "base.controller")
        p = ArbitraryTimeSMCParams.from_mapping(config.controller_params).to_dict()
        t_o2 = None
        if config.observer == "arbitrary_time":
            o = ArbitraryTimeParams.from_mapping(config.observer_params).to_dict()
            t_o2 = float(o["T_o2"])
        return cls(float(p["T_ec1"] + p["T_ec2"]), float(p["T_ec2"]), t_o2)


def ic_claims(rows: Sequence[Mapping[str, Any]], bounds: Bounds,
              section: str = "Initial-condition sweep") -> list[dict[str, Any]]:
    """The claims of an initial-condition sweep (``atc-sim paper`` and ``certify``).

    Each controller claim twice: under the cascade premise (counted from t0, the time the
    force estimate has entered its band; ids ``sweep.<claim>``) and from t = 0, which
    assumes an exact estimate from the start (``sweep.<claim>.exact_start``).

    Args:
        rows: one dict per start with ``status``; per quantity (``e1``, ``s_ec``,
            ``force_error``) a dict holding ``settling_s`` (None: not settled) and ``pass``
            (within its own bound from t = 0); and ``theorem``, per quantity the
            :func:`~arbitrary_time.premises.theorem_summary` (``pass``, ``after_t0_s``).
        bounds: the tuning's designed bounds.
        section: the claims' section label.
    """
    def values(q: str) -> list[float | None]:
        return [None if r["status"] == "failed" else (r.get(q) or {}).get("settling_s")
                for r in rows]

    def after_t0(q: str) -> list[float | None]:
        return [None if r["status"] == "failed" else
                ((r.get("theorem") or {}).get(q) or {}).get("after_t0_s") for r in rows]

    def passes(q: str) -> list[bool]:
        return [bool((r.get(q) or {}).get("pass")) for r in rows]

    def theorem_passes(q: str) -> list[bool | None]:
        return [False if r["status"] == "failed" else
                ((r.get("theorem") or {}).get(q) or {}).get("pass") for r in rows]

    cascade = {"premise": "cascade: counted from t0, the time the force estimate has entered "
                          "its band"}
    exact = {"premise": EXACT_START}
    out = [
        {**aggregate_claim("sweep.e1_max", section, "max over q(0) of e1's settling time, "
                           "counted from t0, within T_ec1 + T_ec2", after_t0("e1"),
                           bounds.t_ec, "T_ec1 + T_ec2", "e1"), **cascade},
        {**aggregate_claim("sweep.e1_max.exact_start", section, "max over q(0) of e1's "
                           "settling time within T_ec1 + T_ec2", values("e1"), bounds.t_ec,
                           "T_ec1 + T_ec2", "e1"), **exact},
        {**aggregate_claim("sweep.s_ec_max", section, "max over q(0) of s_ec's settling "
                           "time, counted from t0, within T_ec2 (the bound for any state)",
                           after_t0("s_ec"), bounds.t_ec2, "T_ec2", "s_ec"), **cascade},
        {**aggregate_claim("sweep.s_ec_max.exact_start", section, "max over q(0) of s_ec's "
                           "settling time within T_ec2 (the bound for any q(0))",
                           values("s_ec"), bounds.t_ec2, "T_ec2", "s_ec"), **exact},
        {**count_claim("sweep.s_ec_each", section, "every sample's s_ec within its own "
                       "Lemma-1 bound from t0", theorem_passes("s_ec")), **cascade},
        {**count_claim("sweep.s_ec_each.exact_start", section, "every sample's s_ec within "
                       "its own Lemma-1 bound from t = 0", passes("s_ec")), **exact},
    ]
    if bounds.t_o2 is not None:
        out.append({**count_claim("sweep.force_error_each", section, "every sample's force "
                                  "estimate within T_α + T_o2 (Theorem 1)",
                                  theorem_passes("force_error")),
                    "premise": PREMISES["force_error"]})
    return out
