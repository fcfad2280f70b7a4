"""``atc-sim export DIR --csv``: a saved run as CSV, for spreadsheets, pandas, MATLAB, R.

Two files are written next to each other (atomically, so an earlier export stays intact on
failure):

``result.csv``
    one header row of column names (``t``, ``q.<joint>``, ``tau_ext_hat.<joint>``,
    ``f_ext.x`` ...), then one row per recorded sample, every value written with 17
    significant digits (read back bit for bit).
``result.units.csv``
    one row per column: column, signal, unit, description.
"""

from __future__ import annotations

import argparse
import csv
import io
from pathlib import Path

import numpy as np

from .exceptions import EXIT_OK, ResultIOError
from .files import atomic_write
from .results import SimulationResult

DATA_FILE = "result.csv"
UNITS_FILE = "result.units.csv"


def csv_text(result: SimulationResult) -> tuple[str, str]:
    """(data CSV, units CSV) of a result's time series."""
    names, data = result.table()
    out = io.StringIO()
    out.write(",".join(names) + "\n")
    np.savetxt(out, data, delimiter=",", fmt="%.17g")
    units = io.StringIO()
    writer = csv.writer(units, lineterminator="\n")
    writer.writerow(["column", "signal", "unit", "description"])
    signals = result.signals
    for column, (signal, unit) in result.columns().items():
        writer.writerow([column, signal, unit, signals.get(signal, {}).get("description", "")])
    return out.getvalue(), units.getvalue()


def export_csv(result: SimulationResult, out_dir: Path) -> tuple[Path, Path]:
    """Write ``result.csv`` and ``result.units.csv`` into ``out_dir``; return their paths."""
    data, units = csv_text(result)
    paths = (Path(out_dir) / DATA_FILE, Path(out_dir) / UNITS_FILE)
    try:
        paths[0].parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ResultIOError(f"cannot create the folder: {exc.strerror or exc}",
                            str(paths[0].parent)) from exc
    atomic_write(paths[0], data)
    atomic_write(paths[1], units)
    return paths


def add_parser(sub: argparse._SubParsersAction, formatter: type[argparse.HelpFormatter]) -> None:
    """Register ``atc-sim export``."""
    p = sub.add_parser("export", formatter_class=formatter, help="a saved run as CSV",
                       description="Write a saved run's signals as result.csv (one column per "
                                   "joint and signal) and result.units.csv (units).")
    p.add_argument("directory", metavar="DIR", help="a run's output folder")
    p.add_argument("--csv", action="store_true", required=True,
                   help="write CSV (the one format so far)")
    p.add_argument("--out", metavar="DIR", help="where to write (default: DIR itself)")
    p.add_argument("--debug", action="store_true", help="show tracebacks on errors")


def run(args: argparse.Namespace) -> int:
    """``atc-sim export``: load, verify and write."""
    result = SimulationResult.load(args.directory)
    data, units = export_csv(result, Path(args.out or args.directory))
    print(f"wrote {data} ({result.n_samples} rows) and {units}")
    return EXIT_OK
