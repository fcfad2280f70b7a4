"""Capture what native code (urdfdom, Pinocchio's C++ parser) writes to file descriptor 2.

urdfdom prints its parse errors to the process's stderr before Pinocchio raises a terse
exception; :func:`native_stderr` redirects descriptor 2 to a temporary file for the duration of
a call, so those lines never reach the terminal and can be put into the error message instead.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from typing import Iterator

MAX_CAPTURED_CHARS = 2000


@contextlib.contextmanager
def native_stderr() -> Iterator[list[str]]:
    """Redirect fd 2 inside the block; the yielded list then holds the captured text (once)."""
    captured: list[str] = []
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):  # no usable fd 2: nothing to capture
        yield captured
        return
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield captured
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            text = sink.read(MAX_CAPTURED_CHARS * 4).decode("utf-8", "replace")
            captured.append(" ".join(text.split())[:MAX_CAPTURED_CHARS])
