"""Executors: where the runs of a sweep execute. They only schedule; the work is one function.

Every executor takes a picklable function and an iterable of tasks, and yields the results in
the order they finish. ``shutdown(cancel=True)`` stops at once (pending tasks dropped, running
ones abandoned), which is what an interrupted sweep does.

- :class:`SerialExecutor`: in this process, one run at a time.
- :class:`PoolExecutor`: a local process pool (``fork`` where available, else ``spawn``);
  the workers ignore SIGINT and take SIGTERM's default, so the parent alone decides how a
  sweep stops.
- :class:`DaskExecutor`: an existing Dask ``distributed`` scheduler (``tcp://host:8786``), or
  a ``LocalCluster`` on 127.0.0.1 (``"local"``). Needs the ``cluster`` extra; the workers must
  be able to import ``arbitrary_time``.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from typing import Any, Callable, Iterable, Iterator

from ..exceptions import ConfigError

Work = Callable[[Any], Any]
DASK_HINT = 'pip install "arbitrary-time[cluster]"'
DASK_LOCAL = "local"


def default_workers() -> int:
    """Every core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


class Executor:
    """Schedules calls of one work function; subclasses say where they run."""

    workers: int = 1
    description: str = ""

    def imap(self, fn: Work, tasks: Iterable[Any]) -> Iterator[Any]:
        """``fn(task)`` for every task, yielded as they finish."""
        raise NotImplementedError

    def shutdown(self, cancel: bool = False) -> None:
        """Release the workers; ``cancel`` drops pending and running calls."""

    def __enter__(self) -> "Executor":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.shutdown(cancel=exc_type is not None)


class SerialExecutor(Executor):
    """Runs every task in this process."""

    description = "this process"

    def imap(self, fn: Work, tasks: Iterable[Any]) -> Iterator[Any]:
        for task in tasks:
            yield fn(task)


def _worker_init() -> None:
    """Pool workers leave Ctrl-C and SIGTERM handling to the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


class PoolExecutor(Executor):
    """A pool of ``workers`` local processes."""

    def __init__(self, workers: int) -> None:
        if workers < 1:
            raise ConfigError(f"workers = {workers}; expected >= 1", "--workers")
        methods = multiprocessing.get_all_start_methods()
        context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
        self.workers = workers
        self.description = f"{workers} local worker process{'es' if workers > 1 else ''}"
        self._pool: Any = context.Pool(workers, initializer=_worker_init)

    def imap(self, fn: Work, tasks: Iterable[Any]) -> Iterator[Any]:
        return self._pool.imap_unordered(fn, tasks, chunksize=1)

    def shutdown(self, cancel: bool = False) -> None:
        if self._pool is None:
            return
        if cancel:
            self._pool.terminate()
        else:
            self._pool.close()
        self._pool.join()
        self._pool = None


class DaskExecutor(Executor):
    """Submits the tasks to a Dask ``distributed`` scheduler.

    Args:
        address: ``tcp://host:port`` of a running scheduler, or ``"local"`` to start a
            ``LocalCluster`` of ``workers`` single-threaded processes on 127.0.0.1 (no
            dashboard).
        workers: size of the local cluster (ignored for an existing scheduler).

    Raises:
        ConfigError: ``distributed`` is not installed, or the scheduler cannot be reached.
    """

    def __init__(self, address: str, workers: int | None = None) -> None:
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise ConfigError(f"--dask needs Dask's distributed package: {DASK_HINT}",
                              "--dask") from None
        self._cluster: Any = None
        self._client: Any = None
        self._futures: list[Any] = []
        try:
            if address == DASK_LOCAL:
                n = workers or default_workers()
                self._cluster = LocalCluster(n_workers=n, threads_per_worker=1,
                                             processes=True, host="127.0.0.1",
                                             dashboard_address=None)
                self._client = Client(self._cluster)
                self.description = f"a local Dask cluster of {n} workers on 127.0.0.1"
            else:
                if "://" not in address:
                    raise ConfigError(f"--dask {address!r}: give tcp://host:port or 'local'",
                                      "--dask")
                self._client = Client(address, timeout="10s")
                self.description = f"the Dask scheduler at {address}"
        except ConfigError:
            raise
        except (OSError, TimeoutError) as exc:
            self.shutdown()
            raise ConfigError(f"cannot reach the Dask scheduler: {exc}", address) from None
        info = self._client.scheduler_info()
        self.workers = max(1, sum(w.get("nthreads", 1)
                                  for w in info.get("workers", {}).values()))

    def imap(self, fn: Work, tasks: Iterable[Any]) -> Iterator[Any]:
        from distributed import as_completed

        tasks = list(tasks)
        if not tasks:
            return
        self._futures = self._client.map(fn, tasks, pure=False)
        for future in as_completed(self._futures):
            yield future.result()
            future.release()

    def shutdown(self, cancel: bool = False) -> None:
        client = self._client
        if client is not None:
            if cancel and self._futures:
                client.cancel(self._futures)
            client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None


def make_executor(workers: int | None = None, dask: str | None = None) -> Executor:
    """The executor the command line asks for: Dask when ``dask`` is given, else a process
    pool of ``workers`` (default: every core), or this process for one worker.
    """
    if dask:
        return DaskExecutor(dask, workers)
    n = default_workers() if workers is None else workers
    if n < 1:
        raise ConfigError(f"--workers {n}; expected >= 1", "--workers")
    return SerialExecutor() if n == 1 else PoolExecutor(n)
