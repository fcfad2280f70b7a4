"""``atc-sim study``: does the method hold on my arm when model, sensors and rate are real?

A grid of real-world errors (:mod:`.grid`: mass error, payload, friction, noise, encoder,
delay, control period; and by name: the drive preset, the velocity chain, the plant engine)
is run for every observer variant (the paper's observer with each ṗ
source, the classical momentum observer) and controller (the paper's, computed torque); each
cell is measured (:mod:`.measure`) and the study writes ``study.csv``, ``study.json``,
heat maps and a plain-words ``report.md`` (:mod:`.outputs`). The folder is one unit, like
the paper's: written into a hidden sibling and swapped in at the end
(:func:`~arbitrary_time.files.staged_directory`), locked while the study runs.

Execution: the runs go through :func:`arbitrary_time.paper.experiments.run_jobs`, which
schedules them on the executors of ``atc-sim sweep`` (a process pool with one worker per core
by default; one worker runs them in this process).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any, Callable

from ..config import SimulationConfig
from ..files import output_lock, staged_directory
from ..paper.experiments import Job, run_jobs
from ..sweep.executors import default_workers
from .grid import (
    AXES,
    CONTROLLERS,
    PAIRS,
    cell_config,
    cells,
    default_axes,
    matched_momentum_gain,
)
from .grid import base_config as nominal
from .measure import cell_metrics, refused_metrics

Progress = Callable[[str, float], None]
HORIZON_FACTOR = 3.0  # a verdict needs a horizon of this many times the longest bound
QUICK_DURATION = 9.0  # [s]: three times the 3 s e1 bound
FULL_DURATION = 9.0  # [s]


@dataclasses.dataclass(frozen=True)
class StudyOutputs:
    """Paths written by a study and whether every cell held."""

    csv: Path
    json: Path
    report: Path
    figures: dict[str, Path]
    failed: int
    total: int

    @property
    def passed(self) -> bool:
        """True when every cell held."""
        return self.failed == 0


def run_study(out_dir: Path, *, robot: str = "twolink", lock: tuple[str, ...] | None = None,
              quick: bool = False,
              duration: float | None = None, axes: tuple[str, ...] | None = None,
              workers: int | None = None, progress: Progress | None = None,
              command: str = "") -> StudyOutputs:
    """Run the grid and write its table, figures and report into ``out_dir``.

    Args:
        out_dir: output folder (created).
        robot: a registered robot or a URDF path (the paper's arm by default).
        lock: joints to freeze (None: the robot's own default).
        quick: the small grid (for CI: 4 observers, 1 controller, 2 values per axis).
        duration: simulated time per cell [s] (default 9 s, three times the e1 bound;
            a shorter one marks the cells horizon-limited).
        axes: only these axes (default :func:`grid.default_axes`: every axis of
            :data:`grid.AXES` in the full grid, the numeric ones in the quick grid; the
            ``engine`` axis is left out of the default when MuJoCo is not installed, and
            recorded as skipped).
        workers: worker processes (default: every core).
        progress: ``progress(label, fraction)`` while the runs go.
        command: the command line, recorded in the outputs.

    Raises:
        ConfigError: an unknown axis; ``engine`` named without MuJoCo installed (exit 3,
            with the install command).
        OutputLocked: another study is writing ``out_dir``.
        OutputError: ``out_dir`` holds files that are not a study's.
    """
    start = time.perf_counter()
    unknown = sorted(set(axes or ()) - set(AXES))
    if unknown:
        from ..exceptions import ConfigError

        raise ConfigError(f"unknown study axis {unknown}; choose from {', '.join(AXES)}",
                          "study --axes")
    axes, skipped = _runnable_axes(quick, axes)
    _check_robot(robot, lock, duration or (QUICK_DURATION if quick else FULL_DURATION))
    out_dir = Path(out_dir)
    with output_lock(out_dir), staged_directory(out_dir, study_files()) as stage:
        written, rows = _run_into(stage, robot, lock, quick, duration, axes, skipped,
                                  workers, progress, command, start)
    if progress is not None:
        progress("report", 1.0)
    failed = sum(not r["holds"] for r in rows)
    return StudyOutputs(out_dir / written["csv"].name, out_dir / written["json"].name,
                        out_dir / written["report"].name,
                        {k: out_dir / v.name for k, v in written["figures"].items()},
                        failed, len(rows))


def _runnable_axes(quick: bool, axes: tuple[str, ...] | None
                   ) -> tuple[tuple[str, ...], dict[str, str]]:
    """The axes to run and the default ones left out, with why (``engine`` without MuJoCo).

    Raises:
        ConfigError: ``engine`` named explicitly and MuJoCo is not installed.
    """
    from ..exceptions import ConfigError
    from ..mujoco_plant import import_mujoco

    names = tuple(axes) if axes else default_axes(quick)
    if "engine" not in names:
        return names, {}
    try:
        import_mujoco()
    except ConfigError as exc:
        if axes:
            raise
        return tuple(a for a in names if a != "engine"), {"engine": str(exc)}
    return names, {}


def _refusal(config: SimulationConfig) -> str:
    """The simulator's message when it refuses ``config`` before the first step ('' when it
    runs). Only the cells the sampling check can refuse are probed (the paper's observer
    with the raw ṗ difference on a velocity from the encoder, ``sampling_check``): their
    simulator is built, and stepped twice when it is not refused.
    """
    from ..exceptions import ConfigError
    from ..sampling_check import RAW_RATE_SOURCES
    from ..simulation import simulate

    rate = config.observer_params.get("rate_source", "backward_difference")
    if config.observer != "arbitrary_time" or rate not in RAW_RATE_SOURCES \
            or config.sensor_params.velocity == "measured":
        return ""
    try:
        simulate(config.replace(duration=2 * config.control_period, record_every=1))
    except ConfigError as exc:
        return str(exc)
    return ""


def _check_robot(robot: str, lock: tuple[str, ...] | None, horizon: float) -> None:
    """Load the study's robot and build its nominal configuration once, before any run, so
    a bad URDF or duration is refused as bad input instead of failing every cell.
    """
    from ..simulation import robot_from_config

    base = nominal(robot, horizon)
    robot_from_config(base if lock is None else base.replace(lock=tuple(lock)))


def study_files() -> frozenset[str]:
    """Every file name a study folder may hold (its table, report and figures)."""
    return frozenset({"study.csv", "study.json", "report.md",
                      *(f"study_{c}.png" for c in CONTROLLERS),
                      *(f"pair_{a}_{b}.png" for a, b in PAIRS)})


def _run_into(folder: Path, robot: str, lock: tuple[str, ...] | None, quick: bool,
              duration: float | None, axes: tuple[str, ...], skipped: dict[str, str],
              workers: int | None,
              progress: Progress | None, command: str,
              start: float) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Run the grid and write its outputs into ``folder``; returns (paths, rows)."""
    from .outputs import write_outputs  # matplotlib: only when a study runs

    horizon = duration or (QUICK_DURATION if quick else FULL_DURATION)
    base = nominal(robot, horizon)
    if lock is not None:
        base = base.replace(lock=tuple(lock))
    grid = cells(quick, axes)
    gain = matched_momentum_gain(base)
    configs = {c.name: cell_config(c, base, gain) for c in grid}
    refused = {name: why for name, cfg in configs.items() if (why := _refusal(cfg))}
    jobs = [Job(c.name, configs[c.name], ("t", "e1", "tau", "tau_ext", "tau_ext_hat",
                                          "alpha_o", "s_ec"))
            for c in grid if c.name not in refused]
    workers = workers or default_workers()
    outputs = run_jobs(jobs, workers=workers, progress=progress, done_weight=0.95)
    rows: list[dict[str, Any]] = []
    for c in grid:
        measured = refused_metrics(horizon, refused[c.name], HORIZON_FACTOR) \
            if c.name in refused else cell_metrics(outputs[c.name].result(), HORIZON_FACTOR)
        rows.append({"cell": c.name, "variant": c.variant, "controller": c.controller,
                     "setting": dict(c.setting), **measured})
    meta = {"robot": robot, "quick": quick, "duration_s": horizon, "axes": list(axes),
            **({"skipped_axes": skipped} if skipped else {}),
            "cells": len(rows), "workers": workers, "command": command,
            "matched_momentum_gain": gain, "horizon_factor": HORIZON_FACTOR,
            "wall_time_s": round(time.perf_counter() - start, 1),
            "nominal": base.to_dict()}
    return write_outputs(folder, rows, meta), rows


__all__ = ["StudyOutputs", "run_study"]
