"""``run_paper``: every run, figure and claim of the reproduction, into one output folder.

The folder is one unit (:func:`~arbitrary_time.files.staged_directory`): everything is written
into a hidden sibling and swapped in at the end, so an interrupted or failed reproduction
leaves the previous one whole; a second reproduction into the same folder is refused while
one runs (:func:`~arbitrary_time.files.output_lock`).
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path

from ..files import output_lock, staged_directory
from .ablations import attach_causes
from .analysis import build_metrics
from .experiments import Plan, Progress, all_jobs, run_jobs, sweep_initial_conditions
from .figures import figure_files, make_figures
from .report import overall, write_metrics, write_report
from .scalar import run_scalar_test

RUN_SHARE = 0.9  # progress fraction reported once every simulation is done


@dataclasses.dataclass(frozen=True)
class PaperOutputs:
    """Where a reproduction wrote its results.

    Attributes:
        report: ``report.md``.
        metrics: ``metrics.json``.
        figures: figure name -> image path (its data: the same name with ``.csv``).
        passed: every claim passed.
    """

    report: Path
    metrics: Path
    figures: dict[str, Path]
    passed: bool


def run_paper(out_dir: Path, *, quick: bool = False, progress: Progress | None = None,
              workers: int = 2, figure_format: str = "png") -> PaperOutputs:
    """Reproduce the paper's figures and check its claims.

    Args:
        out_dir: folder for the figures, ``report.md`` and ``metrics.json`` (created).
        quick: shortened horizons (3 s runs, a 5-sample sweep), for tests.
        progress: called as ``progress(label, fraction)`` as runs finish, fraction in [0, 1].
        workers: simulation worker processes (1 runs everything in this process).
        figure_format: ``png``, ``svg`` or ``pdf``; each figure's data is saved beside it
            as CSV.

    Returns:
        The paths written and whether every claim passed.

    Raises:
        ConfigError: the default run would use the oracle ṗ source.
        OutputLocked: another reproduction is writing ``out_dir``.
        OutputError: ``out_dir`` holds files that are not a reproduction's.
    """
    start = time.perf_counter()
    out_dir = Path(out_dir)
    with output_lock(out_dir), \
            staged_directory(out_dir, figure_files() | {"metrics.json", "report.md"}) as stage:
        plan = Plan.make(quick)
        q0s = sweep_initial_conditions(plan)
        outputs = run_jobs(all_jobs(plan, q0s), workers=workers, progress=progress,
                           done_weight=RUN_SHARE)
        scalar = run_scalar_test(plan.scalar_duration)
        metrics = build_metrics(plan, outputs, q0s, scalar)
        metrics["ablations"] = attach_causes(metrics["claims"], outputs, workers)
        metrics["passed"] = overall(metrics["claims"])
        figures = make_figures(outputs, scalar, metrics["sweep"], stage, figure_format)
        if progress is not None:
            progress("figures", (1.0 + RUN_SHARE) / 2)
        metrics.update({"figures": {name: path.name for name, path in figures.items()},
                        "workers": workers, "cpu_count": os.cpu_count(),
                        "wall_time_s": round(time.perf_counter() - start, 1)})
        write_metrics(metrics, stage / "metrics.json")
        write_report(metrics, stage / "report.md")
    if progress is not None:
        progress("report", 1.0)
    return PaperOutputs(out_dir / "report.md", out_dir / "metrics.json",
                        {name: out_dir / path.name for name, path in figures.items()},
                        bool(metrics["passed"]))
