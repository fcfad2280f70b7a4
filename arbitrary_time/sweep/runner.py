"""Run a sweep into a folder: resume what is done, execute the rest, stop cleanly on a signal.

Layout of ``DIR``::

    DIR/.atc-sweep       marks the folder as a sweep's and names the spec it belongs to
    DIR/spec.toml        the spec as given (copied on the first run)
    DIR/runs/<id>/       one stored run each (see :mod:`arbitrary_time.sweep.runs`)
    DIR/summary.csv      one row per run (and summary.parquet with a parquet engine)
    DIR/*.png            figures (see :mod:`arbitrary_time.sweep.summary`)

A sweep writes only into a new or empty folder, or into one its own spec marked (the marker
holds the spec's identity: the same spec apart from a sample axis's count, so a reduced
certificate and the full one share a folder); any other folder is refused (exit 5), and the
folder is locked while the sweep runs (a second sweep into it is refused at once).

Re-running the same command skips every stored run whose result verifies, redoes the rest
(including ones that were being written when a sweep stopped) and rewrites the summary.
SIGTERM, SIGHUP and Ctrl-C stop the executor, keep every finished run, write the summary of
what is done and raise :class:`SweepStopped` (exit 143, 129 or 130).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import signal
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

from ..exceptions import (
    EXIT_INTERRUPTED,
    ArbitraryTimeError,
    OutputError,
    ResultIOError,
    SimulationInterrupted,
    TerminationSignal,
)
from ..files import atomic_write, output_lock, read_bytes_bounded
from ..progress import ProgressBar
from .executors import Executor
from .runs import RunTask, execute_run, load_stored, run_id, store
from .spec import SweepSpec

SIGNAL_EXIT = {signal.SIGTERM: 143, signal.SIGHUP: 129}
MARKER = ".atc-sweep"
MARKER_SCHEMA = "arbitrary-time/sweep-folder"
MAX_MARKER_BYTES = 2**16
OnOutcome = Callable[[dict[str, Any]], None]


class SweepStopped(ArbitraryTimeError):
    """A sweep was stopped by a signal; every finished run is kept."""

    exit_code = EXIT_INTERRUPTED

    def __init__(self, what: str, where: str, exit_code: int) -> None:
        super().__init__(what, where)
        self.exit_code = exit_code


@dataclasses.dataclass
class SweepReport:
    """What a sweep did: every run's outcome record, and the counts."""

    out: Path
    records: list[dict[str, Any]]
    skipped: int
    executed: int
    wall_time_s: float
    executor: str

    @property
    def failed(self) -> int:
        """Runs that diverged or failed."""
        return sum(r["status"] != "completed" for r in self.records)


def tasks_for(spec: SweepSpec) -> list[RunTask]:
    """One task per point of the spec (allowed to import user functions when this process
    is, see :func:`arbitrary_time.user_functions.allow_imports`).
    """
    from ..user_functions import imports_allowed

    allowed = imports_allowed()
    return [RunTask(p.run_id or run_id(p.config), p.index, dict(p.values), p.config.to_dict(),
                    spec.keep, allowed) for p in spec.points]


def pending(tasks: Sequence[RunTask], runs_dir: Path,
            retry_failed: bool = False) -> tuple[list[RunTask], dict[str, dict[str, Any]]]:
    """(tasks still to run, stored records of the done ones by run id)."""
    todo, done = [], {}
    for task in tasks:
        record = load_stored(runs_dir / task.run_id, task)
        if record is not None and not (retry_failed and record["status"] != "completed"):
            done[task.run_id] = record
        else:
            todo.append(task)
    return todo, done


def run_sweep(spec: SweepSpec, out: Path, executor: Executor, *, retry_failed: bool = False,
              progress: bool = True, on_outcome: OnOutcome | None = None,
              write_summary: bool = True) -> SweepReport:
    """Execute every run of ``spec`` not already stored in ``out`` and summarize them all.

    Args:
        spec: the sweep.
        out: its folder (created).
        executor: where the runs execute (shut down here only when the sweep stops early;
            otherwise it stays up for the caller, e.g. ``with make_executor() as ex:``).
        retry_failed: also redo stored runs that diverged or failed.
        progress: a tqdm bar on stderr (runs done, failed, ETA).
        on_outcome: called with each new run's record as it is stored.
        write_summary: write ``summary.csv`` and the figures at the end.

    Raises:
        SweepStopped: SIGTERM, SIGHUP or Ctrl-C (the summary of the finished runs is written).
        ResultIOError: ``out`` cannot be written.
    """
    out = Path(out)
    with output_lock(out):
        return _run_locked(spec, out, executor, retry_failed, progress, on_outcome,
                           write_summary)


def _run_locked(spec: SweepSpec, out: Path, executor: Executor, retry_failed: bool,
                progress: bool, on_outcome: OnOutcome | None,
                write_summary: bool) -> SweepReport:
    start = time.perf_counter()
    runs_dir = out / "runs"
    claim_folder(spec, out)
    try:
        runs_dir.mkdir(exist_ok=True)
    except OSError as exc:
        raise ResultIOError(f"cannot create the sweep folder: {exc.strerror}", str(out)) \
            from exc
    _copy_spec(spec, out)
    tasks = tasks_for(spec)
    todo, done = pending(tasks, runs_dir, retry_failed)
    records = dict(done)
    stop: BaseException | None = None
    failed = sum(r["status"] != "completed" for r in done.values())
    bar = ProgressBar(_label(len(done), failed), len(todo), enabled=progress and bool(todo),
                      unit="run")
    try:
        with _Stopper().installed() as stopper:
            for outcome in executor.imap(execute_run, todo):
                with stopper.deferred():  # a stop lands between two stored runs
                    store(runs_dir, outcome)
                    record = outcome.record()
                    records[outcome.task.run_id] = record
                failed += outcome.status != "completed"
                bar.describe(_label(len(done), failed))
                bar(len(records) - len(done))
                if on_outcome is not None:
                    on_outcome(record)
    except (KeyboardInterrupt, SimulationInterrupted) as exc:  # the latter: a serial run
        stop = exc
        executor.shutdown(cancel=True)
    except BaseException:
        executor.shutdown(cancel=True)
        raise
    finally:
        bar.close()
    ordered = [records[t.run_id] for t in tasks if t.run_id in records]
    report = SweepReport(out, ordered, len(done), len(ordered) - len(done),
                         time.perf_counter() - start, executor.description)
    if write_summary and ordered:
        from .summary import write_summary as _write

        _write(spec, ordered, out)
    if stop is not None:
        code = int(getattr(stop, "exit_code", EXIT_INTERRUPTED))
        name = signal.Signals(code - 128).name if code in SIGNAL_EXIT.values() else "SIGINT"
        raise SweepStopped(f"sweep stopped by {name}: {len(ordered)} of {len(tasks)} runs are "
                           f"stored; run the same command again to resume", str(out), code)
    return report


def _label(skipped: int, failed: int) -> str:
    parts = [f"{skipped} stored earlier"] if skipped else []
    return "sweep (" + ", ".join(parts + [f"{failed} failed"]) + ")"


class _Stopper:
    """SIGINT, SIGTERM and SIGHUP raise in the main thread, except inside :meth:`deferred`,
    where the stop waits until the block ends (a run is stored whole or not at all).

    Outside the main thread (where handlers cannot be installed) it does nothing.
    """

    def __init__(self) -> None:
        self.deferring = False
        self.pending: int | None = None

    def _handler(self, signum, frame) -> None:
        if self.deferring:
            self.pending = signum
            return
        raise TerminationSignal(signum) if signum != signal.SIGINT else KeyboardInterrupt

    @contextlib.contextmanager
    def installed(self) -> Iterator["_Stopper"]:
        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        held = (signal.SIGINT, *SIGNAL_EXIT)
        previous = {s: signal.signal(s, self._handler) for s in held}
        try:
            yield self
        finally:
            for s, h in previous.items():
                signal.signal(s, h)

    @contextlib.contextmanager
    def deferred(self) -> Iterator[None]:
        self.deferring = True
        try:
            yield
        finally:
            self.deferring = False
            if self.pending is not None:
                self._handler(self.pending, None)


def claim_folder(spec: SweepSpec, out: Path) -> None:
    """Make ``out`` this spec's sweep folder, or refuse it.

    A missing or empty folder is marked (``.atc-sweep``); a marked one must belong to the
    same spec (:attr:`SweepSpec.identity`).

    Raises:
        OutputError: ``out`` is not a folder, holds files that are not a sweep's, or holds
            another spec's sweep (exit 5).
        ResultIOError: the folder cannot be created or marked.
    """
    marker = out / MARKER
    try:
        out.mkdir(parents=True, exist_ok=True)
        entries = sorted(p.name for p in out.iterdir())
    except FileExistsError as exc:
        raise OutputError("the output path exists and is not a folder", str(out)) from exc
    except OSError as exc:
        if out.exists() and not out.is_dir():
            raise OutputError("the output path exists and is not a folder", str(out)) from exc
        raise ResultIOError(f"cannot create the sweep folder: {exc.strerror}", str(out)) \
            from exc
    if MARKER in entries:
        owner = _marker(marker)
        if owner.get("identity") != spec.identity:
            raise OutputError(f"the folder holds another sweep ({owner.get('name', '?')!s:.80}"
                              f", a different spec); choose another --out", str(out))
        return
    if entries:
        shown = ", ".join(entries[:5]) + (", ..." if len(entries) > 5 else "")
        raise OutputError(f"the output folder holds files that are not a sweep's ({shown}); "
                          f"choose an empty or new folder", str(out))
    record = {"schema": MARKER_SCHEMA, "schema_version": 1, "identity": spec.identity,
              "name": spec.name}
    atomic_write(marker, json.dumps(record, indent=2, sort_keys=True) + "\n")


def _marker(path: Path) -> dict[str, Any]:
    """The marker's record ({} when it is not one: such a folder is refused)."""
    try:
        record = json.loads(read_bytes_bounded(path, MAX_MARKER_BYTES, MARKER, OutputError))
    except (ValueError, RecursionError):
        return {}
    return record if isinstance(record, dict) and record.get("schema") == MARKER_SCHEMA else {}


def _copy_spec(spec: SweepSpec, out: Path) -> None:
    """Keep the spec beside its runs (a record of what the folder holds)."""
    if not spec.text:
        return
    target = out / "spec.toml"
    try:
        same = read_bytes_bounded(target, len(spec.text), "spec.toml") == spec.text
    except ArbitraryTimeError:
        same = False
    if not same:
        atomic_write(target, spec.text)
