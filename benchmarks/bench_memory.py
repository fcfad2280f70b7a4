"""Peak memory of a 20 s Panda run with default recording (target ≤ 300 MB).

Each measurement runs in a fresh interpreter and reads ``resource.getrusage(RUSAGE_SELF)
.ru_maxrss`` (the peak resident set, KiB on Linux) at four points: after the imports, after
building the simulator (robot load + reference sampling), after a 10 ms warm-up run (numba
kernels loaded from the on-disk cache), and after the 20 s run. Reported: the absolute peak and
the peak minus the after-imports baseline. A second fresh interpreter repeats the run under
``tracemalloc`` to split the Python/numpy allocations by phase (numpy reports its buffers to
tracemalloc), so the lead can see what the memory is.

    python benchmarks/bench_memory.py [--robot panda] [--duration 20] [--reference sinusoid]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from typing import Sequence

# This parent stays lean on purpose (no numpy, Pinocchio or package import): Linux carries
# ru_maxrss across fork + exec, so a child spawned by a large parent would start at the
# parent's size. The child also reports VmHWM from /proc, which belongs to its own image.

CHILD = r"""
import json, resource, sys, time
def rss():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # MiB
def hwm():
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return float(line.split()[1]) / 1024.0
    return float("nan")
out = {"start": rss()}
import numpy as np
from arbitrary_time.config import SimulationConfig
from arbitrary_time.simulation import build_simulator
out["imports"] = rss()
robot, reference, duration = sys.argv[1], sys.argv[2], float(sys.argv[3])
cfg = SimulationConfig(robot=robot, environment="joint_spring", reference=reference,
                       environment_params={"sign": "paper"},
                       duration=duration)
build_simulator(cfg.replace(duration=0.01)).run()
out["warm-up (10 ms run)"] = rss()
sim = build_simulator(cfg)
out["simulator built"] = rss()
t0 = time.perf_counter()
result = sim.run()
out["wall_s"] = time.perf_counter() - t0
out["after run"] = rss()
out["VmHWM"] = hwm()
out["status"] = result.status
out["result_mb"] = sum(a.nbytes for a in result.arrays.values()) / 2**20
out["samples"] = int(result.n_samples)
out["steps"] = int(sim.n_steps)
print(json.dumps(out))
"""

TRACE = r"""
import json, sys, tracemalloc
import numpy as np
from arbitrary_time.config import SimulationConfig
from arbitrary_time.simulation import REFERENCE_CHUNK, build_simulator
robot, reference, duration = sys.argv[1], sys.argv[2], float(sys.argv[3])
cfg = SimulationConfig(robot=robot, environment="joint_spring", reference=reference,
                       environment_params={"sign": "paper"},
                       duration=duration)
build_simulator(cfg.replace(duration=0.01)).run()
out = {}
tracemalloc.start()
sim = build_simulator(cfg)
cur, peak = tracemalloc.get_traced_memory()
out["build: held"], out["build: peak"] = cur / 2**20, peak / 2**20
tracemalloc.reset_peak()
result = sim.run()
cur2, peak2 = tracemalloc.get_traced_memory()
out["run: peak above build"] = (peak2 - cur) / 2**20
out["run: held after (result + buffers)"] = (cur2 - cur) / 2**20
chunk = np.arange(REFERENCE_CHUNK) * sim.h  # the times of one chunk, as the loop makes them
out["reference chunk (q_d, dq_d, ddq_d) + t"] = (sum(
    a.nbytes for a in sim.reference.sample(chunk)) + chunk.nbytes) / 2**20
print(json.dumps(out))
"""


def load_line() -> str:
    la = os.getloadavg()
    return (f"load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f} (1/5/15 min) on "
            f"{os.cpu_count()} cores")


def table(headers, rows) -> str:
    """Markdown pipe table (same layout as bench_step.table, without importing numpy)."""
    def fmt(c):
        return (f"{c:.2f}" if abs(c) < 100 else f"{c:.1f}") if isinstance(c, float) else str(c)
    cells = [[str(h) for h in headers]] + [[fmt(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    line = lambda r: "| " + " | ".join(c.rjust(w) for c, w in zip(r, widths)) + " |"  # noqa: E731
    sep = "|" + "|".join("-" * (w + 1) + ":" for w in widths) + "|"
    return "\n".join([line(cells[0]), sep] + [line(r) for r in cells[1:]])


def child(code: str, robot: str, reference: str, duration: float) -> dict:
    out = subprocess.run([sys.executable, "-c", code, robot, reference, str(duration)],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--reference", default="sinusoid")
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--target", type=float, default=300.0, help="MB (1e6 bytes)")
    args = ap.parse_args(argv)

    print(f"# bench_memory: {load_line()}")
    r = child(CHILD, args.robot, args.reference, args.duration)
    base = r["imports"]
    peak = r["after run"]
    print(f"# {args.robot}, {args.duration:g} s at h = 1e-4 ({r['steps']} steps), default "
          f"recording ({r['samples']} samples, arrays {r['result_mb']:.1f} MiB), status "
          f"{r['status']}, run {r['wall_s']:.2f} s\n")
    rows = [(k, r[k], r[k] - base) for k in ("start", "imports", "warm-up (10 ms run)",
                                               "simulator built", "after run")]
    print(table(["ru_maxrss after", "peak RSS [MiB]", "minus after-imports [MiB]"], rows))
    print()
    # The target's unit is ambiguous: both are shown; "met" is judged in MB = 1e6 bytes,
    # the stricter reading (300 MB = 286.1 MiB).
    mb = 2**20 / 1e6
    print(table(["measurement", "MiB", "MB (1e6 B)", "target [MB]", "met"], [
        ("absolute peak RSS (ru_maxrss)", peak, peak * mb, f"<= {args.target:g}",
         "yes" if peak * mb <= args.target else "NO"),
        ("absolute peak RSS (/proc VmHWM)", r["VmHWM"], r["VmHWM"] * mb, "", ""),
        ("peak minus after-imports", peak - base, (peak - base) * mb, f"<= {args.target:g}",
         "yes" if (peak - base) * mb <= args.target else "NO"),
    ]))
    t = child(TRACE, args.robot, args.reference, args.duration)
    print("\ntracemalloc, fresh process (Python + numpy allocations only):")
    print(table(["phase", "MiB"], list(t.items())))
    print(f"\n# {load_line()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
