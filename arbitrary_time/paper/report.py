"""Write a reproduction's ``metrics.json`` and render ``report.md`` from it.

The report holds no number of its own: every value comes from the metrics dict, so its
PASS/FAIL lines always agree with ``metrics.json``. Each claim is one table row of the form
``| `<id>` | ... | PASS |``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterable, Mapping

from ..files import atomic_write
from ..metrics import BANDS
from ..provenance import describe_revision

VERDICT = {True: "PASS", False: "FAIL", None: "n/a"}
TYPE_LABEL = {"theorem": "theorem claims (under their premises)",
              "figure": "the paper's figure statements", "task": "task requirements"}


def write_metrics(metrics: Mapping[str, Any], path: Path) -> Path:
    """Write ``metrics`` as indented JSON (NaN and infinity refused)."""
    atomic_write(path, json.dumps(metrics, indent=2, allow_nan=False) + "\n")
    return path


def write_report(metrics: Mapping[str, Any], path: Path) -> Path:
    """Render the Markdown report of ``metrics`` into ``path``."""
    sections = (_header, _conventions, _claims, _failures, _parameters, _runs, _sweep,
                _robots, _contact, _scalar, _figures)
    text = "\n".join(line for section in sections for line in section(metrics))
    atomic_write(path, text + "\n")
    return path


# --------------------------------------------------------------------------------------------
def _s(x: float | None) -> str:
    return "never" if x is None else f"{x:.3f} s"


def _g(x: float | None, unit: str = "") -> str:
    if x is None:
        return "—"
    return f"{x:.3g} {unit}".rstrip()


def _table(header: Iterable[str], rows: Iterable[Iterable[Any]]) -> list[str]:
    header = list(header)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return lines + [""]


def _tally(claims: list[Mapping[str, Any]]) -> str:
    passed = sum(c["pass"] is True for c in claims)
    failed = sum(c["pass"] is False for c in claims)
    skipped = len(claims) - passed - failed
    return f"{passed} of {len(claims)} pass, {failed} fail" + \
        (f", {skipped} not applicable" if skipped else "")


def _header(m: Mapping[str, Any]) -> list[str]:
    claims = m["claims"]
    kinds = {k: [c for c in claims if c.get("claim_type", "theorem") == k]
             for k in ("theorem", "figure", "task")}
    tally = "; ".join(f"{TYPE_LABEL[k]}: {_tally(v)}" for k, v in kinds.items() if v)
    obs = m["default_observer"]
    versions = ", ".join(f"{k} {v}" for k, v in m["versions"].items())
    robot = m["parameters"]["robot"]
    return [
        "# Reproduction of Yang, Hua & Li, \"A Novel Interaction Controller Design for Robotic "
        "Manipulators With Arbitrary Convergence Time\" (IEEE TCAS-II 2022)",
        "",
        f"- Mode: **{m['mode']}**; wall time {m['wall_time_s']:.1f} s with {m['workers']} "
        f"worker process(es) on {m['cpu_count']} CPU(s).",
        f"- Code: {describe_revision(m.get('provenance'))}; {versions}.",
        f"- Robot of Figs. 2-5: `{robot['name']}`, {robot['description']} "
        f"(URDF sha256 `{robot['urdf_sha256'][:12]}…`, g = {robot['gravity']} m/s²).",
        f"- Default force observer: `{obs['observer']}` with ṗ source "
        f"`{obs['rate_source']}`; oracle: **{'yes' if obs['oracle'] else 'no'}** "
        "(the oracle appears only as the labelled ablation run `oracle`).",
        "",
        f"**Overall: {VERDICT[m['passed']]}: {tally}.**",
        "",
        "Every FAIL carries its measured cause (section *Failed claims*): the failing runs "
        "again with one ablation each"
        + (f" ({m['ablations']['runs']} runs, {m['ablations']['wall_time_s']:.1f} s)"
           if m.get("ablations") else "") + ".",
        "",
    ]


def _conventions(m: Mapping[str, Any]) -> list[str]:
    c = m["conventions"]
    bands = ", ".join(f"{k}: {v['band']:g} {v['unit']}" for k, v in m["bands"].items())
    return [
        "## How claims are measured",
        "",
        f"- Settling time: the {c['settling_time']}. Norms are Euclidean over the joints.",
        f"- Bands: {bands}.",
        f"- Force error: the {c['force_error']}. The numbers from t = 0 shown beside a force "
        f"claim leave out {c['switch_window_s']:g} s after each contact switch (a joint "
        "spring engaging or releasing, the end effector touching or leaving the plane); the "
        "settling time with nothing left out is shown too, with the largest error inside "
        "those windows. The verdict is the theorem's, per segment.",
        "- Three kinds of verdict, labelled apart in every table: *theorem* claims (Theorem 1 "
        "and Lemma 1, judged under their own premises), the paper's *figure* statements, and "
        "*task* requirements (what a task asks, e.g. the force estimate back within 20 ms of a "
        "touch; not a promise of the theorem).",
        "- Theorem claims under their premises (paper-notes §14). The run is cut at its contact "
        "switches into segments. In each, the force estimate must be in its band by "
        "T_α + T_o2 after the segment's start and stay there (T_α: the adaptive gain's "
        "growth time to ‖τ̇_ext‖, derived from Eqs. (10)-(13), at most π/(2√γ_o)); s_ec by "
        "t0 + T_ec2 (1 − exp(−‖s_ec(t0)‖^ρ_ec2)) and e1 by that + T_ec1, with t0 the time "
        "the estimate has entered its band in the segment (the cascade). A segment whose "
        "estimate never enters its band, or that ends before its bound, is not judged.",
        "- The same s_ec and e1 claims counted from t = 0 (ids ending `.exact_start`) "
        "assume an exact estimate from the start: the observer starts at τ̂_ext = 0. In "
        "closed loop ṡ_ec = −Φ_e2(s_ec) + M⁻¹(τ_ext − τ̂_ext) (paper-notes §9).",
        "- Other bounds: T_o1 + T_o2 (e_vir, from the observer's start), T_c (the s_ec of "
        "[13], from t = 0).",
        f"- Fig. 5(d): [13]'s ‖e1‖ at t = {c['ratio_time_s']:g} s must be at least "
        f"{c['ratio_factor']:g}× ours. Fig. 5(a): the scalar error band is "
        f"{c['scalar_band']:g}; Fig. 5(b)'s \"same control force\" is judged as peak ‖u‖∞ of "
        f"the two laws within ±{c.get('effort_tolerance', 0.1):.0%}. Fig. 2(d): the measured "
        f"drop of q1r's positive peak must lie within ±{c['flattening_tolerance']:.0%} of the "
        "quasi-static ke/(Kd + ke).",
        f"- Band sensitivity: every s_ec and force verdict is also given at the bands "
        f"{' and '.join(f'{b:g}' for b in c.get('sensitivity_bands', []))} (same bound, same "
        "switch windows), so that a verdict that hangs on its band is visible.",
        "- A run whose joints leave their URDF range has its claims marked not applicable.",
        "",
    ]


def _claim_cells(c: Mapping[str, Any]) -> tuple[str, str, str]:
    """(band, measured, bound) cells of one claim row."""
    kind = c["kind"]
    if kind == "settling":
        band = _g(c["band"], c["unit"])
        measured = _s(c["measured_s"])
        if c.get("first_entry_s") is not None:
            measured += f" (first entry {_s(c['first_entry_s'])})"
        if "measured_unmasked_s" in c:
            measured += (f"; nothing left out: {_s(c['measured_unmasked_s'])}, "
                         f"{c['switches']} switches, peak in windows "
                         f"{_g(c['peak_in_switch_windows'], c['unit'])}")
        if not c["pass"] and c.get("peak_after_bound") is not None:
            measured += f"; peak after bound {_g(c['peak_after_bound'], c['unit'])}"
        if not c["pass"] and c.get("force_error_while_outside") is not None:
            measured += (f"; force error meanwhile up to "
                         f"{_g(c['force_error_while_outside'], 'N m')}")
        if c.get("at_bands"):
            measured += "; at band " + ", ".join(
                f"{b['band']:g}: {_s(b['measured_s'])} {VERDICT[b['pass']]}"
                for b in c["at_bands"])
        if c.get("peak_abs_u") is not None:
            measured += f"; peak control effort ‖u‖∞ = {c['peak_abs_u']:.3g}"
        if c.get("segments"):
            measured += _segments_text(c)
        if c.get("not_applicable"):
            measured += (f"; NOT APPLICABLE ({c['not_applicable']}; measured verdict "
                         f"{VERDICT[c['measured_pass']]})")
        return band, measured, f"{_s(c['bound_s'])} ({c['bound_name']})"
    if kind == "recovery":
        times = ", ".join(recovery_ms(x) for x in c["recovery_s"]) or "no switch"
        return ("force band", f"back in band after {times} (switches at "
                f"{', '.join(f'{x:.3f}' for x in c['switch_times_s'])} s)",
                f"≤ {1e3 * c['requirement_s']:g} ms after each switch")
    if kind == "aggregate":
        unsettled = f", {c['unsettled']} never settle" if c["unsettled"] else ""
        return (_g(c["band"], c["unit"]), f"max {_s(c['measured_s'])} over {c['samples']} "
                f"samples (worst: #{c['worst_sample']}){unsettled}",
                f"{_s(c['bound_s'])} ({c['bound_name']})")
    if kind == "count":
        return "—", f"{c['passed_samples']} of {c['samples']}", "all samples"
    if kind == "ordering":
        chain = " < ".join(f"{_s(t)} (ρ = {label})"
                           for label, t in zip(c["labels"], c["measured_s"]))
        return "e1 band", chain, "strictly increasing in ρ"
    if kind == "ratio":
        return ("—", f"‖e1({c['time_s']:g} s)‖: ours {_g(c['ours'], c['unit'])}, [13] "
                f"{_g(c['other'], c['unit'])} (× {_g(c['ratio'])})", f"≥ × {c['factor']:g}")
    if kind == "faster":
        return (_g(c["band"], c["unit"]), f"ours {_s(c['ours_s'])}, [13] {_s(c['other_s'])}",
                "ours earlier")
    if kind == "effort":
        return ("—", f"peak ‖u‖∞: ours {c['ours']:.3g}, [13] {c['other']:.3g} "
                f"(differ by {c['spread']:.0%})", f"within ±{c['tolerance']:.0%}")
    if kind == "tolerance":
        return ("—", f"{c['detail']} = {_g(c['measured'], c['unit'])}",
                f"≤ {_g(c['allowed'], c['unit'])}")
    if kind == "flattening":
        return ("—", f"peak lowered by {c['measured']:.2%}",
                f"{c['predicted']:.2%} ± {c['tolerance']:.0%}")
    raise ValueError(f"unknown claim kind {kind!r}")


def _segments_text(c: Mapping[str, Any]) -> str:
    """The claim's segments between contact switches, in one cell."""
    parts = []
    for seg in c["segments"]:
        head = f"[{seg['start_s']:.3f}, {seg['end_s']:.3f}] s"
        if seg.get("t0_s") is not None:
            head += f", t0 {seg['t0_s']:.3f} s, ‖s_ec(t0)‖ {_g(seg.get('s_ec_at_t0'))}"
        if seg.get("gain_allowance_s") is not None:
            head += (f", ‖τ̇_ext‖ ≤ {_g(seg['tau_dot_bound'], 'N m/s')}, T_α "
                     f"{1e3 * seg['gain_allowance_s']:.0f} ms (gain above it "
                     f"{'never' if seg['gain_reached_s'] is None else _s(seg['gain_reached_s'])})")
        why = f" — not judged: {seg['why_not_judged']}" if seg.get("why_not_judged") else ""
        parts.append(f"{head}: {_s(seg['measured_s'])} against "
                     f"{_s(seg.get('bound_s'))} {VERDICT[seg['pass']]}{why}")
    return (f"; segments ({c['segments_passed']} of {c['segments_judged']} judged pass): "
            + "; ".join(parts))


def _claims(m: Mapping[str, Any]) -> list[str]:
    lines = ["## Claims", ""]
    sections: dict[str, list[Mapping[str, Any]]] = {}
    for c in m["claims"]:
        sections.setdefault(c["section"], []).append(c)
    for section, claims in sections.items():
        lines += [f"### {section}", ""]
        rows = [(f"`{c['id']}`", c.get("claim_type", "theorem"), c["text"],
                 c.get("premise", "—"), *_claim_cells(c), VERDICT[c["pass"]])
                for c in claims]
        lines += _table(("id", "type", "claim", "premise", "band", "measured", "bound",
                         "verdict"), rows)
    return lines


def _failures(m: Mapping[str, Any]) -> list[str]:
    failed = [c for c in m["claims"] if c["pass"] is False]
    skipped = [c for c in m["claims"] if c.get("not_applicable")]
    force_band = m["bands"]["force_error"]
    lines = ["## Failed claims and their measured causes", "",
             "Each failing claim's runs are repeated with one ablation each and judged again "
             "(`arbitrary_time.causes`): *sensor* (holds with ideal sensors), *model* (holds "
             "when the arm is the controller's model), *discretization* (holds with the "
             "implicit steps of Eqs. (8) and (10) or half the control period), *premise* "
             "(holds once the estimate is exact, τ̂_ext = τ_ext), *method* (fails under every "
             "ablation, its premise included).", ""] if failed else []
    for c in failed:
        band, measured, bound = _claim_cells(c)
        cause = c.get("cause") or {}
        lines.append(f"- `{c['id']}` ({c['section']}: {c['text']}): measured {measured}; "
                     f"bound {bound}.{_diagnosis(c, force_band)} **Cause: "
                     f"{cause.get('label', 'not measured')}**"
                     + (f" (re-run: {', '.join(cause['runs'])})" if cause.get("runs") else "")
                     + ".")
        lines += [f"  - {line}" for line in cause.get("lines", [])]
    if skipped:
        lines += ["", "## Claims not applicable", "",
                  "A claim whose premise cannot be checked (an unknown initial error, a run "
                  "whose joints leave their URDF range, no segment long enough to show its "
                  "bound) is not judged; what it measured is kept in the table and in "
                  "metrics.json.", ""]
        lines += [f"- `{c['id']}`: {c['not_applicable']} (measured verdict "
                  f"{VERDICT[c['measured_pass']]})." for c in skipped]
    return lines + ([""] if lines else [])


def _diagnosis(c: Mapping[str, Any], force_band: Mapping[str, Any]) -> str:
    """What the force estimate did while a failed e1 / s_ec claim was outside its band."""
    error = c.get("force_error_while_outside")
    if error is None:
        return ""
    limit = f"{force_band['band']:g} {force_band['unit']}"
    where = "inside" if error < force_band["band"] else "above"
    return (f" While it was outside its band after the bound, the force error reached at most "
            f"{_g(error, 'N m')}, {where} its {limit} band.")


def _parameters(m: Mapping[str, Any]) -> list[str]:
    rows = [(block, key, _value(value)) for block, params in m["parameters"].items()
            for key, value in params.items()]
    return ["## Parameters of the default run (Figs. 2-3)", ""] + \
        _table(("block", "parameter", "value"), rows)


def _value(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return f"`{v}`" if isinstance(v, str) else str(v)


def _runs(m: Mapping[str, Any]) -> list[str]:
    rows = []
    for r in m["runs"]:
        st = r["settling"]
        cells = [_s(st[q]["measured_s"]) if q in st else "—"
                 for q in ("e1", "s_ec", "force_error", "e_vir")]
        observer = r["observer"] + (f" ({r['rate_source']})" if r["rate_source"] else "")
        if r["oracle"]:
            observer += ", reads the true τ_ext"
        rows.append((f"`{r['run']}`", r["description"], observer, r["controller"], *cells,
                     _g(r["peak_torque"], "N m"),
                     _g(r["max_force_error_second_half"], "N m"), r["status"],
                     f"{r['wall_time_s']:.1f} s"))
    return ["## Runs on the 2-link arm (measured settling times)", "",
            "Settling times use the bands above; the force error leaves out the switch "
            "windows. The momentum observer has no finite-time bound; its values are for "
            "comparison only. `oracle` is an ablation and takes no part in the claims.", ""] + \
        _table(("run", "description", "observer (ṗ source)", "controller", "e1", "s_ec",
                "force error", "e_vir", "peak ‖τ‖∞", "max force error, 2nd half", "status",
                "wall"), rows)


def _sweep(m: Mapping[str, Any]) -> list[str]:
    s = m["sweep"]
    rows = [(r["index"], ", ".join(f"{x:+.3f}" for x in r["q0"]), f"{r['s_ec0_norm']:.3g}",
             _s(r["e1"]["measured_s"]), _s(r["s_ec"]["measured_s"]),
             _s(r["s_ec"]["bound_s"]), VERDICT[r["s_ec"]["pass"]],
             _g(r["s_ec"]["peak_after_bound"], "rad/s"),
             _g(r["s_ec"]["force_error_while_outside"], "N m"),
             _s(r["force_error"]["measured_s"]),
             _s((r.get("theorem", {}).get("s_ec") or {}).get("t0_s")),
             _s((r.get("theorem", {}).get("s_ec") or {}).get("bound_s")),
             VERDICT[(r.get("theorem", {}).get("s_ec") or {}).get("pass")],
             _g(r["peak_torque"], "N m"))
            for r in s["rows"]]
    ranges = ", ".join(f"[{lo:.4g}, {hi:.4g}]" for lo, hi in zip(s["q0_low"], s["q0_high"]))
    return ["## Initial-condition sweep", "",
            f"{s['samples']} configurations q(0) drawn uniformly within the joint ranges "
            f"{ranges} rad ({s['generator']}, seed {s['seed']}), q̇(0) = 0, horizon "
            f"{s['horizon_s']:g} s; everything else as in the default run. The claims are in "
            "the table *Initial-condition sweep* above.", "",
            "<details><summary>Every sample</summary>", ""] + \
        _table(("#", "q(0) [rad]", "‖s_ec(0)‖", "e1 settles", "s_ec settles",
                "s_ec bound from t = 0 (Lemma 1)", "s_ec verdict from t = 0",
                "peak ‖s_ec‖ after bound",
                "force error while s_ec outside", "force error settles",
                "t0 (estimate in band)", "s_ec bound from t0", "s_ec verdict from t0",
                "peak ‖τ‖∞"),
               rows) + ["</details>", ""]


def _robots(m: Mapping[str, Any]) -> list[str]:
    rows = []
    notes = []
    for r in m["robots"]:
        out = r["joints_out_of_range"]
        rows.append((f"`{r['run']}`", r["status"], f"{r['initial_offset_rad']:g} rad",
                     _g(r["peak_torque"], "N m"), _g(r["peak_tau_ext"], "N m"),
                     _g(r["initial_tau_ext_norm"], "N m"), _g(r["initial_contact_force"], "N"),
                     f"{_g(r['peak_force_error_after_T_o2'], 'N m')} "
                     f"({_g(r['relative_force_error_after_T_o2'])} of peak ‖τ_ext‖∞)",
                     f"{_g(r['max_q_minus_qd'], 'rad')} ({r['max_q_minus_qd_joint']})",
                     r["contact_switches"], len(out), f"{r['wall_time_s']:.1f} s"))
        if out:
            worst = max(out, key=out.get)
            notes.append(f"- `{r['run']}`: {len(out)} joint(s) left the URDF range (the "
                         f"simulation does not enforce joint limits); the worst, {worst}, by "
                         f"{out[worst]:.3g} rad.")
    return ["## Beyond the 2-link arm: panda and ur5", "",
            "Same observer and controller with their default (paper) parameters, reference "
            "`sinusoid` (defaults), q(0) = q_d(0) + initial offset on every joint, the "
            "paper's joint spring. The claims are in the tables headed by robot and "
            "environment above.", ""] + \
        _table(("run", "status", "initial offset", "peak ‖τ‖∞", "peak ‖τ_ext‖∞",
                "‖τ_ext(0)‖", "‖f_ext(0)‖", "max force error after T_o2",
                "max |q − q_d| (joint)", "contact switches", "joints out of range", "wall"),
               rows) + notes + ([""] if notes else [])


def recovery_ms(x: float | None) -> str:
    """A recovery time [s] in ms, or '> 0.4 s' when the error did not come back."""
    return "> 0.4 s" if x is None else f"{1e3 * x:.0f} ms"


def _within_bound(r: Mapping[str, Any]) -> str:
    """How the first recovery compares with the observer's designed settling time T_o2."""
    bound, first = r.get("force_error_bound_s"), r["force_error_recovery_s"][0]
    if bound is None or first is None:
        return ""
    return (f" (the observer's designed time T_o2 is {bound:g} s: the recovery is "
            f"{'inside' if first <= bound else 'outside'} it; README, *Interaction in task "
            f"space*, measures it for other T_o)")


def _restarted(a: Mapping[str, Any] | None) -> str:
    """The settling of s_ec and e1 counted from the touch instead (Lemma 1 restarted)."""
    if a is None:
        return ""

    def verdict(measured: float | None, bound: float) -> str:
        if measured is None:
            return "never back in its band: outside"
        return f"back in its band after {1e3 * measured:.0f} ms: " + \
            ("inside" if measured <= bound else "outside")

    return (f" Restarted at s_ec's peak after the touch ({_g(a['s_ec_peak'], 'rad/s')}, "
            f"{1e3 * a['s_ec_peak_after_touch_s']:.0f} ms after it), Lemma 1 bounds its return "
            f"by T_ec2 (1 − exp(−‖s_ec‖^ρ_ec2)) = {1e3 * a['s_ec_bound_from_peak_s']:.0f} ms; "
            f"it is {verdict(a['s_ec_back_after_peak_s'], a['s_ec_bound_from_peak_s'])} it. "
            f"e1, counted from the touch, is {verdict(a['e1_back_after_touch_s'], a['e1_bound_s'])}"
            f" T_ec1 + T_ec2 = {a['e1_bound_s']:g} s. (First entries: the slide and the lift-off "
            "disturb both again.)")


def observer_label(observer: Mapping[str, Any]) -> str:
    """The contact run's observer in a few words: its designed times and Eq. (8)'s step."""
    step = "implicit" if observer.get("implicit_injection") else "explicit"
    return f"T_o1 = {observer['T_o1']:g} s, T_o2 = {observer['T_o2']:g} s, {step} step of Eq. (8)"


def _touch_note(r: Mapping[str, Any], window_s: float) -> str:
    """What happens at the first touch of one contact run."""
    late_start = "" if (r["s_ec_peak_after_touch"] or 0.0) <= BANDS["s_ec"][0] else \
        (" The Lemma-1 bound, counted from t = 0 with s_ec(0) = 0, does not cover a "
         "disturbance that starts later.")
    return (f"- `{r['run']}` ({observer_label(r['observer'])}): at the touch "
            f"({r['switch_times_s'][0]:.3f} s) the force estimate lags the stiff contact until "
            f"the adaptive gain has grown (peak αo {_g(r['peak_alpha_o'])}); it is back in its "
            f"band after {recovery_ms(r['force_error_recovery_s'][0])} against a "
            f"{1e3 * window_s:g} ms task requirement{_within_bound(r)}. Through M⁻¹ the lag moves "
            f"s_ec by up to {_g(r['s_ec_peak_after_touch'], 'rad/s')} (∫M⁻¹(τ_ext − τ̂_ext)dt "
            f"alone: {_g(r['integral_minv_force_error'], 'rad/s')}).{late_start}"
            f"{_restarted(r.get('after_touch'))}")


def _contact(m: Mapping[str, Any]) -> list[str]:
    rows = []
    for r in m.get("contact", []):
        window = r["force_in_window_N"]
        force = "—" if window is None else \
            f"{window[0]:.4f} ({window[1]:.4f} … {window[2]:.4f})"
        recovery = ", ".join(recovery_ms(x) for x in r["force_error_recovery_s"])
        rows.append((f"`{r['run']}`", observer_label(r["observer"]), r["status"],
                     f"{1e3 * r['max_penetration_m']:.2f} mm",
                     f"{1e3 * r['max_reference_depth_m']:.2f} mm", force,
                     _g(r["max_wrench_error_N"], "N"), _g(r["max_wrench_error_in_windows_N"], "N"),
                     ", ".join(f"{x:.3f}" for x in r["switch_times_s"]), recovery,
                     f"{1e3 * r['max_tracking_error_m']:.3g} mm",
                     f"{1e3 * r['max_compliance_m']:.3g} mm", _g(r["peak_alpha_o"]),
                     _g(r["peak_torque"], "N m")))
    if not rows:
        return []
    notes = [_touch_note(r, m["conventions"]["force_recovery_requirement_s"])
             for r in m.get("contact", []) if r["switch_times_s"]]
    return ["## Contact tasks in task space: panda and ur5", "",
            "`press_slide_release` (see `arbitrary_time.scenarios`): start at rest 2 cm above a "
            "10 kN/m, 100 N s/m surface, approach at about 2 cm/s, press 10 N, slide 8 cm, "
            "lift off. The observer's and the controller's equations are the paper's; the "
            "task-space admittance shapes q_r from the in-loop wrench estimate "
            "F̂ = (Jᵀ)⁺ τ̂ext, and the reference is placed F*(1/K_d + 1/k_e) below the surface "
            "so that the admittance alone regulates the force. Each arm runs the task twice: "
            "with the observer designed for the task's requirement (the force estimate back in "
            "its band within 20 ms of each switch; the scenario's rule: T_o1 = T_o2 a quarter "
            "of it, the rest left to the adaptive gain's growth, and the implicit step of "
            "Eq. (8), docs/paper-notes.md §13-14) and, as `…_paper_observer`, with the "
            "paper's observer values. The claims are in the tables headed by robot and "
            "scenario above: the theorem's per segment between touch and lift-off, counted "
            "from the time the estimate is back in its band, and from t = 0 (which a touch "
            "after the bound is outside of).", ""] + notes + [""] + \
        _table(("run", "observer", "status", "max penetration", "deepest reference",
                "f_n while judged [N] mean (min … max)",
                "max ‖F̂ − f‖ outside switch windows (after T_o2)",
                "max ‖F̂ − f‖ inside windows", "contact switches [s]",
                "force error back in band after", "max ‖x − x_r‖", "max ‖x_r − x_d‖",
                "peak αo", "peak ‖τ‖∞"), rows) + [""]


def _scalar(m: Mapping[str, Any]) -> list[str]:
    p = m["scalar_test"]["parameters"]
    peaks = ", ".join(f"{k}: {v:.3g}" for k, v in m["scalar_test"]["peak_abs_u"].items())
    return ["## Scalar test of Fig. 5 (a, b)", "",
            f"ẋ = u tracking x_d = {p['xd_amplitude']:g} sin({p['xd_omega']:g} t) from "
            f"x(0) = {p['x0']:g} (|e(0)| = {p['e0']:g}, assumed), explicit Euler with h = "
            f"{p['h']:g} s; ours: T_c = {p['T_c']:g} s, ρ = {p['rho']:.4g}; [13]: "
            f"T_c = {p['T_c']:g} s, η = {p['eta']:g}. Peak |u|: {peaks}.", ""]


def _figures(m: Mapping[str, Any]) -> list[str]:
    lines = ["## Figures", ""]
    for name, file in m["figures"].items():
        lines += [f"### {name}", "", f"![{name}]({file})", ""]
    return lines
