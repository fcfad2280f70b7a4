"""CSV reference: time and memory to build and sample a long trajectory (target: 10,000 rows
in under 1 s and 100 MB).

For N rows (t, theta_1, theta_2 at 1 kHz) written to a temp file, one measurement builds the
``csv`` reference (parse + the natural cubic spline's O(N) tridiagonal Thomas solve) and
samples q_d, q̇_d, q̈_d at every control step of the file's span (h = 1e-4 s, in the
simulator's chunks of 4096). Reported: the minimum wall time of ``--repeats`` runs and the
peak of Python/numpy allocations (``tracemalloc``, which numpy reports its buffers to). The
baseline, in the same process, is the dense n x n solve the reference used before (kept here
only for the ratio), at ``--dense-rows`` rows, where it still fits in memory.

    python benchmarks/bench_csv_reference.py [--rows 1000 10000 100000] [--dense-rows 2000]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

from arbitrary_time.model import load_robot
from arbitrary_time.references import make_reference, natural_curvatures
from arbitrary_time.simulation import REFERENCE_CHUNK
from arbitrary_time.testing import dense_natural_curvatures

H = 1e-4  # [s] control period of the sampling


def write_csv(path: Path, rows: int) -> Path:
    t = np.arange(rows) * 1e-3
    theta = np.column_stack([0.4 * np.sin(1.3 * t), 0.2 * np.cos(2.1 * t)])
    with path.open("w") as fh:
        fh.write("t,j1,j2\n")
        np.savetxt(fh, np.column_stack([t, theta]), delimiter=",", fmt="%.17g")
    return path


def build_and_sample(model, path: Path) -> int:
    ref = make_reference("csv", model, {"path": str(path)})
    steps = np.arange(int(round(ref.t[-1] / H))) * H
    for k in range(0, len(steps), REFERENCE_CHUNK):
        ref.sample(steps[k:k + REFERENCE_CHUNK])
    return len(steps)


def measure(fn, repeats: int) -> tuple[float, float]:
    """(minimum wall time [s], tracemalloc peak [MB]) of fn()."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    tracemalloc.start()
    fn()
    peak = tracemalloc.get_traced_memory()[1] / 1e6
    tracemalloc.stop()
    return best, peak


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, nargs="+", default=[1000, 10000, 100000])
    parser.add_argument("--dense-rows", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    model = load_robot("twolink")
    print(f"load average before: {os.getloadavg()}")
    with tempfile.TemporaryDirectory() as tmp:
        print("| rows | build + sample every 1e-4 s | peak memory | target |")
        print("|---|---|---|---|")
        for rows in args.rows:
            path = write_csv(Path(tmp) / f"r{rows}.csv", rows)
            seconds, peak = measure(lambda: build_and_sample(model, path), args.repeats)
            target = " (≤ 1 s, ≤ 100 MB)" if rows == 10000 else ""
            print(f"| {rows:,} | {seconds:.3f} s | {peak:.1f} MB |{target} |")
        n = args.dense_rows
        data = np.loadtxt(write_csv(Path(tmp) / "dense.csv", n), delimiter=",", skiprows=1)
        knots, values = data[:, 0], np.ascontiguousarray(data[:, 1:])
        natural_curvatures(knots[:3], values[:3])  # compiled (or loaded) outside the timing
        dense_s, dense_mb = measure(lambda: dense_natural_curvatures(knots, values), 1)
        ours_s, ours_mb = measure(lambda: natural_curvatures(knots, values), args.repeats)
        print(f"\nspline solve alone at {n:,} rows: dense {dense_s:.3f} s / {dense_mb:.1f} MB, "
              f"Thomas {ours_s:.4f} s / {ours_mb:.2f} MB: "
              f"{dense_s / ours_s:.0f}x faster, {dense_mb / ours_mb:.0f}x less memory")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
