"""Why a claim fails: the ablations that separate its causes, and the label they give.

A failing claim's run is repeated with one change at a time (:data:`ABLATIONS`) and the
claim judged again the same way. The label names what the ablations that make it hold
changed:

- ``sensor``: holds with ideal sensors (no noise, quantization, delay, differencing);
- ``model``: holds when the simulated arm is the controller's model (no mass error,
  payload or friction);
- ``discretization``: holds with the implicit steps of Eqs. (8) and (10) or with half the
  control period;
- ``premise``: holds once the estimate is exact (the ``true_torque`` ablation: the
  controller's premise of Lemma 1);
- ``method``: fails under every ablation tried, its premise included (for ``atc-sim run``,
  also with all of them at once);
- ``run did not complete``: the run stopped early (e.g. diverged), so nothing is re-run.

Several labels can apply; all are listed, in the order above. ``atc-sim run`` tries, when no
single ablation makes a claim hold, every applicable one at once (:data:`COMBINED`): if that
holds, the label joins their categories with ``+`` (e.g. ``discretization + premise``: a
residual that neither change alone brings inside the band).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Mapping, Sequence

from .config import SimulationConfig

MODEL_KEYS = ("mass_scale", "payload_mass", "viscous_friction", "coulomb_friction")
CATEGORY_ORDER = ("sensor", "model", "discretization", "premise")
#: run only when the first phase explains nothing (twice the steps of the run)
SECOND_PHASE = ("half_period",)
COMBINED = "combined"  # every applicable ablation at once (atc-sim run's third phase)


@dataclasses.dataclass(frozen=True)
class Ablation:
    """One change of a run: its name, the cause it tests, what it does and when it applies."""

    name: str
    category: str
    description: str
    applies: Callable[[SimulationConfig], bool]
    apply: Callable[[SimulationConfig], SimulationConfig]


def _implicit(config: SimulationConfig) -> SimulationConfig:
    return config.replace(observer_params={**config.observer_params,
                                           "implicit_injection": True,
                                           "implicit_gain_update": True})


def _finer(config: SimulationConfig) -> SimulationConfig:
    h = config.control_period / 2
    step = config.plant_step
    if step is not None and abs(round(h / step) * step - h) > 1e-12 * h:
        step = None
    return config.replace(control_period=h, plant_step=step)


def _nominal_plant(config: SimulationConfig) -> SimulationConfig:
    return config.replace(plant={k: v for k, v in config.plant.items() if k not in MODEL_KEYS})


ABLATIONS: tuple[Ablation, ...] = (
    Ablation("ideal_sensor", "sensor", "ideal sensors (the sensor block removed)",
             lambda c: bool(c.sensor), lambda c: c.replace(sensor={})),
    Ablation("nominal_model", "model", "simulated arm = the controller's model",
             lambda c: any(k in c.plant for k in MODEL_KEYS), _nominal_plant),
    Ablation("implicit_steps", "discretization",
             "implicit steps of Eqs. (8) and (10) (implicit_injection, implicit_gain_update)",
             lambda c: c.observer == "arbitrary_time" and not (
                 c.observer_params.get("implicit_injection")
                 and c.observer_params.get("implicit_gain_update")), _implicit),
    Ablation("half_period", "discretization", "half the control period h",
             lambda c: True, _finer),
    Ablation("exact_estimate", "premise",
             "exact estimate: τ̂_ext = τ_ext (observer true_torque, ablation)",
             lambda c: c.observer != "true_torque",
             lambda c: c.replace(observer="true_torque", observer_params={})),
)


def ablated_configs(config: SimulationConfig, quantity: str | None = None,
                    phase: int | None = None) -> list[tuple[Ablation, SimulationConfig]]:
    """Every ablation that applies to ``config`` (and to a claim on ``quantity``), with the
    changed configuration; ``phase`` 1 or 2 keeps only that phase's (:data:`SECOND_PHASE`).
    """
    return [(a, a.apply(config)) for a in ABLATIONS
            if a.applies(config) and relevant(a, quantity)
            and (phase is None or (a.name in SECOND_PHASE) == (phase == 2))]


def combined_config(config: SimulationConfig, quantity: str | None = None
                    ) -> tuple[list[Ablation], SimulationConfig]:
    """Every ablation that applies to ``config`` (and to ``quantity``), applied one after the
    other in :data:`ABLATIONS`' order, and the categories they test.
    """
    applied = []
    for a in ABLATIONS:
        if a.applies(config) and relevant(a, quantity):
            applied.append(a)
            config = a.apply(config)
    return applied, config


def second_phase_needed(outcomes: Mapping[str, Mapping[str, Any]],
                        phrases: Sequence[str]) -> bool:
    """The costly ablations run only for a FAIL that nothing cheaper has explained."""
    return not phrases and not any(o.get("pass") for o in outcomes.values())


def label(outcomes: Mapping[str, Mapping[str, Any]], phrases: Sequence[str] = ()) -> str:
    """The cause label from each ablation's re-judged claim (``{name: {"pass": ...}}``) and
    the visible causes (:func:`visible_causes`, each a premise not met).
    """
    if any(p.startswith("the run did not complete") for p in phrases):
        return "run did not complete"
    fixed = {a.category for a in ABLATIONS if (outcomes.get(a.name) or {}).get("pass")}
    if phrases:
        fixed.add("premise")
    found = [c for c in CATEGORY_ORDER if c in fixed]
    if found:
        return ", ".join(found)
    together = outcomes.get(COMBINED) or {}
    if together.get("pass"):
        return " + ".join(c for c in CATEGORY_ORDER if c in together.get("categories", ()))
    return "method" if outcomes else "not measured"


def describe(outcomes: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """One line per ablation: what it changed, its verdict and its numbers."""
    by_name = {a.name: a.description for a in ABLATIONS}
    by_name[COMBINED] = "every ablation above at once"
    out = []
    for name, o in outcomes.items():
        verdict = {True: "PASS", False: "FAIL", None: "n/a"}[o.get("pass")]
        out.append(f"{by_name[name]}: {verdict} ({o.get('detail', '')})")
    return out


def diagnosis(outcomes: Mapping[str, Mapping[str, Any]],
              phrases: Sequence[str] = ()) -> dict[str, Any]:
    """The JSON-ready cause of a failing claim: ``label``, ``visible`` (premises visibly not
    met), ``ablations`` and ``lines`` (one per visible cause and per ablation).
    """
    return {"label": label(outcomes, phrases), "visible": list(phrases),
            "ablations": dict(outcomes),
            "lines": [p if p.startswith("the run did not complete") else f"premise not met: {p}"
                      for p in phrases] + describe(outcomes)}


def run_ablations(config: SimulationConfig,
                  judge: Callable[[Any], dict[str, Any]], quantity: str | None = None,
                  phrases: Sequence[str] = (),
                  simulate_fn: Callable[[SimulationConfig], Any] | None = None) -> dict[str, Any]:
    """Re-run ``config`` with every relevant ablation in this process, re-judge it with
    ``judge(result) -> {"pass": ..., "detail": ...}`` and return its :func:`diagnosis`.
    """
    if simulate_fn is None:
        from .exceptions import SimulationDiverged
        from .simulation import simulate

        def simulate_fn(c: SimulationConfig) -> Any:
            try:
                return simulate(c)
            except SimulationDiverged as exc:
                return exc.result

    outcomes = {a.name: judge(simulate_fn(changed))
                for a, changed in ablated_configs(config, quantity, phase=1)}
    if second_phase_needed(outcomes, phrases):
        outcomes.update({a.name: judge(simulate_fn(changed))
                         for a, changed in ablated_configs(config, quantity, phase=2)})
    return diagnosis(outcomes, phrases)


def visible_causes(claim: Mapping[str, Any]) -> list[str]:
    """Causes read off a failing settling claim without any re-run: the premise visibly not
    met (phrases; empty when none applies).

    - the run ends before the bound;
    - judged from t = 0, a contact begins after the bound (Lemma 1 from t = 0 assumes the
      disturbance-free, exact-estimate loop from the start; a later contact is outside it);
    - a failing segment of the force claim in which the adaptive gain never exceeds the
      bound on ‖τ̇_ext‖ (Theorem 1 needs α_o ≥ τ̄1).
    """
    out = []
    bound, end = claim.get("bound_s"), claim.get("t_end_s")
    if bound is not None and end is not None and end < bound:
        out.append(f"the run ends at {end:.3f} s, before the bound {bound:.3f} s")
    first = claim.get("first_switch_s")
    measured = claim.get("measured_s")
    if claim.get("mode") == "exact_start" and bound is not None and first is not None \
            and first > bound and (measured is None or measured > first):
        out.append(f"a contact begins at {first:.3f} s, after the bound {bound:.3f} s "
                   "counted from t = 0")
    t_o2, need = claim.get("observer_T_o2_s"), claim.get("requirement_s")
    if t_o2 is not None and need is not None and t_o2 >= need:
        out.append(f"the observer is designed for T_o2 = {t_o2:g} s, not for the task's "
                   f"{1e3 * need:g} ms requirement")
    for seg in claim.get("segments", []):
        if seg.get("pass") is False and "tau_dot_bound" in seg and \
                seg.get("gain_reached_s") is None:
            out.append(f"in [{seg['start_s']:.3f}, {seg['end_s']:.3f}] s the adaptive gain "
                       f"never exceeds ‖τ̇_ext‖ ≤ {seg['tau_dot_bound']:.3g} N m/s (Theorem 1 "
                       "needs α_o ≥ τ̄1)")
    return out


def needs_rerun(phrases: Sequence[str]) -> bool:
    """False when a visible cause already explains the failure (horizon, later contact)."""
    return not any(p.startswith(("the run ends", "a contact begins", "the observer is designed",
                                 "the run did not complete")) for p in phrases)


OBSERVER_QUANTITIES = frozenset({"force_error", "e_vir"})
"""Claims on the observer itself: an exact estimate (the premise ablation) says nothing of them."""


def relevant(ablation: Ablation, quantity: str | None) -> bool:
    """An exact estimate says nothing about a claim on the estimate itself."""
    return not (ablation.category == "premise" and quantity in OBSERVER_QUANTITIES)


def _theorem_judge(quantity: str) -> Callable[[Any], dict[str, Any]]:
    from .premises import theorem_verdict

    def judge(result: Any) -> dict[str, Any]:
        v = theorem_verdict(result, quantity)
        bad = [s for s in v["segments"] if s["pass"] is False]
        shown = bad or [s for s in v["segments"] if s["pass"] is not None][:1]
        detail = "; ".join(
            f"[{s['start_s']:.3f}, {s['end_s']:.3f}] s: "
            f"{'never' if s['measured_s'] is None else format(s['measured_s'], '.3f') + ' s'}"
            f" against {s['bound_s']:.3f} s" for s in shown if s.get("bound_s") is not None)
        return {"pass": v["pass"], "detail": f"{quantity} {detail or 'not judged'}"}
    return judge


def _settling_judge(quantity: str) -> Callable[[Any], dict[str, Any]]:
    from .metrics import measure

    def judge(result: Any) -> dict[str, Any]:
        arrays = ("tau_ext_hat", "tau_ext") if quantity == "force_error" else (quantity,)
        if not all(name in result for name in arrays):  # the ablated run's blocks lack it
            return {"pass": None, "detail": f"{quantity} not recorded by this run"}
        m = measure(result, quantity)
        shown = [("never" if x is None else f"{x:.3f} s") for x in (m["measured_s"], m["bound_s"])]
        return {"pass": m["pass"], "detail": f"{quantity} {shown[0]} against {shown[1]}"}
    return judge


def attach_run_causes(summary: dict[str, Any], config: SimulationConfig,
                      progress: Callable[[str], None] | None = None,
                      not_measured: str | None = None) -> None:
    """Give every failing claim of a run's summary its cause (:func:`diagnosis`).

    Each theorem verdict that FAILs gets ``summary["theorem"][q]["cause"]``; each settling
    claim that FAILs (e.g. s_ec counted from t = 0) gets ``summary["settling"][q]["diagnosis"]``
    beside its visible ``cause`` phrases. A FAIL that no visible cause explains is re-run
    once per ablation (each ablation's run shared by all claims; all of them at once when
    none alone makes it hold, :data:`COMBINED`), unless ``not_measured``
    says why it is not (then it is labelled ``not measured`` with that line).
    """
    from .exceptions import SimulationDiverged
    from .simulation import simulate

    results: dict[str, Any] = {}

    def simulate_once(name: str, changed: SimulationConfig, description: str) -> Any:
        if name not in results:
            if progress is not None:
                progress(description)
            try:
                results[name] = simulate(changed)
            except SimulationDiverged as exc:
                results[name] = exc.result
        return results[name]

    def cause(quantity: str, phrases: Sequence[str],
              judge: Callable[[Any], dict[str, Any]]) -> dict[str, Any]:
        if not needs_rerun(phrases):
            return diagnosis({}, phrases)
        if not_measured is not None:
            found = diagnosis({}, phrases)
            if not phrases:
                found["lines"] = [f"not measured: {not_measured}"]
            return found
        outcomes = {a.name: judge(simulate_once(a.name, c, a.description))
                    for a, c in ablated_configs(config, quantity, phase=1)}
        if second_phase_needed(outcomes, phrases):
            outcomes.update({a.name: judge(simulate_once(a.name, c, a.description))
                             for a, c in ablated_configs(config, quantity, phase=2)})
        applied, together = combined_config(config, quantity)
        if second_phase_needed(outcomes, phrases) and len(applied) > 1:
            key = COMBINED + ":" + ",".join(a.name for a in applied)
            outcomes[COMBINED] = {**judge(simulate_once(key, together,
                                                        "every ablation above at once")),
                                  "categories": sorted({a.category for a in applied})}
        return diagnosis(outcomes, phrases)

    stopped = [p for s in summary.get("settling", {}).values() for p in s.get("cause", [])
               if p.startswith("the run did not complete")][:1]
    for quantity, verdict in summary.get("theorem", {}).items():
        if verdict["pass"] is False:
            phrases = stopped or visible_causes({"segments": verdict["segments"]})
            verdict["cause"] = cause(quantity, phrases, _theorem_judge(quantity))
    for quantity, claim in summary.get("settling", {}).items():
        if claim["pass"] is False:
            claim["diagnosis"] = cause(quantity, claim.get("cause", []),
                                       _settling_judge(quantity))
