"""Start-up time of ``atc-sim --version``, ``--help`` and ``list`` against ``import numpy``.

Each command runs as ``python -m arbitrary_time ...`` in a fresh interpreter, interleaved
with the baseline ``python -c "import numpy"`` in the same sitting, ``--repeats`` times after
one warm-up round (which also writes the bytecode caches that ``pip install`` would have
written: ``PYTHONDONTWRITEBYTECODE`` is removed from the children's environment). Printed:
the median and minimum wall time of each, and the median as a multiple of the baseline's.
The target is under 0.5 s each on an idle 2-core machine. Usage::

    python benchmarks/bench_cli_start.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
COMMANDS = {
    "python -c 'import numpy' (baseline)": ["-c", "import numpy"],
    "atc-sim --version": ["-m", "arbitrary_time", "--version"],
    "atc-sim --help": ["-m", "arbitrary_time", "--help"],
    "atc-sim list": ["-m", "arbitrary_time", "list"],
}


def wall_time(args: list[str], env: dict[str, str]) -> float:
    """Wall time [s] of one ``python ARGS`` run (which must exit 0)."""
    start = time.perf_counter()
    subprocess.run([sys.executable, *args], env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args(argv)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = str(ROOT)
    times: dict[str, list[float]] = {name: [] for name in COMMANDS}
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    for round_ in range(args.repeats + 1):
        for name, command in COMMANDS.items():
            seconds = wall_time(command, env)
            if round_:  # round 0 warms the caches
                times[name].append(seconds)
    baseline = statistics.median(next(iter(times.values())))
    print(f"{'command':38s} {'median [s]':>10} {'min [s]':>8} {'x numpy':>8}")
    for name, values in times.items():
        median = statistics.median(values)
        print(f"{name:38s} {median:10.3f} {min(values):8.3f} {median / baseline:8.2f}")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
