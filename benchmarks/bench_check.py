"""Time ``atc-sim check`` on generated serial chains (``chains.py``) of growing length.

Each size runs ``python -m arbitrary_time check --urdf chain<n>.urdf`` in a fresh interpreter
(imports, URDF validation, Pinocchio model and data, the identities and the yourdfpy
kinematics cross-check, exactly what a user waits for) and prints its wall time and the
child's CPU time; the target is under 10 s up to 300 joints. Usage::

    python benchmarks/bench_check.py [--sizes 2 50 150 300]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from chains import write_chain  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[2, 50, 150, 300])
    args = parser.parse_args(argv)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    print(f"{'joints':>6}  {'wall [s]':>8}  {'CPU [s]':>8}  result")
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            path = write_chain(n, tmp)
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            start = time.perf_counter()
            done = subprocess.run([sys.executable, "-m", "arbitrary_time", "check", "--urdf",
                                   str(path)], capture_output=True, text=True, env=env)
            wall = time.perf_counter() - start
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
            verdict = done.stdout.strip().splitlines()[-1] if done.stdout.strip() else \
                done.stderr.strip()
            print(f"{n:>6}  {wall:>8.2f}  {cpu:>8.2f}  {verdict}")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
