"""``atc-sim sweep``: the command line of the sweep engine (registered by ``cli.py``)."""

from __future__ import annotations

import argparse
import contextlib
import time
from pathlib import Path
from typing import Any

from ..exceptions import EXIT_OK

CALIBRATION_S = 0.2  # [s] simulated by the --dry-run calibration run (after a warm-up run)


def add_executor_args(p: argparse.ArgumentParser) -> None:
    """--workers, --dask, --retry-failed, --quiet (shared by sweep and certify)."""
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes (default: every core; 1 = this process)")
    p.add_argument("--dask", metavar="ADDRESS",
                   help="run on a Dask distributed scheduler (tcp://host:8786), or 'local' "
                        "for a LocalCluster on 127.0.0.1 of --workers processes")
    p.add_argument("--retry-failed", action="store_true",
                   help="also redo stored runs that diverged or failed")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    p.add_argument("--allow-functions", action="store_true",
                   help="let the spec import and run the Python functions it names "
                        "(function = 'module:name'); without it such a spec is refused. The "
                        "working folder is not searched: use PYTHONPATH")


def add_sweep_parser(sub: Any, formatter: type) -> None:
    """The ``sweep`` subcommand."""
    p = sub.add_parser("sweep", formatter_class=formatter,
                       help="many runs over axes of the configuration, resumable",
                       description="Run every point of a sweep spec (a base configuration "
                                   "plus axes) into DIR/runs/<id>/, then write "
                                   "DIR/summary.csv and figures. Re-running resumes.")
    p.add_argument("spec", metavar="SPEC.toml", help="the sweep spec")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--dry-run", action="store_true",
                   help="print the number of runs and an estimated time, run nothing")
    add_executor_args(p)


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run (or, with --dry-run, estimate) a sweep."""
    from .executors import make_executor
    from .runner import run_sweep
    from .spec import load_spec

    spec = load_spec(args.spec, progress=not args.quiet)
    if args.dry_run:
        print(dry_run_text(spec, Path(args.out), args.workers, args.dask))
        return EXIT_OK
    warm_up(spec, quiet=args.quiet)
    with make_executor(args.workers, args.dask) as executor:
        report = run_sweep(spec, Path(args.out), executor, retry_failed=args.retry_failed,
                           progress=not args.quiet)
    print(f"{len(report.records)} runs in {report.out}/runs ({report.skipped} already done, "
          f"{report.executed} run now on {report.executor}, {report.failed} diverged or "
          f"failed) in {report.wall_time_s:.1f} s")
    print(f"summary: {report.out / 'summary.csv'}")
    return EXIT_OK


def dry_run_text(spec, out: Path, workers: int | None, dask: str | None) -> str:
    """How many runs, how many are stored already, and the estimated time on the executor."""
    from .executors import default_workers
    from .runner import pending, tasks_for

    tasks = tasks_for(spec)
    todo, done = pending(tasks, out / "runs")
    n_workers = workers or default_workers()
    costs = step_costs(spec)
    to_run = {t.index for t in todo}
    seconds = sum(steps(p.config) * costs[p.config.robot] for p in spec.points
                  if p.index in to_run)
    lines = [f"{len(tasks)} runs ({len(done)} already stored in {out}, {len(todo)} to run)"]
    for robot, cost in costs.items():
        lines.append(f"  {robot}: {cost * 1e6:.1f} µs per control step (measured on a "
                     f"{CALIBRATION_S:g} s calibration run)")
    where = "the Dask cluster's workers" if dask else f"{n_workers} worker(s)"
    lines.append(f"estimated {seconds:.0f} s of one core, about {seconds / n_workers:.0f} s "
                 f"on {where}" + (" (assuming --workers of them)" if dask else ""))
    return "\n".join(lines)


def warm_up(spec, quiet: bool = False) -> None:
    """Compile the kernels once here when numba's cache is empty (with the notice).

    Forked workers then inherit them instead of each compiling its own.
    """
    from ..exceptions import SimulationError
    from ..progress import compile_notice, kernels_cached
    from ..simulation import simulate

    if spec.points and not kernels_cached():
        compile_notice(enabled=not quiet)
        config = spec.points[0].config
        with contextlib.suppress(SimulationError):
            simulate(config.replace(duration=config.control_period * 10))


def steps(config) -> int:
    """Control steps of a run."""
    return max(1, int(round(config.duration / config.control_period)))


def step_costs(spec) -> dict[str, float]:
    """Wall time per control step [s] of each robot of the sweep, from a short run of its
    first point (after a warm-up run that loads compiled code).
    """
    from ..exceptions import SimulationError
    from ..simulation import simulate

    costs: dict[str, float] = {}
    for p in spec.points:
        robot = p.config.robot
        if robot in costs:
            continue
        short = p.config.replace(duration=min(CALIBRATION_S, p.config.duration))
        with contextlib.suppress(SimulationError):  # loads the compiled code
            simulate(short.replace(duration=short.control_period * 10))
        start = time.perf_counter()
        with contextlib.suppress(SimulationError):  # diverging early: its cost until then
            simulate(short)
        costs[robot] = (time.perf_counter() - start) / steps(short)
    return costs


def add_certify_parser(sub: Any, formatter: type) -> None:
    """The ``certify`` subcommand."""
    p = sub.add_parser("certify", formatter_class=formatter,
                       help="settling-time certificate over many random starts",
                       description="Run the shipped certificate sweep of a robot (2-link arm: "
                                   "1000 random starts, Panda: 100) or your own spec, judge "
                                   "the worst settling times of e1 and s_ec against their "
                                   "bounds like 'atc-sim paper', save the worst starts for "
                                   "replay. Re-running resumes.")
    p.add_argument("--robot", default="twolink", choices=("twolink", "panda"),
                   help="which shipped certificate spec to run")
    p.add_argument("--spec", metavar="SPEC.toml",
                   help="your own certificate spec instead (one sample axis over q0)")
    p.add_argument("--samples", type=int, metavar="N",
                   help="run only the first N starts of the spec (a reduced certificate)")
    p.add_argument("--out", metavar="DIR", help="output folder (default atc-certify/<robot>)")
    p.add_argument("--check", action="store_true",
                   help="exit with code 7 when the certificate fails")
    p.add_argument("--results-page", metavar="FILE.md",
                   help="also write the verdicts as a results page (docs/results/...) with "
                        "the command and the code's provenance")
    add_executor_args(p)


def cmd_certify(args: argparse.Namespace) -> int:
    """Run, judge and report a certificate."""
    from ..exceptions import ClaimsFailed
    from .certify import certificate_spec, format_certificate, run_certificate, shipped_spec
    from .executors import make_executor

    path = Path(args.spec) if args.spec else shipped_spec(args.robot)
    spec = certificate_spec(path, args.samples, progress=not args.quiet)
    out = Path(args.out) if args.out else Path("atc-certify") / (
        Path(args.spec).stem if args.spec else args.robot)
    warm_up(spec, quiet=args.quiet)
    with make_executor(args.workers, args.dask) as executor:
        cert = run_certificate(spec, out, executor, progress=not args.quiet,
                               retry_failed=args.retry_failed)
    print(format_certificate(cert))
    print(f"{cert['executed']} runs now, {cert['stored_earlier']} stored earlier, on "
          f"{cert['executor']}: {cert['wall_time_s']:.1f} s")
    print(f"certificate: {out / 'certificate.json'}, figure: {out / cert['figure']}")
    if args.results_page:
        from ..files import atomic_write
        from .certify import results_page

        atomic_write(Path(args.results_page), results_page(cert, out))
        print(f"results page: {args.results_page}")
    if args.check and not cert["passed"]:
        raise ClaimsFailed("the certificate FAILS (see certificate.md)", str(out))
    return EXIT_OK
