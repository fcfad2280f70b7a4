"""What a long command shows while it works: a progress bar with ETA and the compile notice.

Every long command (``run``, ``paper``, ``sweep``, ``study``, ``certify``) uses
:class:`ProgressBar`, a thin wrapper of `tqdm <https://tqdm.github.io>`_ on stderr: it is drawn
as soon as the command starts, and its ETA comes from the rate measured since the first report
of progress (so numba's compilation before it does not count). :func:`compile_notice` prints
one line before the numba kernels are compiled for the first time (once per installation),
with how long it took the last time it was needed.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import IO, Any

from tqdm import tqdm

from .exceptions import ArbitraryTimeError
from .files import read_text_bounded

COMPILE_NOTICE = ("compiling the simulator's numba kernels (observer, controller, plant "
                  "integrator, recording; once per installation, then cached)")
"""The start of the line :func:`compile_notice` prints."""
COMPILE_SECONDS_MEASURED = 26.0
"""[s] quoted when this installation has not compiled before: a first ``atc-sim run --robot
twolink`` on this project's 2-core machine (shared, load average 7) waited 25.8 s for its
first step report."""
COMPILE_RECORD = "atc_compile_seconds.json"
"""File in numba's cache folder holding how long the last compilation took."""


class ProgressBar:
    """A tqdm bar on stderr; calling ``bar(done, total)`` moves it to ``done`` of ``total``.

    The call signature matches :func:`arbitrary_time.simulate`'s ``progress`` argument, so a
    bar can be handed to it directly. Disabled bars draw nothing.

    Args:
        label: text in front of the bar.
        total: the amount of work (steps, runs, percent); may be changed by a later call.
        enabled: draw the bar (False for ``--quiet``).
        unit: name of one unit of work, shown in the rate.
        stream: where to draw (default ``sys.stderr``).
    """

    def __init__(self, label: str, total: float = 100, *, enabled: bool = True,
                 unit: str = "it", stream: IO[str] | None = None) -> None:
        interactive = bool(getattr(stream or sys.stderr, "isatty", lambda: False)())
        self._bar = tqdm(total=total, desc=label, unit=unit, unit_scale=True,
                         disable=not enabled, file=stream or sys.stderr, dynamic_ncols=True,
                         mininterval=0.2 if interactive else 1.0, leave=True,
                         bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} "
                                    "[{elapsed}{postfix}]", postfix="ETA ?")
        self._closed = False
        self._started = time.monotonic()
        self._warm: tuple[float, float] | None = None  # (time, done) of the first report
        self.warmup_seconds: float | None = None
        """[s] from the bar's creation to the first report of progress (compilation, start-up)."""

    def __call__(self, done: float, total: float | None = None) -> None:
        """Move the bar to ``done`` (of ``total``, when given); closes it at the end.

        The ETA is (total − done) / rate, with the rate measured from the first report of
        progress on, so the compilation and start-up before it do not inflate it.
        """
        if self._closed:
            return
        if total is not None and total != self._bar.total:
            self._bar.total = total
        now = time.monotonic()
        if self._warm is None and done > 0:
            self._warm = (now, float(done))
            self.warmup_seconds = now - self._started
        elif self._warm is not None and done > self._warm[1] and now > self._warm[0]:
            rate = (done - self._warm[1]) / (now - self._warm[0])
            left = max(float(self._bar.total or 0) - done, 0.0) / rate
            self._bar.set_postfix_str(f"ETA {tqdm.format_interval(round(left))}", refresh=False)
        self._bar.update(done - self._bar.n)
        if self._bar.total and done >= self._bar.total:
            self.close()

    def describe(self, label: str) -> None:
        """Replace the text in front of the bar (e.g. the task running now)."""
        self._bar.set_description_str(label, refresh=False)

    def close(self) -> None:
        """Draw the final state and release the line."""
        if not self._closed:
            self._closed = True
            self._bar.close()

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def kernels_cached() -> bool:
    """Whether numba's on-disk cache holds the kernels every run calls.

    Looks for the cache index of two kernels used by every step (divergence check and
    recording); when numba's cache layout cannot be read, assumes they are cached.
    """
    from .simulation import _first_bad, _record

    kernels: tuple[Any, ...] = (_first_bad, _record)
    for kernel in kernels:
        try:
            index = Path(kernel._cache._cache_file._index_path)
        except AttributeError:
            return True
        if not index.exists():
            return False
    return True


def compile_notice(enabled: bool = True, stream: IO[str] | None = None) -> bool:
    """Print :data:`COMPILE_NOTICE` and the time it took last time, if the kernels are not
    cached yet.

    Returns:
        Whether the notice was printed.
    """
    if not enabled or kernels_cached():
        return False
    last = last_compile_seconds()
    when = f"it took {last:.0f} s last time" if last is not None else \
        f"about {COMPILE_SECONDS_MEASURED:.0f} s on a 2-core machine"
    out = stream or sys.stderr
    out.write(f"{COMPILE_NOTICE}: {when} ...\n")
    out.flush()
    return True


def _record_path() -> Path | None:
    from .simulation import _first_bad

    kernel: Any = _first_bad
    try:
        return Path(kernel._cache._cache_path) / COMPILE_RECORD
    except AttributeError:
        return None


def last_compile_seconds() -> float | None:
    """How long the last compilation took [s], as recorded by :func:`record_compile_seconds`."""
    path = _record_path()
    try:
        value = json.loads(read_text_bounded(path, 4096, "compile record"))["seconds"] \
            if path is not None else None
    except (OSError, ArbitraryTimeError, ValueError, KeyError, TypeError):
        return None
    return float(value) if isinstance(value, (int, float)) and value > 0 else None


def record_compile_seconds(seconds: float | None) -> None:
    """Keep how long a compilation took beside numba's cache (quietly skipped if read-only)."""
    path = _record_path()
    if path is None or seconds is None:
        return
    try:
        path.write_text(json.dumps({"seconds": round(float(seconds), 1)}) + "\n")
    except OSError:
        pass
