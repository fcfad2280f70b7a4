"""The ``atc-sim study`` subcommand: its flags and what it prints."""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path

from ..exceptions import EXIT_OK, ClaimsFailed

DEFAULT_DIR = "atc-study"


def add_parser(sub, formatter, add_robot_args) -> None:
    """Register ``study`` on the CLI's subparsers."""
    from .grid import AXES

    p = sub.add_parser("study", formatter_class=formatter,
                       help="robustness study: model error, sensors, delay, control rate, "
                            "drive presets, velocity chains, plant engine",
                       description="Run a grid of real-world errors (plant mass error, "
                                   "payload, friction, noise, encoder, delay, control period; "
                                   "by name: drive preset, velocity chain, plant engine) "
                                   "for every observer and ṗ source and two controllers; "
                                   "write study.csv, study.json, heat maps and report.md.")
    add_robot_args(p)
    p.add_argument("--out", default=DEFAULT_DIR, metavar="DIR", help="output folder")
    p.add_argument("--quick", action="store_true",
                   help="small grid for CI (4 observers, 1 controller, 2 values per axis; "
                        "the numeric axes only unless --axes names preset, velocity or "
                        "engine)")
    p.add_argument("--duration", type=float, default=None,
                   help="simulated time per cell [s] (default 9: three times the e1 bound)")
    p.add_argument("--axes", nargs="+", choices=tuple(AXES), metavar="AXIS",
                   help=f"only these axes ({', '.join(AXES)}; default: all in the full "
                        "grid, all but preset, velocity, engine with --quick)")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes (default: every core)")
    p.add_argument("--check", action="store_true",
                   help="exit 7 when a cell fails (default: report it and exit 0)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--debug", action="store_true", help="show tracebacks on errors")


def run(args: argparse.Namespace) -> int:
    """``atc-sim study``: run the grid, print where the outputs went and the verdict."""
    from ..progress import ProgressBar
    from . import run_study

    robot = args.robot or (os.path.abspath(Path(args.urdf).expanduser()) if args.urdf
                           else "twolink")
    command = "atc-sim " + " ".join(shlex.quote(a) for a in sys.argv[1:]) \
        if sys.argv[1:2] == ["study"] else "atc-sim study"
    with ProgressBar("study", 100, enabled=not args.quiet, unit="%") as bar:

        def progress(label: str, fraction: float) -> None:
            bar.describe(f"study: {label}")
            bar(round(100 * fraction, 1))

        out = run_study(Path(args.out), robot=robot, lock=getattr(args, "lock", None),
                        quick=args.quick, duration=args.duration,
                        axes=tuple(args.axes) if args.axes else None, workers=args.workers,
                        progress=progress, command=command)
    if not args.quiet:
        for path in (out.report, out.csv, out.json, *out.figures.values()):
            print(f"wrote {path}")
    print(f"{out.total - out.failed} of {out.total} cells hold"
          + ("" if out.passed else f"; {out.failed} FAIL (see {out.report})"))
    if args.check and not out.passed:
        raise ClaimsFailed(f"{out.failed} of {out.total} study cells failed", str(out.report))
    return EXIT_OK
