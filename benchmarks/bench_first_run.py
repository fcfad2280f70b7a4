"""The first run after an install: what it says while numba compiles, and how true its ETA is.

Runs ``atc-sim run --robot twolink --duration D`` in a fresh interpreter with an empty numba
cache (``NUMBA_CACHE_DIR`` in a temporary folder, as after ``pip install``), reads its stderr
as it comes, and prints every line of the progress bar with the time it appeared, its ETA and
the time the bar really had left (until its 100 % line), plus the compile notice and the ETA's
error from the first tenth of the run on (the target is within 50 %). ``--warm`` keeps the
normal cache (no compilation: the steady-state ETA). Usage::

    python benchmarks/bench_first_run.py [--duration 20] [--warm]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BAR = re.compile(r"(\d+)%.*ETA (?:(\d+):)?(\d+):(\d+)")


def read_lines(process: subprocess.Popen, start: float) -> list[tuple[float, str]]:
    """(time the line began [s], text) of every line or bar redraw (split at CR and LF)."""
    assert process.stderr is not None
    lines: list[tuple[float, str]] = []
    text, began = "", None
    while True:
        char = process.stderr.read(1)
        if not char:
            break
        if char in "\r\n":
            if text.strip() and began is not None:
                lines.append((began, text))
            text, began = "", None
            continue
        if began is None:
            began = time.monotonic() - start
        text += char
    return lines


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--warm", action="store_true", help="keep the compiled kernels")
    args = parser.parse_args(argv)
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        if not args.warm:
            env["NUMBA_CACHE_DIR"] = str(Path(tmp) / "numba")
        start = time.monotonic()
        process = subprocess.Popen(
            [sys.executable, "-m", "arbitrary_time", "run", "--robot", "twolink", "--duration",
             str(args.duration), "--out", str(Path(tmp) / "run")],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        lines = read_lines(process, start)
        code = process.wait()
    bars = [(t, BAR.search(text), text) for t, text in lines]
    end = next((t for t, m, _ in reversed(bars) if m and m.group(1) == "100"), None)
    worst = 0.0
    for t, match, text in bars:
        if match is None or end is None:
            print(f"{t:7.2f} s  {text.strip()[:110]}")
            continue
        eta = int(match.group(2) or 0) * 3600 + int(match.group(3)) * 60 + int(match.group(4))
        left = end - t
        judged = int(match.group(1)) >= 10 and left >= 1.0  # ETAs are whole seconds
        if judged:
            worst = max(worst, abs(eta - left) / left)
        print(f"{t:7.2f} s  {int(match.group(1)):3d} %  ETA {eta:4d} s  left {left:6.2f} s"
              + ("" if judged else "  (not judged)"))
    print(f"exit {code}; worst ETA error from 10 % on (while >= 1 s left): {100 * worst:.0f} %")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0 if code == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
