"""Executors: where runs execute. They only schedule; the work is one function.

The one place the toolkit runs work in parallel: ``atc-sim sweep`` and ``certify``, and the
runs of ``atc-sim paper`` and ``study`` (:func:`arbitrary_time.paper.experiments.run_jobs`).
Every executor takes a picklable function and an iterable of tasks, and yields the results in
the order they finish; a task's exception is raised where its result would be. ``tick``
(optional) is called about every :data:`POLL_INTERVAL` seconds while results are awaited, so a
caller can report progress between results (in this process, when the work calls
:func:`heartbeat`). ``shutdown(cancel=True)`` stops at once (pending tasks dropped, running
ones abandoned), which is what an interrupted sweep or job does.

- :class:`SerialExecutor`: in this process, one run at a time.
- :class:`PoolExecutor`: a local process pool (``fork`` where available, else ``spawn``:
  :func:`process_context`); the workers ignore SIGINT and take SIGTERM's default, so the
  parent alone decides how a sweep stops. An optional initializer runs once in each worker
  (e.g. to hand it a shared counter made with :func:`process_context`).
- :class:`DaskExecutor`: an existing Dask ``distributed`` scheduler (``tcp://host:8786``), or
  a ``LocalCluster`` on 127.0.0.1 (``"local"``). Needs the ``cluster`` extra; the workers must
  be able to import ``arbitrary_time``.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import time
from typing import Any, Callable, Iterable, Iterator

from ..exceptions import ConfigError, WorkerLost

Work = Callable[[Any], Any]
Tick = Callable[[], None]
Initializer = Callable[..., None]
DASK_HINT = 'pip install "arbitrary-time[cluster]"'
DASK_LOCAL = "local"
POLL_INTERVAL = 0.5  # [s] between two ticks while results are awaited
DASK_TIMEOUT = 10.0  # [s] to connect to a Dask scheduler and complete its handshake
DASK_GRACE = 5.0  # [s] more before a scheduler that never answers is given up
MAX_HANDSHAKE_BYTES = 2**24  # a Dask handshake is a few hundred bytes
WORKERS_PER_CORE = 8  # most local worker processes per usable core
MIN_WORKER_CAP = 32  # ... but this many are always allowed


def process_context() -> Any:
    """The multiprocessing context of local workers: ``fork`` where available (a caller's
    script needs no ``__main__`` guard), else ``spawn``.
    """
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else "spawn")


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

    def imap(self, fn: Work, tasks: Iterable[Any], tick: Tick | None = None) -> Iterator[Any]:
        """``fn(task)`` for every task, yielded as they finish; ``tick()`` about every
        POLL_INTERVAL seconds while waiting.
        """
        raise NotImplementedError

    def shutdown(self, cancel: bool = False) -> None:
        """Release the workers; ``cancel`` drops pending and running calls."""

    def __enter__(self) -> "Executor":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.shutdown(cancel=exc_type is not None)


_TICK: list[Any] = []  # [tick, time of the last tick] while SerialExecutor.imap runs


def heartbeat() -> None:
    """Long work calls this now and then: under :class:`SerialExecutor` it runs the caller's
    tick when POLL_INTERVAL seconds have passed since the last; elsewhere it does nothing.
    """
    if _TICK and time.perf_counter() - _TICK[1] >= POLL_INTERVAL:
        _TICK[1] = time.perf_counter()
        _TICK[0]()


class SerialExecutor(Executor):
    """Runs every task in this process; ``initializer(*initargs)`` runs here first, once."""

    description = "this process"

    def __init__(self, initializer: Initializer | None = None, initargs: tuple = ()) -> None:
        if initializer is not None:
            initializer(*initargs)

    def imap(self, fn: Work, tasks: Iterable[Any], tick: Tick | None = None) -> Iterator[Any]:
        for task in tasks:
            if tick is not None:
                _TICK[:] = [tick, time.perf_counter()]
            try:
                result = fn(task)
            finally:
                _TICK.clear()
            yield result


def _worker_init(initializer: Initializer | None, initargs: tuple, parent: int) -> None:
    """Pool workers leave Ctrl-C and SIGTERM handling to the parent and end with it (a
    killed parent leaves no worker that finishes its run and prints a traceback into a
    closed pipe), then run the caller's initializer.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _end_with_parent(parent)
    if initializer is not None:
        initializer(*initargs)


PR_SET_PDEATHSIG = 1  # Linux prctl option: a signal this process gets when its parent ends


def _end_with_parent(parent: int) -> None:
    """Ask Linux to send SIGTERM to this process when its parent ends (elsewhere: nothing)."""
    import ctypes
    import sys

    if not sys.platform.startswith("linux"):
        return
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM))
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent ended before the request was made
        os._exit(0)


class PoolExecutor(Executor):
    """A pool of ``workers`` local processes, each running ``initializer(*initargs)`` once."""

    def __init__(self, workers: int, initializer: Initializer | None = None,
                 initargs: tuple = ()) -> None:
        self.workers = check_workers(workers)
        self.description = f"{workers} local worker process{'es' if workers > 1 else ''}"
        self._pool: Any = process_context().Pool(workers, initializer=_worker_init,
                                                 initargs=(initializer, initargs, os.getpid()))

    def imap(self, fn: Work, tasks: Iterable[Any], tick: Tick | None = None) -> Iterator[Any]:
        # multiprocessing.Pool replaces a dead worker but never re-runs its task, so the
        # workers (its documented-as-internal ``_pool`` list) are watched while waiting
        return _watched(self._pool.imap_unordered(fn, tasks, chunksize=1),
                        list(self._pool._pool), tick)

    def shutdown(self, cancel: bool = False) -> None:
        if self._pool is None:
            return
        if cancel:
            self._pool.terminate()
        else:
            self._pool.close()
        self._pool.join()
        self._pool = None


def _watched(results: Any, workers: list[Any], tick: Tick | None) -> Iterator[Any]:
    """A multiprocessing result iterator's items, with ``tick()`` while each is awaited.

    Raises:
        WorkerLost: one of ``workers`` has exited (only a kill ends a pool worker early).
    """
    while True:
        try:
            yield results.next(timeout=POLL_INTERVAL)
        except multiprocessing.TimeoutError:
            dead = [w for w in workers if w.exitcode is not None]
            if dead:
                how = ", ".join(f"pid {w.pid} " + (f"killed by signal {-w.exitcode}"
                                                   if w.exitcode < 0 else f"exit {w.exitcode}")
                                for w in dead)
                raise WorkerLost(f"a worker process died ({how}); the run it held is lost")
            if tick is not None:
                tick()
        except StopIteration:
            return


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

    def __init__(self, address: str, workers: int | None = None,
                 timeout: float = DASK_TIMEOUT) -> None:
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
                n = check_workers(workers or default_workers())
                self._cluster = LocalCluster(n_workers=n, threads_per_worker=1,
                                             processes=True, host="127.0.0.1",
                                             dashboard_address=None)
                self._client = Client(self._cluster)
                self.description = f"a local Dask cluster of {n} workers on 127.0.0.1"
            else:
                if "://" not in address:
                    raise ConfigError(f"--dask {address!r}: give tcp://host:port or 'local'",
                                      "--dask")
                self._client, info = _connect(Client, address, timeout)
                self.description = f"the Dask scheduler at {address}"
        except ConfigError:
            raise
        except (OSError, TimeoutError) as exc:
            self.shutdown()
            raise ConfigError(f"cannot reach the Dask scheduler: {exc}", address) from None
        if self._cluster is not None:
            info = self._client.scheduler_info()
        self.workers = max(1, sum(w.get("nthreads", 1)
                                  for w in info.get("workers", {}).values()))

    def imap(self, fn: Work, tasks: Iterable[Any], tick: Tick | None = None) -> Iterator[Any]:
        from distributed import wait

        tasks = list(tasks)
        if not tasks:
            return
        self._futures = self._client.map(fn, tasks, pure=False)
        waiting = set(self._futures)
        while waiting:
            try:
                done, waiting = wait(waiting, timeout=POLL_INTERVAL if tick else None,
                                     return_when="FIRST_COMPLETED")
            except TimeoutError:  # only with a tick
                if tick is not None:
                    tick()
                continue
            for future in done:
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


def _connect(client_class: Any, address: str, timeout: float) -> tuple[Any, dict[str, Any]]:
    """(a client of the scheduler at ``address``, the scheduler's info), within ``timeout``
    seconds (plus a grace of :data:`DASK_GRACE`) whatever the other end does.

    The connection and handshake run in a helper thread: a server that accepts and never
    answers, sends junk (which Dask may read as a frame of petabytes), or closes at once
    gives the same error instead of a hang or an internal error.

    Raises:
        ConfigError: "cannot reach the Dask scheduler", with the cause.
    """
    import threading

    _preflight(address, timeout)
    box: dict[str, Any] = {}

    def attempt() -> None:
        try:
            client = client_class(address, timeout=f"{timeout}s", set_as_default=False)
            box["client"] = client
            box["info"] = client.scheduler_info()
        except BaseException as exc:  # noqa: B036  (any failure is "cannot reach")
            box["error"] = exc

    thread = threading.Thread(target=attempt, name="dask-connect", daemon=True)
    thread.start()
    thread.join(timeout + DASK_GRACE)
    if thread.is_alive() or "error" in box:
        if "client" in box:
            with contextlib.suppress(Exception):
                box["client"].close(timeout=1)
        cause = f"no answer within {timeout + DASK_GRACE:g} s" if thread.is_alive() else \
            f"{type(box['error']).__name__}: {box['error']}"
        raise ConfigError(f"cannot reach the Dask scheduler: {cause}"[:400], address)
    return box["client"], box["info"]


def _preflight(address: str, timeout: float) -> None:
    """For ``tcp://host:port``: connect and read the length prefix of the handshake, which a
    Dask server sends as soon as it accepts (8 bytes, little-endian: the size of the message
    that follows), within ``timeout`` seconds. A port that accepts and stays silent, or
    answers with something that is not a small message, is refused before a Dask client is
    made (a client left half-made by junk would hang for its own timeout when collected).

    Raises:
        ConfigError: the address cannot be parsed, the connection fails, or nothing arrives.
    """
    import select
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(address)
    if parts.scheme not in ("tcp", "tls"):
        raise ConfigError(f"--dask {address!r}: give tcp://host:port, tls://host:port or "
                          f"'local'", "--dask")
    try:
        host, port = parts.hostname, parts.port
    except ValueError as exc:
        raise ConfigError(f"--dask {address!r}: {exc}", "--dask") from None
    if not host or port is None:
        raise ConfigError(f"--dask {address!r}: give tcp://host:port", "--dask")
    if parts.scheme == "tls":
        _tls_preflight(host, port, address, timeout)
        return
    deadline = time.monotonic() + timeout
    head = b""
    try:
        with socket.create_connection((host, port), timeout=timeout) as sock:
            while len(head) < 8:
                left = deadline - time.monotonic()
                if left <= 0 or not select.select([sock], [], [], left)[0]:
                    raise ConfigError(f"cannot reach the Dask scheduler: it accepted the "
                                      f"connection but sent no handshake within {timeout:g} s",
                                      address)
                chunk = sock.recv(8 - len(head))
                if not chunk:
                    raise ConfigError("cannot reach the Dask scheduler: it closed the "
                                      "connection without a handshake", address)
                head += chunk
    except ConfigError:
        raise
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot reach the Dask scheduler: {exc}", address) from None
    size = int.from_bytes(head, "little")
    if not 0 < size <= MAX_HANDSHAKE_BYTES:
        raise ConfigError(f"cannot reach the Dask scheduler: the server at this address does "
                          f"not speak Dask's protocol (a first message of {size} bytes)",
                          address)


def check_workers(n: int) -> int:
    """``n`` if it is a sensible number of local worker processes: 1 to
    :data:`WORKERS_PER_CORE` per core (at least :data:`MIN_WORKER_CAP`).

    Raises:
        ConfigError: fewer than one, or more than the cap (each is a process).
    """
    cap = max(MIN_WORKER_CAP, WORKERS_PER_CORE * default_workers())
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= cap:
        raise ConfigError(f"--workers {n}; expected >= 1 and at most {cap} ({WORKERS_PER_CORE} "
                          f"per core of the {default_workers()} this process may use)",
                          "--workers")
    return n


def _tls_preflight(host: str, port: int, address: str, timeout: float) -> None:
    """For ``tls://``: a TLS handshake (no certificate checks) must start within ``timeout``
    seconds. An alert (e.g. the scheduler wants a client certificate) shows a TLS server and
    is left to Dask; silence or a closed connection is refused here.
    """
    import socket
    import ssl

    context = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    context.check_hostname = False
    context.verify_mode = ssl.CERT_NONE
    try:
        with socket.create_connection((host, port), timeout=timeout) as raw, \
                context.wrap_socket(raw, do_handshake_on_connect=False) as sock:
            sock.settimeout(timeout)
            with contextlib.suppress(ssl.SSLError):
                sock.do_handshake()
    except TimeoutError:
        raise ConfigError(f"cannot reach the Dask scheduler: no TLS handshake within "
                          f"{timeout:g} s", address) from None
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot reach the Dask scheduler: {exc}", address) from None


def make_executor(workers: int | None = None, dask: str | None = None,
                  initializer: Initializer | None = None, initargs: tuple = ()) -> Executor:
    """The executor the command line asks for: Dask when ``dask`` is given, else a process
    pool of ``workers`` (default: every core), or this process for one worker; the local
    ones run ``initializer(*initargs)`` once per worker process.

    Raises:
        ConfigError: fewer than one worker, or more than :func:`check_workers` allows.
        ValueError: an initializer with ``dask`` (Dask workers are not started here).
    """
    if dask:
        if initializer is not None:
            raise ValueError("a worker initializer needs a local executor")
        return DaskExecutor(dask, workers)
    n = check_workers(default_workers() if workers is None else workers)
    if n == 1:
        return SerialExecutor(initializer, initargs)
    return PoolExecutor(n, initializer, initargs)
