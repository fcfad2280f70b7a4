"""How the cost grows with the number of joints: generated serial chains, n = 2, 7, 14, 28.

Each chain (``chains.py``: revolute joints with alternating z/y axes, 1.2 m and 6 kg in total)
is written as URDF to a temporary directory and loaded with ``arbitrary_time.load_robot(path)``.
For each n, in one process:

* the cost of one call of each Pinocchio function the step needs [µs] (mean of N calls, min of
  ``--repeats``), and the floor of one step, crba + C + G + 4 aba, measured as a loop;
* our full step: ``Simulator.run`` with environment joint_spring and the default sinusoid
  reference about the chain's home posture [µs per step], and its ratio to the floor.

    python benchmarks/bench_scaling.py [--repeats 5] [--duration 1]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import Sequence

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_step import (  # noqa: E402
    add_clock_option,
    config_for,
    floor_us,
    interleaved_min,
    load_line,
    ours_us,
    per_call_us,
    set_clock,
    table,
)
from chains import SIZES, write_chain  # noqa: E402

import arbitrary_time as at  # noqa: E402
from arbitrary_time.simulation import build_simulator  # noqa: E402


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--duration", type=float, default=1.0,
                    help="simulated seconds per run (h = 1e-4)")
    ap.add_argument("--sizes", type=int, nargs="*", default=list(SIZES))
    add_clock_option(ap)
    args = ap.parse_args(argv)
    set_clock(args.clock)

    print(f"# bench_scaling: {load_line()}")
    print(f"# per-call costs: mean of 20000 calls, min of {args.repeats}; full step: "
          f"{round(args.duration / 1e-4)} steps per run, min of {args.repeats}; "
          f"clock: {args.clock}\n")
    rows = []
    with tempfile.TemporaryDirectory(prefix="atc-chains-") as tmp:
        for n in args.sizes:
            path = write_chain(n, tmp)
            robot = at.load_robot(path)
            m = robot.model
            d = m.createData()
            q = robot.home() + 0.1
            v = np.full(m.nv, 0.1)
            tau = np.ones(m.nv)
            calls = {
                "crba": lambda: pin.crba(m, d, q),
                "C": lambda: pin.computeCoriolisMatrix(m, d, q, v),
                "G": lambda: pin.computeGeneralizedGravity(m, d, q),
                "aba": lambda: pin.aba(m, d, q, v, tau),
            }
            cost = {k: per_call_us(fn, 20000, args.repeats) for k, fn in calls.items()}
            sim = build_simulator(config_for(str(path), "sinusoid", args.duration), model=robot)
            sim.run()
            best = interleaved_min({"ours": lambda: ours_us(sim),
                                    "floor": lambda: floor_us(sim)}, args.repeats)
            rows.append((n, cost["crba"], cost["C"], cost["G"], cost["aba"],
                         cost["crba"] + cost["C"] + cost["G"] + 4 * cost["aba"],
                         best["floor"], best["ours"], best["ours"] / best["floor"],
                         best["ours"] - best["floor"]))
    print(table(["n", "crba [us]", "C [us]", "G [us]", "aba [us]", "sum crba+C+G+4aba [us]",
                 "floor loop [us/step]", "ours [us/step]", "ratio ours/floor",
                 "ours - floor [us]"], rows))
    print(f"\n# {load_line()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
