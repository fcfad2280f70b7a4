"""Throughput of one sweep on 1 worker, on every core, and on a 2-worker Dask LocalCluster.

The sweep: the paper's 2-link experiment (``arbitrary_time.paper.experiments.paper_config``)
from ``--runs`` initial configurations drawn uniformly within the joint ranges (a sweep spec
with one sample axis), ``--duration`` simulated seconds each, storing the arrays the
certificate stores (t, e1, s_ec). Each executor runs the same spec through
:func:`arbitrary_time.sweep.run_sweep` into a fresh folder (the measured time includes
storing every run and writing the summary, as a user's sweep does). Before its timed sweep
each executor runs a short warm-up sweep so that every worker has loaded the compiled
kernels; the executor's start-up (forking the pool, starting the cluster) is timed apart.

Printed, all in one process and one run:

* runs/s with a 1-process pool, with an N-process pool (N = every core) and on a Dask
  ``LocalCluster`` of N single-threaded workers on 127.0.0.1;
* pool efficiency = rate(N) / (N × rate(1))            (target ≥ 0.9);
* Dask / pool = rate(Dask, N) / rate(pool, N)          (target ≥ 0.9, i.e. within 10 %).

Wall time is the only meaningful clock here (the work runs in other processes); the load
average is printed before and after, since the machine may be shared.

    python benchmarks/bench_sweep.py [--runs 24] [--duration 1.0] [--workers N] [--no-dask]
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from arbitrary_time.paper.experiments import paper_config  # noqa: E402
from arbitrary_time.sweep import DaskExecutor, PoolExecutor, parse_spec, run_sweep  # noqa: E402
from arbitrary_time.sweep.executors import default_workers  # noqa: E402

WARMUP_DURATION = 0.01  # [s] simulated by each warm-up run


def spec_for(runs: int, duration: float, seed: int):
    """The benchmark's sweep: the paper experiment from ``runs`` random starts."""
    return parse_spec({
        "sweep": {"name": "bench", "seed": seed, "keep": ["t", "e1", "s_ec"]},
        "base": paper_config(duration).to_dict(),
        "axis": [{"sample": "uniform", "samples": runs, "ranges": {"q0": "joint_limits"}}]})


def timed(make, runs: int, duration: float, workers: int, root: Path, label: str) -> dict:
    """Start an executor, warm it up, then time one sweep of ``runs`` runs on it."""
    start = time.perf_counter()
    with make() as executor:
        startup = time.perf_counter() - start
        run_sweep(spec_for(4 * workers, WARMUP_DURATION, seed=1), root / f"{label}-warm",
                  executor, progress=False, write_summary=False)
        start = time.perf_counter()
        report = run_sweep(spec_for(runs, duration, seed=2), root / label, executor,
                           progress=False)
        wall = time.perf_counter() - start
    assert report.executed == runs, report
    return {"label": label, "startup_s": startup, "wall_s": wall, "rate": runs / wall,
            "failed": report.failed}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=24)
    parser.add_argument("--duration", type=float, default=1.0, help="simulated s per run")
    parser.add_argument("--workers", type=int, default=default_workers())
    parser.add_argument("--no-dask", action="store_true")
    args = parser.parse_args()
    n = args.workers
    print(f"sweep: {args.runs} runs of the 2-link paper experiment, {args.duration:g} s "
          f"simulated each (h = 1e-4 s), {n} workers, {os.cpu_count()} cores")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    root = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    try:
        rows = [timed(lambda: PoolExecutor(1), args.runs, args.duration, 1, root, "pool-1"),
                timed(lambda: PoolExecutor(n), args.runs, args.duration, n, root,
                      f"pool-{n}")]
        if not args.no_dask:
            rows.append(timed(lambda: DaskExecutor("local", n), args.runs, args.duration, n,
                              root, f"dask-local-{n}"))
    finally:
        shutil.rmtree(root, ignore_errors=True)
    print(f"load average after:  {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print()
    print("| executor | start-up [s] | sweep wall [s] | runs/s |")
    print("|---|---|---|---|")
    for r in rows:
        print(f"| {r['label']} | {r['startup_s']:.2f} | {r['wall_s']:.2f} | {r['rate']:.3f} |")
    single, pool = rows[0]["rate"], rows[1]["rate"]
    print()
    efficiency = pool / (n * single)
    print(f"pool efficiency  rate({n}) / ({n} x rate(1)) = {efficiency:.3f}  (target >= 0.9: "
          f"{'met' if efficiency >= 0.9 else 'NOT met'})")
    if len(rows) > 2:
        ratio = rows[2]["rate"] / pool
        print(f"Dask / pool      rate(dask, {n}) / rate(pool, {n}) = {ratio:.3f}  (target >= "
              f"0.9: {'met' if ratio >= 0.9 else 'NOT met'})")


if __name__ == "__main__":
    main()
