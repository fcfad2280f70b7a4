"""What a long command shows while it works: a progress bar with ETA and the compile notice.

Every long command (``run``, ``paper``, ``sweep``, ``study``, ``certify``) uses
:class:`ProgressBar`, a thin wrapper of `tqdm <https://tqdm.github.io>`_ on stderr: it is drawn
as soon as the command starts, and its ETA comes from the rate measured so far.
:func:`compile_notice` prints one line before the numba kernels are compiled for the first
time (several seconds, once per installation).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import IO, Any

from tqdm import tqdm

COMPILE_NOTICE = "compiling kernels (first run only, about 10 s) ..."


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
                                    "[{elapsed}<{remaining}, {rate_fmt}]")
        self._closed = False

    def __call__(self, done: float, total: float | None = None) -> None:
        """Move the bar to ``done`` (of ``total``, when given); closes it at the end."""
        if self._closed:
            return
        if total is not None and total != self._bar.total:
            self._bar.total = total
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
    """Print :data:`COMPILE_NOTICE` on one line if the kernels are not cached yet.

    Returns:
        Whether the notice was printed.
    """
    if not enabled or kernels_cached():
        return False
    out = stream or sys.stderr
    out.write(COMPILE_NOTICE + "\n")
    out.flush()
    return True
