"""The cause of every failing claim of ``atc-sim paper``: its runs again, one ablation each.

For each failing claim the runs it judged (the worst start of a sweep maximum, at most
``MAX_SAMPLES`` failing starts of a sweep count) are repeated with every ablation of
:mod:`arbitrary_time.causes`, in parallel like the reproduction's own runs, and the claim is
judged again on each. ``claim["cause"]`` then holds the label, the ablations' verdicts and
their numbers (one line each in the report).
"""

from __future__ import annotations

import time
from typing import Any, Callable, Mapping, MutableMapping, Sequence

from .. import metrics
from ..causes import (
    ablated_configs,
    diagnosis,
    needs_rerun,
    second_phase_needed,
    visible_causes,
)
from ..config import SimulationConfig
from ..premises import theorem_summary, theorem_verdict
from ..results import SimulationResult
from . import claims as C
from .experiments import Job, RunOutput, run_jobs, sweep_job_name

MAX_SAMPLES = 3  # failing sweep starts re-run per count claim
VERDICT = {True: "PASS", False: "FAIL", None: "n/a"}
Judge = Callable[[Mapping[str, SimulationResult]], dict[str, Any]]


def _s(x: float | None) -> str:
    return "never" if x is None else f"{x:.3f} s"


def claim_runs(claim: Mapping[str, Any]) -> list[str]:
    """The runs a failing claim is re-judged on (empty: its kind is not re-run)."""
    if claim["kind"] == "aggregate":
        i = claim.get("worst_sample")
        return [] if i is None else [sweep_job_name(i)]
    if claim["kind"] == "count":
        return [sweep_job_name(i) for i in claim.get("failing_samples", [])[:MAX_SAMPLES]]
    if claim["kind"] in ("settling", "recovery"):
        return list(claim.get("runs", []))
    return []


def claim_quantity(claim: Mapping[str, Any]) -> str | None:
    """The quantity a claim is about (a recovery claim: the force error)."""
    if claim["kind"] == "recovery" or "force_error" in claim["id"]:
        return "force_error"
    return claim.get("quantity")


def _sample_value(result: SimulationResult, quantity: str, exact: bool) -> float | None:
    if exact:
        return metrics.measure(result, quantity)["measured_s"]
    return (theorem_summary(result).get(quantity) or {}).get("after_t0_s")


def claim_judge(claim: Mapping[str, Any]) -> Judge:
    """A function judging ``claim`` again on re-run results ({run name: result})."""
    kind, quantity = claim["kind"], str(claim.get("quantity"))
    exact = claim["id"].endswith(".exact_start")

    def settling(results: Mapping[str, SimulationResult]) -> dict[str, Any]:
        (name, result), = results.items()
        c = C.settling_claim(claim["id"], claim["section"], claim["text"], name, result,
                             quantity, premise=claim.get("mode", "theorem"))
        failing = [g for g in c.get("segments", []) if g["pass"] is False]
        shown = failing or ([g for g in c.get("segments", []) if g["pass"] is not None][:1])
        detail = "; ".join(f"[{g['start_s']:.3f}, {g['end_s']:.3f}] s: {_s(g['measured_s'])} "
                           f"against {_s(g['bound_s'])}" for g in shown) or \
            f"{_s(c['measured_s'])} against {_s(c['bound_s'])}"
        return {"pass": c["pass"], "measured_s": c["measured_s"], "bound_s": c["bound_s"],
                "detail": f"{quantity} {detail}"}

    def recovery(results: Mapping[str, SimulationResult]) -> dict[str, Any]:
        (name, result), = results.items()
        c = C.recovery_claim(claim["id"], claim["section"], claim["text"], name, result,
                             claim["requirement_s"])
        times = ", ".join("never" if x is None else f"{1e3 * x:.0f} ms"
                          for x in c["recovery_s"])
        return {"pass": c["pass"], "recovery_s": c["recovery_s"],
                "detail": f"back in band after {times}"}

    def aggregate(results: Mapping[str, SimulationResult]) -> dict[str, Any]:
        values = {n: _sample_value(r, quantity, exact) for n, r in results.items()}
        ok = all(v is not None and v <= claim["bound_s"] for v in values.values())
        return {"pass": ok, "values_s": values, "detail": ", ".join(
            f"{n}: {_s(v)} against {_s(claim['bound_s'])}" for n, v in values.items())}

    def count(results: Mapping[str, SimulationResult]) -> dict[str, Any]:
        q = "force_error" if "force_error" in claim["id"] else "s_ec"
        verdicts = {n: (metrics.measure(r, q)["pass"] if exact else
                        theorem_verdict(r, q)["pass"]) for n, r in results.items()}
        ok = all(v is not False for v in verdicts.values())
        return {"pass": ok, "samples": verdicts, "detail": ", ".join(
            f"{n}: {VERDICT[v]}" for n, v in verdicts.items())}

    return {"settling": settling, "recovery": recovery, "aggregate": aggregate,
            "count": count}[kind]


def attach_causes(claims: Sequence[MutableMapping[str, Any]],
                  outputs: Mapping[str, RunOutput], workers: int = 2,
                  progress: Any = None) -> dict[str, Any]:
    """Re-run every failing claim's runs with each ablation and store ``claim["cause"]``.

    Two phases: every cheap ablation first; the costly ones (:data:`~arbitrary_time.causes.
    SECOND_PHASE`) only for a claim that nothing in the first phase explains. Returns the
    ablation runs' bookkeeping (``runs``, ``wall_time_s``) for the metrics.
    """
    start = time.perf_counter()
    plans: list[tuple[MutableMapping[str, Any], list[str], list[str]]] = []
    for claim in (c for c in claims if c["pass"] is False):
        phrases = visible_causes(claim) if claim["kind"] in ("settling", "recovery") else []
        runs = claim_runs(claim) if needs_rerun(phrases) else []
        if phrases and not runs:
            claim["cause"] = diagnosis({}, phrases)
        elif not runs:
            claim["cause"] = {"label": "not measured", "visible": [], "ablations": {},
                              "lines": [f"no ablation re-run for a {claim['kind']} claim"]}
        else:
            plans.append((claim, runs, phrases))
    done: dict[str, RunOutput] = {}
    outcomes: dict[str, dict[str, dict[str, Any]]] = {c["id"]: {} for c, _, _ in plans}
    for phase in (1, 2):
        todo = [(c, runs, phrases) for c, runs, phrases in plans
                if phase == 1 or second_phase_needed(outcomes[c["id"]], phrases)]
        wanted: dict[str, Job] = {}
        names: dict[str, dict[str, list[str]]] = {}
        for claim, runs, _ in todo:
            for run in runs:
                config = SimulationConfig.from_mapping(outputs[run].metadata["config"])
                for ablation, changed in ablated_configs(config, claim_quantity(claim), phase):
                    name = f"{run}~{ablation.name}"
                    if name not in done:
                        wanted.setdefault(name, Job(name, changed))
                    names.setdefault(claim["id"], {}).setdefault(ablation.name, []).append(name)
        if wanted:
            done.update(run_jobs(list(wanted.values()), workers=workers, progress=progress))
        for claim, _, _ in todo:
            judge = claim_judge(claim)
            for ablation_name, runs_done in names.get(claim["id"], {}).items():
                results = {n.split("~")[0]: done[n].result() for n in runs_done}
                outcomes[claim["id"]][ablation_name] = judge(results)
    for claim, runs, phrases in plans:
        claim["cause"] = {**diagnosis(outcomes[claim["id"]], phrases), "runs": runs}
    return {"runs": len(done), "wall_time_s": round(time.perf_counter() - start, 1)}
