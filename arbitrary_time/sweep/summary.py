"""A sweep's summary: one row per run (CSV, and Parquet when an engine is installed), figures.

Columns: ``index``, ``run_id``, the axis values (a vector key gets one column per element,
``q0[0]``, ``q0[1]``, ...), ``status`` and ``error``, then per measured error
``<e>_settling_s`` / ``<e>_bound_s`` / ``<e>_pass`` for e1, s_ec, the true force error and
e_vir (see :func:`arbitrary_time.sweep.runs.run_metrics`), ``peak_torque`` [N m],
``s_ec0_norm``, ``saturated_steps``, ``t_end`` [s] (the simulated time reached) and
``wall_time_s``. Empty cells: not
measured (a failed run, or an error that never settled).

Figures: ``settling.png``, the distribution of the settling times of e1 and s_ec against
their bounds; for a sweep whose axes are one or two grids, ``grid.png``, the e1 / s_ec
settling times against the axis values.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ..files import atomic_write
from .runs import QUANTITIES
from .spec import SweepSpec

FIXED_HEAD = ("index", "run_id")
METRIC_FIELDS = ("settling_s", "bound_s", "pass")
TAIL = ("peak_torque", "s_ec0_norm", "saturated_steps", "t_end", "wall_time_s")


def rows(spec: SweepSpec, records: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The summary table as a list of flat dicts (None for an empty cell)."""
    out = []
    for rec in records:
        row: dict[str, Any] = {"index": rec["index"], "run_id": rec["run_id"]}
        for key in spec.axis_keys:
            value = rec["values"].get(key)
            if isinstance(value, list):
                for i, x in enumerate(value):
                    row[f"{key}[{i}]"] = x
            else:
                row[key] = value
        row["status"] = rec["status"]
        row["error"] = rec["error"]
        m = rec.get("metrics", {})
        for q in QUANTITIES:
            for f in METRIC_FIELDS:
                row[f"{q}_{f}"] = m.get(q, {}).get(f)
        for q in ("force_error", "s_ec", "e1"):  # the theorem's verdict (premises.py)
            row[f"{q}_theorem_pass"] = (m.get("theorem") or {}).get(q, {}).get("pass")
        for f in TAIL[:-1]:
            row[f] = m.get(f)
        row["wall_time_s"] = rec.get("wall_time_s")
        out.append(row)
    return out


def columns(table: Sequence[Mapping[str, Any]]) -> list[str]:
    """Column names in first-seen order."""
    names: dict[str, None] = {}
    for row in table:
        names.update(dict.fromkeys(row))
    return list(names)


def csv_text(table: Sequence[Mapping[str, Any]]) -> str:
    """The table as CSV text (floats in shortest round-trip form, booleans as true/false)."""
    buffer = io.StringIO()
    names = columns(table)
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(names)
    for row in table:
        writer.writerow([_cell(row.get(n)) for n in names])
    return buffer.getvalue()


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def write_summary(spec: SweepSpec, records: Sequence[Mapping[str, Any]],
                  out: Path) -> dict[str, Path]:
    """Write ``summary.csv``, ``summary.parquet`` (if possible) and the figures into ``out``."""
    table = rows(spec, records)
    written = {"csv": atomic_write(out / "summary.csv", csv_text(table))}
    parquet = write_parquet(table, out / "summary.parquet")
    if parquet is not None:
        written["parquet"] = parquet
    written.update(figures(spec, table, out))
    return written


def write_parquet(table: Sequence[Mapping[str, Any]], path: Path) -> Path | None:
    """The table as Parquet with pyarrow (or pandas + fastparquet); None without an engine."""
    names = columns(table)
    data = {n: [row.get(n) for row in table] for n in names}
    buffer = io.BytesIO()
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq

        pq.write_table(pa.table({n: _arrow_column(pa, v) for n, v in data.items()}), buffer)
    except ImportError:
        try:
            import fastparquet  # noqa: F401
            import pandas as pd
        except ImportError:
            return None
        pd.DataFrame(data).to_parquet(buffer, engine="fastparquet")
    return atomic_write(path, buffer.getvalue())


def _arrow_column(pa: Any, values: list[Any]) -> Any:
    """One Arrow column; a column of mixed kinds (e.g. an axis over names and numbers) is
    written as the CSV's text cells instead of failing the summary.
    """
    try:
        return pa.array(values)
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        return pa.array([None if v is None else _cell(v) for v in values], type=pa.string())


# --------------------------------------------------------------------------------------------
def _values(table: Sequence[Mapping[str, Any]], name: str) -> np.ndarray:
    return np.array([math.nan if row.get(name) is None else float(row[name]) for row in table])


def figures(spec: SweepSpec, table: Sequence[Mapping[str, Any]], out: Path) -> dict[str, Path]:
    """Draw the figures that the table supports; returns name -> PNG path."""
    import matplotlib

    matplotlib.use("Agg")
    written = {}
    if any(row.get("e1_settling_s") is not None or row.get("s_ec_settling_s") is not None
           for row in table):
        written["settling"] = _save(settling_figure(table), out / "settling.png")
    grids = [a for a in spec.axes if a.is_grid]
    if table and 1 <= len(spec.axes) <= 2 and len(grids) == len(spec.axes):
        written["grid"] = _save(grid_figure(spec, table), out / "grid.png")
    return written


def settling_figure(table: Sequence[Mapping[str, Any]]):
    """Histograms of the settling times of e1 and s_ec with their bounds.

    When the bound differs between runs (s_ec's Lemma-1 bound depends on ‖s_ec(0)‖, and an
    axis may change T_ec1), the panel shows measured / bound instead, with the limit at 1.
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    for ax, q, label in zip(axes, ("e1", "s_ec"), ("e1", "s_ec")):
        measured, bound = _values(table, f"{q}_settling_s"), _values(table, f"{q}_bound_s")
        ok = np.isfinite(measured) & np.isfinite(bound)
        unsettled = int(np.sum(~np.isfinite(measured)))
        finite_bounds = bound[np.isfinite(bound)]
        if not ok.any():
            ax.set_axis_off()
            ax.set_title(f"{label}: nothing settled ({unsettled} runs)")
            continue
        same = finite_bounds.size and np.ptp(finite_bounds) <= 1e-12 * abs(finite_bounds[0])
        x = measured[ok] if same else measured[ok] / bound[ok]
        limit = finite_bounds[0] if same else 1.0
        inside = int(np.sum(measured[ok] <= bound[ok]))
        ax.hist(x, bins=min(50, max(10, int(np.sqrt(x.size)))), color="tab:blue", alpha=0.8)
        ax.axvline(limit, color="tab:red", lw=2,
                   label=f"bound {limit:.3g} s" if same else "bound (ratio 1)")
        ax.set_xlabel(f"settling time of {label} [s]" if same
                      else f"settling time / its bound, {label}")
        ax.set_ylabel("runs")
        ax.set_title(f"{label}: {inside} of {len(table)} inside, worst "
                     f"{np.max(x):.3g}{' s' if same else ''}"
                     + (f", {unsettled} unsettled" if unsettled else ""))
        ax.legend(loc="upper left")
    return fig


def grid_figure(spec: SweepSpec, table: Sequence[Mapping[str, Any]]):
    """1-D grid: e1 / s_ec settling time vs the axis; 2-D grid: a heat map of e1's."""
    import matplotlib.pyplot as plt

    if len(spec.axes) == 1:
        key = spec.axes[0].keys[0]
        x = _values(table, key)
        order = np.argsort(x)
        fig, ax = plt.subplots(figsize=(6, 3.8), constrained_layout=True)
        for q, color in (("e1", "tab:blue"), ("s_ec", "tab:green")):
            ax.plot(x[order], _values(table, f"{q}_settling_s")[order], "o-", color=color,
                    label=f"{q} settling")
            ax.plot(x[order], _values(table, f"{q}_bound_s")[order], "--", color=color,
                    label=f"{q} bound")
        ax.set_xlabel(key)
        ax.set_ylabel("time [s]")
        ax.legend()
        return fig
    (ka,), (kb,) = spec.axes[0].keys, spec.axes[1].keys
    xa = sorted({float(p[0]) for p in spec.axes[0].points})
    xb = sorted({float(p[0]) for p in spec.axes[1].points})
    grid = np.full((len(xa), len(xb)), np.nan)
    for row in table:
        value = row.get("e1_settling_s")
        if value is not None:
            grid[xa.index(float(row[ka])), xb.index(float(row[kb]))] = value
    fig, ax = plt.subplots(figsize=(6, 4.5), constrained_layout=True)
    image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(xb)), [f"{v:.3g}" for v in xb])
    ax.set_yticks(range(len(xa)), [f"{v:.3g}" for v in xa])
    ax.set_xlabel(kb)
    ax.set_ylabel(ka)
    for i in range(len(xa)):
        for j in range(len(xb)):
            text = "—" if np.isnan(grid[i, j]) else f"{grid[i, j]:.2f}"
            ax.text(j, i, text, ha="center", va="center", color="w", fontsize=8)
    fig.colorbar(image, ax=ax, label="settling time of e1 [s] (— : not settled)")
    return fig


def _save(fig, path: Path) -> Path:
    """Render ``fig`` as PNG and write it in one rename."""
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    try:
        fig.savefig(buffer, dpi=110, format="png")
    finally:
        plt.close(fig)
    return atomic_write(path, buffer.getvalue())
