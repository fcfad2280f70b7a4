"""The study's outputs: ``study.csv``, ``study.json``, heat maps and a plain-words report.

Every file goes through the project's atomic writer, so a failed study leaves no half file.
"""

from __future__ import annotations

import csv
import io
import json
import math
import textwrap
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402

from ..exceptions import ResultIOError  # noqa: E402
from ..files import atomic_write  # noqa: E402
from .grid import AXES, PAIRS, VARIANTS, knob_text  # noqa: E402
from .measure import E1_TARGET, FORCE_RMS_BAND  # noqa: E402

COLUMNS = ("cell", "variant", "controller", "setting", "status", "diverged", "ended_at_s",
           "e1_settling_s", "e1_target_s", "e1_ok", "force_rms", "force_ok", "peak_torque",
           "alpha_max", "oracle", "horizon_limited", "holds")
DPI = 130
DEFAULT_VARIANT = "AT / backward_difference"
RMS_RANGE = (1e-4, 10.0)  # [N m] colour range of the heat maps
TITLE_WIDTH = 44  # characters per line of a panel's title (an axis label wraps, not overlaps)


def write_outputs(out: Path, rows: Sequence[Mapping[str, Any]],
                  meta: Mapping[str, Any]) -> dict[str, Any]:
    """Write csv, json, figures and report; returns their paths."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ResultIOError(f"cannot create the output folder: {exc.strerror}",
                            str(out)) from exc
    figures = {}
    for ctrl in sorted({r["controller"] for r in rows}):
        figures[f"axes_{ctrl}"] = axes_figure(rows, ctrl, out / f"study_{ctrl}.png")
    for a, b in PAIRS:
        path = pair_figure(rows, a, b, out / f"pair_{a}_{b}.png")
        if path is not None:
            figures[f"pair_{a}_{b}"] = path
    _write(out / "study.csv", to_csv(rows))
    _write(out / "study.json", json.dumps({"study": dict(meta), "cells": list(rows),
                                           "figures": {k: p.name for k, p in figures.items()}},
                                          indent=2, allow_nan=False) + "\n")
    _write(out / "report.md", report(rows, meta, figures))
    return {"csv": out / "study.csv", "json": out / "study.json", "report": out / "report.md",
            "figures": figures}


def _write(path: Path, text: str) -> None:
    atomic_write(path, text)


def to_csv(rows: Iterable[Mapping[str, Any]]) -> str:
    """One line per cell; ``setting`` as ``axis=value;...`` ('' for nominal; a categorical
    axis' value by its name).
    """
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(COLUMNS)
    for r in rows:
        cells = []
        for c in COLUMNS:
            v = r[c]
            if c == "setting":
                v = ";".join(f"{k}={knob_text(x)}" for k, x in v.items())
            cells.append("" if v is None else v)
        writer.writerow(cells)
    return buf.getvalue()


def from_csv(text: str) -> list[dict[str, Any]]:
    """The rows of :func:`to_csv` read back (numbers, booleans, None and the setting dict):
    enough to regenerate the report's sentences (:func:`claim_lines`) from the table alone.
    """
    def knob(axis: str, text: str) -> float | str:  # the grid's value (the CSV prints %g)
        if AXES[axis].categorical:
            return text
        x = float(text)
        near = [v for v in AXES[axis].full if math.isclose(v, x, rel_tol=1e-5)]
        return near[0] if near else x

    def value(column: str, cell: str) -> Any:
        if column == "setting":
            return {} if cell == "" else \
                {k: knob(k, v) for k, v in (kv.split("=") for kv in cell.split(";"))}
        if cell == "":
            return None
        if cell in ("True", "False"):
            return cell == "True"
        if column in ("cell", "variant", "controller", "status"):
            return cell
        return float(cell)

    reader = csv.DictReader(io.StringIO(text))
    return [{c: value(c, row[c]) for c in COLUMNS} for row in reader]


# --- selection ---------------------------------------------------------------------------------
def _row(rows, variant: str, ctrl: str, setting: Mapping[str, Any]) -> Mapping[str, Any] | None:
    want = {k: v for k, v in setting.items() if v != AXES[k].nominal}
    for r in rows:
        if r["variant"] == variant and r["controller"] == ctrl and r["setting"] == want:
            return r
    return None


def _variants(rows, ctrl: str) -> list[str]:
    present = {r["variant"] for r in rows if r["controller"] == ctrl}
    return [v.label for v in VARIANTS if v.label in present]


def _axis_values(rows, axis: str) -> list[Any]:
    """The axis' values present in the rows (nominal included), in grid order."""
    ax = AXES[axis]
    seen = {ax.nominal} | {r["setting"][axis] for r in rows
                           if set(r["setting"]) == {axis}}
    return [v for v in ax.full if v in seen]


def _fmt(v: float | str) -> str:
    return knob_text(v)


# --- figures -----------------------------------------------------------------------------------
def _heat(ax, grid_rows: list[list[Mapping[str, Any] | None]], xlabels, ylabels, title) -> Any:
    data = np.full((len(grid_rows), len(xlabels)), np.nan)
    for i, line in enumerate(grid_rows):
        for j, r in enumerate(line):
            if r is not None and r["force_rms"] is not None:
                data[i, j] = min(max(r["force_rms"], RMS_RANGE[0]), RMS_RANGE[1])
    cmap = plt.get_cmap("viridis").with_extremes(bad="0.15")
    im = ax.imshow(np.ma.masked_invalid(data), cmap=cmap, norm=LogNorm(*RMS_RANGE),
                   aspect="auto")
    for i, line in enumerate(grid_rows):
        for j, r in enumerate(line):
            if r is None:
                continue
            if r["status"] == "refused":
                text = "refused"
            elif r["diverged"]:
                text = f"div\n{r['ended_at_s']:.2g} s"
            elif r["e1_settling_s"] is None:
                text = "e1 —"
            else:
                text = f"{r['e1_settling_s']:.2f} s"
            ax.text(j, i, ("✓ " if r["holds"] else "✗ ") + text, ha="center", va="center",
                    fontsize=6.5, color="w" if (r["force_rms"] or 1.0) < 0.3 else "k")
    ax.set_xticks(range(len(xlabels)), xlabels, fontsize=7, rotation=30)
    ax.set_yticks(range(len(ylabels)), ylabels, fontsize=7)
    ax.set_title(textwrap.fill(title, TITLE_WIDTH), fontsize=8)
    return im


def axes_figure(rows, ctrl: str, path: Path) -> Path:
    """One heat map per axis: observer variants × axis values; colour = force RMS after T_o2,
    text = ✓/✗ and e1 settling time (or 'div' and when).
    """
    axes = [a for a in AXES if len(_axis_values(rows, a)) > 1]
    variants = _variants(rows, ctrl)
    ncol = min(4, max(1, len(axes)))
    nrow = max(1, math.ceil(len(axes) / ncol))
    fig, grid = plt.subplots(nrow, ncol, figsize=(3.6 * ncol + 1.5, 0.4 * len(variants) * nrow
                                                   + 2.0 * nrow), squeeze=False)
    fig.subplots_adjust(hspace=0.55, wspace=0.08)
    im = None
    for k, name in enumerate(axes):
        ax = grid[k // ncol][k % ncol]
        values = _axis_values(rows, name)
        lines = [[_row(rows, v, ctrl, {name: x}) for x in values] for v in variants]
        im = _heat(ax, lines, [_fmt(x) for x in values],
                   variants if k % ncol == 0 else [""] * len(variants), AXES[name].label)
    for k in range(len(axes), nrow * ncol):
        grid[k // ncol][k % ncol].axis("off")
    if im is not None:
        fig.colorbar(im, ax=grid, shrink=0.8, label="force-estimate RMS error after T_o2 [N m]")
    fig.suptitle(f"Robustness study, controller {ctrl}: ✓ = e1 settles within "
                 f"{E1_TARGET:g} s and force RMS < {FORCE_RMS_BAND:g} N m; text = e1 settling "
                 f"time; dark = diverged or refused", fontsize=9)
    return _save(fig, path)


def pair_figure(rows, a: str, b: str, path: Path) -> Path | None:
    """2-D heat maps of two axes varied together, one panel per observer variant."""
    ctrl = "arbitrary_time"
    pair_rows = [r for r in rows if set(r["setting"]) == {a, b}]
    if not pair_rows:
        return None
    va = [v for v in AXES[a].full if any(r["setting"].get(a) == v for r in pair_rows)
          or v == AXES[a].nominal]
    vb = [v for v in AXES[b].full if any(r["setting"].get(b) == v for r in pair_rows)
          or v == AXES[b].nominal]
    variants = [v for v in _variants(rows, ctrl) if any(r["variant"] == v for r in pair_rows)]
    fig, axs = plt.subplots(1, len(variants), figsize=(3.4 * len(variants) + 1.2, 0.45 * len(va)
                                                        + 1.8), squeeze=False)
    im = None
    for k, var in enumerate(variants):
        lines = [[_row(rows, var, ctrl, {a: x, b: y}) for y in vb] for x in va]
        im = _heat(axs[0][k], lines, [_fmt(y) for y in vb],
                   [_fmt(x) for x in va] if k == 0 else [""] * len(va), var)
        axs[0][k].set_xlabel(AXES[b].label, fontsize=7)
    axs[0][0].set_ylabel(AXES[a].label, fontsize=7)
    if im is not None:
        fig.colorbar(im, ax=axs, shrink=0.9, label="force RMS after T_o2 [N m]")
    fig.suptitle(f"{AXES[a].label} × {AXES[b].label} (controller {ctrl})", fontsize=9)
    return _save(fig, path)


def _save(fig, path: Path) -> Path:
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
    finally:
        plt.close(fig)
    atomic_write(path, buf.getvalue())
    return path


# --- report ------------------------------------------------------------------------------------
def _verdict(r: Mapping[str, Any] | None) -> str:
    if r is None:
        return ""
    if r["status"] == "refused":
        return "✗ refused before the first step"
    if r["diverged"]:
        return f"✗ diverged at {r['ended_at_s']:.2f} s"
    e1 = "e1 not settled" if r["e1_settling_s"] is None else f"e1 {r['e1_settling_s']:.2f} s"
    rms = "—" if r["force_rms"] is None else f"{r['force_rms']:.2g} N m"
    limited = " (horizon-limited)" if r.get("horizon_limited") else ""
    return f"{'✓' if r['holds'] else '✗'} {e1}, RMS {rms}{limited}"


def _why(r: Mapping[str, Any]) -> str:
    if r["status"] == "refused":
        return ("the run is refused before the first step (the sensor's noise is beyond what "
                "the observer's explicit Φ2 step takes)")
    if r["diverged"]:
        return f"diverges at {r['ended_at_s']:.2f} s"
    parts = []
    if not r["e1_ok"]:
        parts.append("e1 does not settle by the end" if r["e1_settling_s"] is None else
                     f"e1 settles only at {r['e1_settling_s']:.2f} s (> {E1_TARGET:g} s)")
    if not r["force_ok"]:
        parts.append("the run ends before T_o2" if r["force_rms"] is None else
                     f"the force estimate is off by {r['force_rms']:.2g} N m RMS")
    return " and ".join(parts)


def _holds_range(rows, variant: str, ctrl: str, axis: str) -> str:
    values = _axis_values(rows, axis)
    found = [(v, _row(rows, variant, ctrl, {axis: v})) for v in values]
    cells = [(v, r) for v, r in found if r is not None]
    if not cells:
        return ""
    good = [v for v, r in cells if r["holds"]]
    bad = [(v, r) for v, r in cells if not r["holds"]]
    limited = " (horizon-limited: the run is shorter than three times the bound)" \
        if any(r.get("horizon_limited") for _, r in cells) else ""
    if not bad:
        return f"holds at every value tried ({', '.join(_fmt(v) for v in values)}){limited}"
    first = bad[0]
    held = f"holds at {', '.join(_fmt(v) for v in good)}" if good else "holds nowhere"
    return f"{held}; breaks at {_fmt(first[0])}: {_why(first[1])}{limited}"


def report(rows, meta: Mapping[str, Any], figures: Mapping[str, Path]) -> str:
    """The study in plain words, then every cell's numbers. Every sentence about where the
    method holds comes from :func:`claim_lines`, which reads only the CSV's columns.
    """
    gain = meta.get("matched_momentum_gain")
    matched = "" if gain is None else (
        f" `momentum / matched T_o2` is the classical observer with its gain matched to the "
        f"arbitrary-time observer's designed T_o2: its error decays as E0 e^(−Kt), so it "
        f"enters the force band ε by T_o2 from the same start when K = ln(E0/ε)/T_o2 = "
        f"{gain:.3g} 1/s (E0 = ‖τ_ext(0)‖ of the nominal run); `momentum` keeps K = 50 1/s, "
        f"the paper comparison's.")
    lines = [f"# Robustness study: {meta['robot']}", "",
             f"{meta['cells']} cells of {meta['duration_s']:g} s each "
             f"({'quick grid' if meta['quick'] else 'full grid'}; {meta['wall_time_s']} s wall "
             f"time on {meta['workers']} workers). "
             f"Command: `{meta['command'] or 'atc-sim study'}`.",
             "",
             f"A cell **holds** when the run completes, e1 settles below 1e-3 rad within "
             f"{E1_TARGET:g} s (the paper's bound T_ec1 + T_ec2, used as the target for the "
             f"computed-torque baseline too) and the RMS of the true force-estimate error "
             f"‖τ̂_ext − τ_ext‖ after T_o2 = 1 s stays below {FORCE_RMS_BAND:g} N m (20 ms after "
             f"each contact switch left out). Everything else is a FAIL. A cell shorter than "
             f"three times the e1 bound is marked *horizon-limited*: a settling seen by its end "
             f"may not last. Mass error and payload "
             f"change the simulated arm only (the controller keeps the nominal model); friction "
             f"is a torque the model does not know, so the observer reports it as external "
             f"force, which counts as an estimation error here. The encoder axis quantizes q "
             f"and differences it for q̇ (sensor velocity = difference), as a drive without "
             f"a tachometer does.{_named_axes(rows)}{matched}", ""]
    lines += claim_lines(rows)
    ctrls = sorted({r["controller"] for r in rows})
    axes = [a for a in AXES if len(_axis_values(rows, a)) > 1]
    lines += ["## Every cell", ""]
    for ctrl in ctrls:
        for axis in axes:
            values = _axis_values(rows, axis)
            lines.append(f"### {AXES[axis].label}, controller {ctrl}")
            lines.append("")
            lines.append("| observer | " + " | ".join(_fmt(v) for v in values) + " |")
            lines.append("|---|" + "---|" * len(values))
            for var in _variants(rows, ctrl):
                cells = [_verdict(_row(rows, var, ctrl, {axis: v})) for v in values]
                lines.append(f"| {var} | " + " | ".join(cells) + " |")
            lines.append("")
    pairs = [r for r in rows if len(r["setting"]) > 1]
    if pairs:
        lines += ["### Pairs (controller arbitrary_time)", "", "| observer | setting | verdict |",
                  "|---|---|---|"]
        for r in pairs:
            setting = ", ".join(f"{k} = {_fmt(v)}" for k, v in r["setting"].items())
            lines.append(f"| {r['variant']} | {setting} | {_verdict(r)} |")
        lines.append("")
    lines += ["## Figures", ""] + [f"- `{p.name}`" for p in figures.values()] + [""]
    lines += ["The oracle source reads the true external torque: it is an ablation that shows "
              "what a perfect differentiator would give, never an option for a real arm.", ""]
    return "\n".join(lines)


def _named_axes(rows) -> str:
    """What the categorical axes present in the rows change (nothing when none is)."""
    from ..sensors import SensorParams

    present = {a for r in rows for a in r["setting"]}
    sensor = SensorParams.from_mapping({})
    text = {
        "preset": " The preset axis runs a drive preset (`[sensor] preset`: its control "
                  "period, 20-bit encoder, differenced velocity, torque quantum and the "
                  "discretization options of the observer and controller); each observer "
                  "variant keeps its own ṗ source.",
        "velocity": " The velocity axis quantizes q with a 20-bit encoder and estimates q̇ "
                    "with that chain at the control rate (the sensor's default filter "
                    f"parameters: low-pass {sensor.velocity_cutoff:g} Hz, Levant L = "
                    f"{sensor.levant_bound:g} rad/s³, Kalman σa = {sensor.kalman_accel:g} "
                    "rad/s²); `exact` is the true q, q̇.",
        "engine": " The engine axis steps the plant in MuJoCo (compiled from the same URDF) "
                  "instead of Pinocchio's ABA; the blocks keep the Pinocchio model.",
    }
    return "".join(v for k, v in text.items() if k in present)


def claim_lines(rows) -> list[str]:
    """The report's summary, its "where it holds and breaks" sentences and its
    recommendations, from the cells' table columns alone (see :func:`from_csv`).
    """
    lines: list[str] = []
    ctrls = sorted({r["controller"] for r in rows})
    lines += ["## Summary", "", "| observer | controller | cells that hold |", "|---|---|---|"]
    for ctrl in ctrls:
        for var in _variants(rows, ctrl):
            mine = [r for r in rows if r["variant"] == var and r["controller"] == ctrl]
            limited = sum(bool(r.get("horizon_limited")) for r in mine)
            note = f" ({limited} horizon-limited)" if limited else ""
            lines.append(f"| {var} | {ctrl} | {sum(r['holds'] for r in mine)} / {len(mine)}"
                         f"{note} |")
    lines += ["", "## Where the method holds and where it breaks", ""]
    axes = [a for a in AXES if len(_axis_values(rows, a)) > 1]
    for ctrl in ctrls:
        lines.append(f"Controller **{ctrl}**:")
        lines.append("")
        for axis in axes:
            lines.append(f"- *{AXES[axis].label}*:")
            for var in _variants(rows, ctrl):
                text = _holds_range(rows, var, ctrl, axis)
                if text:
                    lines.append(f"  - {var}: {text}.")
        lines.append("")
    return lines + _recommendations(rows)


def _recommendations(rows) -> list[str]:
    """Which ṗ source at which noise level, which control rate: read off the cells."""
    ctrl = "arbitrary_time"
    lines = ["## Choosing an observer, a ṗ source and a control rate", ""]
    real = [v for v in _variants(rows, ctrl) if "oracle" not in v]
    for axis in ("noise_dq", "noise_q", "encoder", "delay", "velocity", "preset", "engine"):
        values = _axis_values(rows, axis)
        if len(values) < 2:
            continue
        parts = []
        for v in values:
            cand = [(r["force_rms"], var) for var in real
                    if (r := _row(rows, var, ctrl, {axis: v})) is not None and r["holds"]]
            parts.append(f"{_fmt(v)}: {min(cand)[1]} ({min(cand)[0]:.2g} N m)" if cand
                         else f"{_fmt(v)}: no observer holds")
        lines.append(f"- {AXES[axis].label} — best holding observer: " + "; ".join(parts) + ".")
    values = _axis_values(rows, "control_period")
    if len(values) > 1:
        parts = []
        for var in real:
            ok = [v for v in values if (r := _row(rows, var, ctrl, {"control_period": v}))
                  is not None and r["holds"]]
            parts.append(f"{var} at {', '.join(_fmt(v) for v in ok)} s" if ok
                         else f"{var} at none")
        lines.append("- control periods h that hold: " + "; ".join(parts) + ".")
    lines.append("")
    return lines
