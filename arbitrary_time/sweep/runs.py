"""One run of a sweep: its id, the work function every executor calls, and its stored form.

A run is stored as one folder ``runs/<id>/`` holding the result (``result.npz`` and
``metadata.json``) and ``outcome.json`` (status, error, metrics, axis values), published as
one unit by :meth:`~arbitrary_time.results.SimulationResult.save` (the toolkit's atomic
folder writer, :func:`~arbitrary_time.files.publish_directory`), so ``runs/<id>/`` is either
complete or absent and what a killed writer leaves behind is cleaned up by the next publish
of that run. A stored run counts as done only if ``outcome.json`` matches the configuration
and the result loads with a valid checksum; a completed or diverged run needs its result, and
that result's metadata holds the SHA-256 of ``outcome.json`` (``sweep_outcome_sha256``), so
metrics edited in ``outcome.json`` make the run count as not done (it is redone). A failed
run has no result and no metrics.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..config import SimulationConfig
from ..exceptions import (
    ArbitraryTimeError,
    CorruptResultError,
    SimulationDiverged,
    SimulationInterrupted,
)
from ..files import output_lock, publish_directory, read_bytes_bounded
from ..results import RUN_FILES, SimulationResult

ID_LENGTH = 16  # hex digits of the SHA-256 kept in a run id
ID_SALT = "arbitrary-time/sweep-run/1"
OUTCOME_FILE = "outcome.json"
OUTCOME_DIGEST = "sweep_outcome_sha256"  # result metadata: SHA-256 of outcome.json's bytes
MAX_OUTCOME_BYTES = 2**22
OUTCOME_SCHEMA = "arbitrary-time/sweep-outcome"
STATUSES = ("completed", "diverged", "failed")
QUANTITIES = ("e1", "s_ec", "force_error", "e_vir")

_MODELS: dict[str, Any] = {}  # per-process cache of loaded robots (a worker's many runs)


def canonical_json(config: SimulationConfig) -> str:
    """The configuration as compact JSON with sorted keys (floats in shortest repr)."""
    return json.dumps(config.to_dict(), sort_keys=True, separators=(",", ":"),
                      allow_nan=False)


def run_id(config: SimulationConfig) -> str:
    """Stable id of a run: the first 16 hex digits of SHA-256 over its canonical JSON."""
    digest = hashlib.sha256(f"{ID_SALT}\n{canonical_json(config)}".encode()).hexdigest()
    return digest[:ID_LENGTH]


@dataclasses.dataclass(frozen=True)
class RunTask:
    """What a worker needs to do one run (plain data, cheap to send to another process).

    Attributes:
        run_id: the id (from the configuration).
        index: position of the run in its sweep.
        values: the axis values of this run.
        config: the configuration as :meth:`SimulationConfig.to_dict`.
        keep: arrays to send back; () sends every recorded array.
        allow_functions: the configuration may import the function it names (the sweep's
            ``--allow-functions``, carried to workers in other processes).
    """

    run_id: str
    index: int
    values: Mapping[str, Any]
    config: Mapping[str, Any]
    keep: tuple[str, ...] = ()
    allow_functions: bool = False


@dataclasses.dataclass(frozen=True)
class RunOutcome:
    """A finished run: how it ended, its metrics and (unless it failed) its arrays.

    Attributes:
        status: ``completed``, ``diverged`` (a partial result) or ``failed`` (no result).
        error: the error message ("" when completed).
        metrics: settling times against bounds, peak torque, ... (see :func:`run_metrics`).
        arrays, metadata, result_status: the result to store (None when failed).
        wall_time_s: time the run took in its worker [s].
    """

    task: RunTask
    status: str
    error: str
    metrics: Mapping[str, Any]
    arrays: Mapping[str, np.ndarray] | None
    metadata: Mapping[str, Any] | None
    result_status: str | None
    wall_time_s: float

    def result(self) -> SimulationResult | None:
        """The stored part of the run as a :class:`SimulationResult` (None when failed)."""
        if self.arrays is None:
            return None
        return SimulationResult(dict(self.arrays), dict(self.metadata or {}),
                                status=self.result_status or "completed")

    def record(self) -> dict[str, Any]:
        """The JSON document stored as ``outcome.json``."""
        return {"schema": OUTCOME_SCHEMA, "schema_version": 1, "run_id": self.task.run_id,
                "index": self.task.index, "values": _plain(self.task.values),
                "config": dict(self.task.config), "status": self.status,
                "error": self.error, "metrics": _plain(self.metrics),
                "has_result": self.arrays is not None,
                "wall_time_s": round(self.wall_time_s, 4)}


def execute_run(task: RunTask, progress: Any = None) -> RunOutcome:
    """Simulate one run and measure it: the only work function of every executor.

    ``progress`` is handed to :func:`~arbitrary_time.simulation.simulate`.

    A diverged run returns its partial result with status ``diverged``; any other error of
    the toolkit (or a bug) returns status ``failed`` with the message, so a bad run never
    ends the sweep. An interrupt is not an outcome and propagates.
    """
    from ..simulation import simulate
    from ..user_functions import allow_imports

    start = time.perf_counter()
    result, error, status = None, "", "completed"
    try:
        config = SimulationConfig.from_mapping(task.config)
        with allow_imports(task.allow_functions):
            result = simulate(config, model=_model(config), progress=progress)
    except SimulationDiverged as exc:
        result, error, status = exc.result, str(exc), "diverged"
    except SimulationInterrupted:
        raise
    except ArbitraryTimeError as exc:
        error, status = f"{type(exc).__name__}: {exc}", "failed"
    except Exception as exc:  # a bug in one run is recorded, not the end of the sweep
        error, status = f"internal error {type(exc).__name__}: {exc}", "failed"
    measured: dict[str, Any] = {}
    arrays = metadata = None
    if result is not None:
        measured = run_metrics(result)
        keys = task.keep or tuple(result.keys())
        arrays = {k: np.array(result[k]) for k in keys if k in result}
        metadata = result.metadata
    return RunOutcome(task, status, error, measured, arrays, metadata,
                      result.status if result is not None else None,
                      time.perf_counter() - start)


def _model(config: SimulationConfig):
    """The configuration's robot, loaded once per process for every run that loads it alike."""
    from ..simulation import robot_from_config

    key = json.dumps([config.robot, config.lock, config.gravity, config.strict,
                      config.repair_inertia, config.package_dirs])
    if key not in _MODELS:
        _MODELS[key] = robot_from_config(config)
    return _MODELS[key]


def run_metrics(result: SimulationResult) -> dict[str, Any]:
    """What a sweep's summary reports of one run (JSON-ready).

    For each measured error (e1, s_ec, the true force error, e_vir): the settling time into
    its band, the designed bound and whether it holds (see :func:`arbitrary_time.metrics.measure`);
    plus the peak |τ| [N m], ‖s_ec(0)‖, the saturated steps and the last recorded time [s].
    """
    from ..metrics import measure
    from ..premises import theorem_summary

    out: dict[str, Any] = {}
    t = result["t"]
    if len(t) == 0:
        return {"samples": 0}
    wanted = {"e1": "e1", "s_ec": "s_ec", "force_error": "tau_ext_hat", "e_vir": "e_vir"}
    for quantity, needs in wanted.items():
        if needs in result:
            m = measure(result, quantity)
            out[quantity] = {"settling_s": m["measured_s"], "bound_s": m["bound_s"],
                             "pass": m["pass"], "band": m["band"]}
    if "tau_ext_hat" in result:
        out["theorem"] = theorem_summary(result)
    out["peak_torque"] = float(np.max(np.abs(result["tau"]))) if "tau" in result else None
    if "s_ec" in result:
        out["s_ec0_norm"] = float(np.linalg.norm(result["s_ec"][0]))
    out["saturated_steps"] = int(result.metadata.get("saturated_steps", 0))
    out["t_end"] = result.t_end  # the time reached (1.0 for a 1 s run), not the last sample
    out["samples"] = int(len(t))
    return out


# --------------------------------------------------------------------------------------------
def store(runs_dir: Path, outcome: RunOutcome) -> Path:
    """Publish one run as ``runs_dir/<id>/`` in one step (the toolkit's atomic writer).

    Raises:
        ResultIOError, OutputError, OutputLocked: the folder cannot be written (nothing
            half-written is left in its place).
    """
    final = runs_dir / outcome.task.run_id
    record = (json.dumps(outcome.record(), indent=2, sort_keys=True, allow_nan=False)
              + "\n").encode()
    result = outcome.result()
    if result is not None:
        result = SimulationResult(
            {k: result[k] for k in result.keys()},
            {**result.metadata, OUTCOME_DIGEST: hashlib.sha256(record).hexdigest()},
            status=result.status)
        result.save(final, extra={OUTCOME_FILE: record})
    else:
        with output_lock(final):
            publish_directory(final, {OUTCOME_FILE: record}, replaceable=RUN_FILES)
    return final


def load_stored(run_dir: Path, task: RunTask) -> dict[str, Any] | None:
    """The stored ``outcome.json`` of a finished run, or None if it must be (re)done.

    Done means: ``outcome.json`` (a regular file, read bounded) parses, names this run id and
    configuration; a completed or diverged run has its result, which loads with a valid
    checksum, has that status, holds every kept array and records the SHA-256 of this very
    ``outcome.json``; a failed run has neither a result nor metrics.
    """
    try:
        raw = read_bytes_bounded(run_dir / OUTCOME_FILE, MAX_OUTCOME_BYTES, OUTCOME_FILE,
                                 CorruptResultError)
        record = json.loads(raw.decode("utf-8"))
    except (ArbitraryTimeError, ValueError, RecursionError):
        return None
    if not isinstance(record, dict) or record.get("schema") != OUTCOME_SCHEMA \
            or record.get("run_id") != task.run_id or record.get("config") != _plain(task.config)\
            or record.get("status") not in STATUSES:
        return None
    if record["status"] == "failed":
        return record if record.get("has_result") is False and not record.get("metrics") \
            else None
    if record.get("has_result") is not True:
        return None
    try:
        result = SimulationResult.load(run_dir)
    except ArbitraryTimeError:
        return None
    if result.status != record["status"] or any(k not in result for k in task.keep) \
            or result.metadata.get(OUTCOME_DIGEST) != hashlib.sha256(raw).hexdigest():
        return None
    return record


def _plain(value: Any) -> Any:
    """JSON form (tuples as lists) so a stored record compares equal to a fresh one."""
    return json.loads(json.dumps(value, allow_nan=False))
