"""``atc-sim certify``: the settling-time claim over many random starts, judged like the paper.

The paper's central claim is that e1 settles within T_ec1 + T_ec2 and s_ec within its
Lemma-1 bound T_ec2 (1 − exp(−‖s_ec(0)‖^ρ_ec2)) (so within T_ec2) from *any* initial
condition. A certificate runs a sweep spec whose axis draws the starts (shipped:
``specs/certify_twolink.toml``, 1000 starts, and ``specs/certify_panda.toml``, 100 starts),
and judges with the same claims as ``atc-sim paper``'s initial-condition sweep
(:func:`arbitrary_time.paper.claims.ic_claims`):

- ``e1_max``: the largest settling time of e1 over the starts is within T_ec1 + T_ec2;
- ``s_ec_max``: the largest settling time of s_ec is within T_ec2 (its bound for any start);
- ``s_ec_each``: every start's s_ec settles within its own Lemma-1 bound (fraction inside);
- ``force_error_max``: the force error's largest settling time against T_o2, reported but
  not part of the verdict (the certificate is about the controller's claim).

A run that diverged, failed or never settled counts as outside. The worst start of e1 and of
s_ec is re-run with every signal recorded into ``DIR/worst/<quantity>/`` (a normal run folder:
``atc-sim replay`` shows it, ``atc-sim run --config .../config.toml`` repeats it).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

from ..config import to_toml
from ..exceptions import ConfigError, SimulationDiverged
from ..files import atomic_write, output_lock
from ..paper.claims import Bounds, ic_claims
from .runner import run_sweep
from .spec import SweepSpec
from .summary import _save

SPECS_DIR = Path(__file__).resolve().parent / "specs"
ROBOTS = ("twolink", "panda")
JUDGED = ("e1_max", "s_ec_max", "s_ec_each")  # under the cascade premise; each also
EXACT = tuple(f"{c}.exact_start" for c in JUDGED)  # from t = 0 (an exact estimate assumed)
CAUSE_STARTS = 2  # failing starts re-run with the ablations per failing claim


def shipped_spec(robot: str) -> Path:
    """The certificate spec shipped for ``robot`` (``twolink`` or ``panda``)."""
    if robot not in ROBOTS:
        raise ConfigError(f"no shipped certificate for {robot!r}; choose from "
                          f"{', '.join(ROBOTS)} or give --spec", "--robot")
    return SPECS_DIR / f"certify_{robot}.toml"


def certificate_spec(path: Path, samples: int | None = None,
                     progress: bool = False) -> SweepSpec:
    """Load a certificate spec, optionally with its sample axis cut to ``samples`` starts.

    Uniform samples are drawn row by row, so the first N starts of the full certificate are
    the N starts of a reduced one (their stored runs are shared).
    """
    from .spec import MAX_RUNS, parse_spec_file, read_spec_file

    if samples is not None and not 1 <= samples <= MAX_RUNS:
        raise ConfigError(f"--samples {samples}; expected 1 to {MAX_RUNS}", "--samples")
    data, raw = read_spec_file(path)
    if samples is not None:
        axes = data.get("axis", [])
        sampled = [a for a in axes if isinstance(a, dict) and "sample" in a] \
            if isinstance(axes, list) else []
        if len(sampled) != 1:
            raise ConfigError("--samples needs a spec with exactly one sample axis", str(path))
        sampled[0]["samples"] = samples
    return parse_spec_file(data, path, raw, progress=progress)


# --------------------------------------------------------------------------------------------
def worst_index(rows: Sequence[Mapping[str, Any]], quantity: str) -> int | None:
    """The start farthest from its bound: a failed or unsettled one first, else the largest
    settling time / bound.
    """
    def badness(r: Mapping[str, Any]) -> float:
        m = r.get(quantity) or {}
        if r["status"] == "failed" or m.get("settling_s") is None:
            return math.inf
        bound = m.get("bound_s")
        return m["settling_s"] / bound if bound else m["settling_s"]

    if not rows:
        return None
    scores = [badness(r) for r in rows]
    return max(range(len(rows)), key=lambda i: (scores[i], -i))


# --------------------------------------------------------------------------------------------
def judge(spec: SweepSpec, records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The certificate of a finished sweep: claims, fractions inside, worst starts."""
    bounds = {Bounds.of(p.config) for p in spec.points}
    if len(bounds) != 1:
        raise ConfigError("a certificate judges one tuning; the spec's axes change the "
                          "controller's or observer's bounds", "axis")
    (bound,) = bounds
    rows = [{"status": r["status"], **r.get("metrics", {})} for r in records]
    claims = ic_claims(rows, bound)
    for c in claims:
        c["judged"] = c["id"].split(".", 1)[1] in JUDGED + EXACT
    n = len(rows)
    inside = {q: sum(bool((r.get(q) or {}).get("pass")) for r in rows)
              for q in ("e1", "s_ec", "force_error")}
    theorem = {q: [((r.get("theorem") or {}).get(q) or {}).get("pass") for r in rows]
               for q in ("e1", "s_ec", "force_error")}
    cascade = {q: {"inside": sum(v is True for v in vals),
                   "outside": sum(v is False for v in vals),
                   "not_judged": sum(v is None for v in vals)} for q, vals in theorem.items()}
    worst = {}
    for q in ("e1", "s_ec"):
        i = worst_index(rows, q)
        if i is not None:
            rec = records[i]
            worst[q] = {"index": rec["index"], "run_id": rec["run_id"], "values": rec["values"],
                        "status": rec["status"], "error": rec["error"],
                        "settling_s": (rec.get("metrics", {}).get(q) or {}).get("settling_s"),
                        "bound_s": (rec.get("metrics", {}).get(q) or {}).get("bound_s")}
    return {"schema": "arbitrary-time/certificate", "schema_version": 1,
            "name": spec.name, "spec": spec.source, "robot": spec.base.robot,
            "starts": n, "horizon_s": spec.base.duration,
            "bounds": dataclasses.asdict(bound),
            "status_counts": {s: sum(r["status"] == s for r in rows)
                              for s in ("completed", "diverged", "failed")},
            "inside": inside, "fraction_inside": {q: (v / n if n else None)
                                                  for q, v in inside.items()},
            "cascade": cascade,
            "claims": claims, "worst": worst,
            "passed": bool(n) and all(c["pass"] for c in claims
                                      if c["judged"] and c["id"].split(".", 1)[1] in JUDGED),
            "passed_exact_start": bool(n) and all(
                c["pass"] for c in claims if c["judged"] and c["id"].split(".", 1)[1] in EXACT)}


def attach_causes(spec: SweepSpec, certificate: dict[str, Any],
                  records: Sequence[Mapping[str, Any]]) -> None:
    """For each failing judged claim, re-run its worst (or first ``CAUSE_STARTS`` failing)
    starts with every ablation of :mod:`arbitrary_time.causes` and store ``claim["cause"]``.
    """
    from ..causes import diagnosis, second_phase_needed
    from ..paper.ablations import claim_judge, claim_quantity

    by_index = {p.index: p for p in spec.points}
    cache: dict[tuple[int, str], Any] = {}
    for claim in certificate["claims"]:
        if claim["pass"] is not False or not claim["judged"]:
            continue
        picks = [claim["worst_sample"]] if claim["kind"] == "aggregate" else \
            claim.get("failing_samples", [])[:CAUSE_STARTS]
        picks = [i for i in picks if i is not None]
        if not picks:
            continue
        judge = claim_judge(claim)
        outcomes: dict[str, Any] = {}
        for phase in (1, 2):
            if phase == 2 and not second_phase_needed(outcomes, ()):
                break
            for ablation_name, results in _ablated(by_index, records, picks,
                                                   claim_quantity(claim), cache,
                                                   phase).items():
                outcomes[ablation_name] = judge(results)
        claim["cause"] = {**diagnosis(outcomes),
                          "runs": [records[i]["run_id"] for i in picks]}


def _ablated(by_index, records, picks, quantity, cache,
             phase: int) -> dict[str, dict[str, Any]]:
    """{ablation: {start name: result}} for the picked starts (simulated once each)."""
    from ..causes import ablated_configs
    from ..exceptions import SimulationDiverged
    from ..paper.experiments import sweep_job_name
    from ..simulation import simulate

    out: dict[str, dict[str, Any]] = {}
    for i in picks:
        config = by_index[records[i]["index"]].config
        for ablation, changed in ablated_configs(config, quantity, phase):
            key = (i, ablation.name)
            if key not in cache:
                try:
                    cache[key] = simulate(changed)
                except SimulationDiverged as exc:
                    cache[key] = exc.result
            out.setdefault(ablation.name, {})[sweep_job_name(i)] = cache[key]
    return out


def save_worst(spec: SweepSpec, certificate: dict[str, Any], out: Path) -> None:
    """Re-run each worst start with every signal recorded into ``out/worst/<quantity>/``.

    A start that is the worst of both quantities is re-run once.
    """
    from ..simulation import simulate

    by_index = {p.index: p for p in spec.points}
    done: dict[int, str] = {}
    for q, w in certificate["worst"].items():
        if w["index"] in done:  # the same start is the worst of both
            w["replay"] = done[w["index"]]
            continue
        config = by_index[w["index"]].config.replace(record_every=0)
        folder = out / "worst" / q
        try:
            result = simulate(config)
        except SimulationDiverged as exc:
            result = exc.result
        except Exception as exc:  # the failure is recorded in the certificate
            w["replay"] = None
            w["replay_error"] = f"{type(exc).__name__}: {exc}"
            continue
        result.save(folder, extra={"config.toml": to_toml(config).encode()})
        w["replay"] = done[w["index"]] = str(folder)


def run_certificate(spec: SweepSpec, out: Path, executor, *, progress: bool = True,
                    retry_failed: bool = False) -> dict[str, Any]:
    """Run (or resume) the certificate's sweep, judge it and write its files into ``out``.

    Writes ``certificate.json``, ``certificate.md``, ``certificate.png``, the sweep's
    ``summary.csv`` and ``runs/``, and ``worst/``. Returns the certificate.
    """
    with output_lock(out):
        return _certify_locked(spec, out, executor, progress, retry_failed)


def _certify_locked(spec: SweepSpec, out: Path, executor, progress: bool,
                    retry_failed: bool) -> dict[str, Any]:
    report = run_sweep(spec, out, executor, progress=progress, retry_failed=retry_failed)
    certificate = judge(spec, report.records)
    certificate["wall_time_s"] = round(report.wall_time_s, 1)
    certificate["executor"] = report.executor
    certificate["executed"], certificate["stored_earlier"] = report.executed, report.skipped
    save_worst(spec, certificate, out)
    attach_causes(spec, certificate, report.records)
    certificate["figure"] = _save(certificate_figure(certificate, report.records),
                                  out / "certificate.png").name
    text = json.dumps(certificate, indent=2, sort_keys=True, allow_nan=False) + "\n"
    atomic_write(out / "certificate.json", text)
    atomic_write(out / "certificate.md", format_certificate(certificate) + "\n")
    return certificate


# --------------------------------------------------------------------------------------------
def _verdict(claim: Mapping[str, Any]) -> str:
    return "PASS" if claim["pass"] else "FAIL"


def format_certificate(cert: Mapping[str, Any]) -> str:
    """The certificate as a few lines of text (also ``certificate.md``)."""
    n = cert["starts"]
    counts = cert["status_counts"]
    lines = [f"certificate {cert['name']}: {cert['robot']}, {n} starts, horizon "
             f"{cert['horizon_s']:g} s ({counts['completed']} completed, {counts['diverged']} "
             f"diverged, {counts['failed']} failed)", ""]
    claims = {c["id"].split(".", 1)[1]: c for c in cert["claims"]}
    lines.append("from t = 0 (assumes an exact estimate from the start):")
    for q, label in (("e1", "e1"), ("s_ec", "s_ec")):
        agg = claims.get(f"{q}_max.exact_start")
        if agg is None:
            continue
        worst = "not settled in every start" if agg["measured_s"] is None \
            else f"{agg['measured_s']:.3f} s"
        lines.append(f"- {label}: worst settling time {worst} against {agg['bound_name']} = "
                     f"{agg['bound_s']:g} s: {_verdict(agg)}")
        each = claims.get(f"{q}_each.exact_start")
        frac = cert["fraction_inside"][q]
        bound_text = "its Lemma-1 bound" if q == "s_ec" else agg["bound_name"]
        if each is not None:
            lines.append(f"  inside {bound_text}: {each['passed_samples']} of {n} starts "
                         f"({100 * frac:.1f} %): {_verdict(each)}")
        elif frac is not None:
            lines.append(f"  inside {bound_text}: {cert['inside'][q]} of {n} "
                         f"({100 * frac:.1f} %)")
    force = claims.get("force_error_each")
    if force is not None:
        lines.append(f"- force error (reported, not judged): {force['passed_samples']} of {n} "
                     f"starts within T_α + T_o2 (Theorem 1), {force['not_judged']} not judged")
    lines += ["", "under the theorem's cascade premise (counted from t0, the time the force "
              "estimate has entered its band; from t = 0 above assumes an exact estimate from "
              "the start):"]
    for q, label in (("e1", "e1"), ("s_ec", "s_ec")):
        agg, cascade = claims.get(f"{q}_max"), cert.get("cascade", {}).get(q)
        if agg is None or cascade is None:
            continue
        worst = "not settled in every start" if agg["measured_s"] is None \
            else f"{agg['measured_s']:.3f} s after t0"
        lines.append(f"- {label}: worst {worst} against {agg['bound_name']} = "
                     f"{agg['bound_s']:g} s: {_verdict(agg)}")
        lines.append(f"  inside its bound from t0: {cascade['inside']} of {n} starts, "
                     f"{cascade['outside']} outside, {cascade['not_judged']} not judged")
    for c in cert["claims"]:
        cause = c.get("cause")
        if cause:
            lines.append(f"- cause of {c['id']} FAIL: {cause['label']} (re-run: "
                         f"{', '.join(cause['runs'])})")
            lines += [f"  - {line}" for line in cause["lines"]]
    lines.append("")
    for q, w in cert["worst"].items():
        q0 = w["values"].get("q0")
        where = f" -> {w['replay']}" if w.get("replay") else ""
        settled = "not settled" if w["settling_s"] is None else f"{w['settling_s']:.3f} s"
        lines.append(f"- worst start for {q}: run {w['index']} ({w['run_id']}), "
                     f"{settled}, q0 = {_fmt(q0)}{where}")
    lines += ["", ("certificate HOLDS" if cert["passed"] else "certificate FAILS")
              + " under the cascade premise; from t = 0 (exact estimate assumed) it "
              + ("holds" if cert.get("passed_exact_start") else "fails")]
    return "\n".join(lines)


def _fmt(q0: Any) -> str:
    if isinstance(q0, list):
        return "[" + ", ".join(f"{x:.4f}" for x in q0) + "]"
    return str(q0)


def certificate_figure(cert: Mapping[str, Any], records: Sequence[Mapping[str, Any]]):
    """(a) e1's settling times against T_ec1 + T_ec2; (b) each start's s_ec settling time
    against its own Lemma-1 bound (a start passes below the diagonal).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    def column(q: str, field: str) -> np.ndarray:
        return np.array([math.nan if (r.get("metrics", {}).get(q) or {}).get(field) is None
                         else float(r["metrics"][q][field]) for r in records])

    def theorem_column(field: str) -> np.ndarray:
        vals = [((r.get("metrics", {}).get("theorem") or {}).get("s_ec") or {}).get(field)
                for r in records]
        return np.array([math.nan if v is None else float(v) for v in vals])

    n = cert["starts"]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    e1 = column("e1", "settling_s")
    t_ec = cert["bounds"]["t_ec"]
    finite = e1[np.isfinite(e1)]
    a.hist(finite, bins=min(60, max(10, int(np.sqrt(max(1, finite.size))))), color="tab:blue")
    a.axvline(t_ec, color="tab:red", lw=2, label=f"bound T_ec1 + T_ec2 = {t_ec:g} s")
    a.set_xlim(0, max(t_ec * 1.05, float(np.max(finite)) * 1.05 if finite.size else t_ec))
    a.set_xlabel("settling time of e1 into 1e-3 rad [s]")
    a.set_ylabel("starts")
    a.set_title(f"e1: worst {np.max(finite):.3f} s, {cert['inside']['e1']} / {n} inside"
                if finite.size else "e1: nothing settled")
    a.legend(loc="upper right")
    s, bound = column("s_ec", "settling_s"), column("s_ec", "bound_s")
    ok = np.isfinite(s) & np.isfinite(bound)
    inside = ok & (s <= bound)
    b.scatter(bound[inside], s[inside], s=8, color="tab:green",
              label="from t = 0: inside its bound")
    b.scatter(bound[ok & ~inside], s[ok & ~inside], s=18, color="tab:red", marker="x",
              label="from t = 0: outside its bound")
    t0 = theorem_column("t0_s")  # the first segment's; a verdict spans every segment
    c_bound, c_s = theorem_column("bound_s") - t0, theorem_column("after_t0_s")
    verdict = [((r.get("metrics", {}).get("theorem") or {}).get("s_ec") or {}).get("pass")
               for r in records]
    c_ok = np.isfinite(c_bound) & np.isfinite(c_s)
    c_in = c_ok & np.array([v is True for v in verdict], dtype=bool)
    b.scatter(c_bound[c_in], c_s[c_in], s=10, facecolors="none", edgecolors="tab:blue",
              label="from t0 (cascade): inside")
    c_out = c_ok & np.array([v is False for v in verdict], dtype=bool)
    b.scatter(c_bound[c_out], c_s[c_out], s=22, color="tab:purple",
              marker="+", label="from t0 (cascade): outside")
    lim = [0, cert["bounds"]["t_ec2"] * 1.05]
    b.plot(lim, lim, "k--", lw=1, label="settling = Lemma-1 bound")
    b.axhline(cert["bounds"]["t_ec2"], color="tab:red", lw=1, label="T_ec2 (any start)")
    b.set_xlabel("Lemma-1 bound T_ec2 (1 − exp(−‖s_ec(t_start)‖^ρ)) [s], t_start = 0 or t0")
    b.set_ylabel("settling time of s_ec into 1e-3, from t_start [s]")
    unsettled = int(np.sum(~np.isfinite(s)))
    cas = cert.get("cascade", {}).get("s_ec", {})
    b.set_title(f"s_ec inside its bound: {cert['inside']['s_ec']} / {n} from t = 0, "
                f"{cas.get('inside', 0)} / {n} from t0"
                + (f"; {unsettled} unsettled" if unsettled else ""), fontsize=9)
    b.legend(loc="lower right", fontsize=8)
    fig.suptitle(f"{cert['name']}: {n} random starts; cascade premise "
                 f"{'HOLDS' if cert['passed'] else 'FAILS'}, from t = 0 "
                 f"{'holds' if cert.get('passed_exact_start') else 'fails'}")
    return fig



def results_page(cert: Mapping[str, Any], out: Path) -> str:
    """A generated results page of a certificate: the command, provenance and both
    verdicts with their counts (written by ``atc-sim certify --results-page``).
    """
    import shlex
    import sys

    from ..provenance import describe_revision, provenance

    command = "atc-sim " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    return "\n".join([
        f"# Certificate `{cert['name']}`", "",
        "Generated by `atc-sim certify --results-page`; do not edit by hand.", "",
        f"- Command: `{command}`",
        f"- Spec: `{cert['spec']}`; {cert['starts']} starts, horizon {cert['horizon_s']:g} s.",
        f"- Code: {describe_revision(provenance())}.",
        f"- Wall time {cert['wall_time_s']:.1f} s on {cert['executor']} "
        f"({cert['executed']} runs now, {cert['stored_earlier']} stored earlier).",
        f"- Files: `{out}/certificate.json`, `certificate.md`, `{cert['figure']}`.", "",
        "Both verdicts: under the theorem's cascade premise (counted from t0, the time the "
        "force estimate has entered its band; docs/paper-notes.md §19) and from t = 0, "
        "which assumes an exact estimate from the start.", "",
        "```", format_certificate(cert), "```", ""])
