"""SIGTERM and SIGHUP handled like Ctrl-C: raised as :class:`TerminationSignal` in the main thread.

Schedulers and containers stop jobs with SIGTERM, and closing a terminal sends SIGHUP; inside
:func:`signals_as_interrupts` either raises ``TerminationSignal`` (a ``KeyboardInterrupt``)
where the main thread is, so a run saves its partial result with status ``terminated`` and the
CLI exits with 128 + the signal number (143, 129). The first signal is raised; later ones are
ignored until the block ends, so the save that follows is not cut short.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Iterator

from .exceptions import TerminationSignal

SIGNALS = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name))


@contextlib.contextmanager
def signals_as_interrupts() -> Iterator[None]:
    """Within the block, SIGTERM/SIGHUP raise TerminationSignal once (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    fired: list[int] = []

    def handler(signum, frame):  # noqa: ARG001 - the signal module's signature
        if not fired:
            fired.append(signum)
            raise TerminationSignal(signum)

    previous = {s: signal.signal(s, handler) for s in SIGNALS}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
