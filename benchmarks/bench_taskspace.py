"""Cost of the task-space admittance against the joint-space one, per control step.

For panda and ur5, in one process, ``Simulator.run`` in free space (environment ``none``) with

* joint: the default joint-space admittance (Eq. 2), sinusoid reference;
* task: the task-space admittance on the in-loop wrench estimate, ``circle`` reference
  (wrench estimate + two Pinocchio kinematics passes + the compiled DLS step);
* press: the ``press_slide_release`` scenario's first seconds (task admittance and the plane
  contact, whose Python environment is evaluated at every RK4 stage).

Each number is the minimum over ``--repeats`` interleaved runs (process CPU time per control
step); ratio = task / joint.

    python benchmarks/bench_taskspace.py [--repeats 3] [--duration 0.5]
"""

from __future__ import annotations

import argparse
import os
import time

from arbitrary_time.config import SimulationConfig
from arbitrary_time.scenarios import scenario_config
from arbitrary_time.simulation import build_simulator


def per_step_us(config: SimulationConfig) -> float:
    sim = build_simulator(config)
    start = time.process_time()
    sim.run()
    return 1e6 * (time.process_time() - start) / sim.n_steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--duration", type=float, default=0.5, help="simulated seconds per run")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}; {args.repeats} repeats of "
          f"{args.duration:g} s at h = 1e-4 s")
    print(f"{'robot':8s} {'joint us':>9s} {'task us':>9s} {'ratio':>6s} {'press us':>9s}")
    for robot in ("panda", "ur5"):
        configs = {
            "joint": SimulationConfig(robot=robot, environment="none",
                                      duration=args.duration, initial_offset=0.0),
            "task": SimulationConfig(robot=robot, environment="none", reference="circle",
                                     admittance_model="task", duration=args.duration,
                                     initial_offset=0.0),
            "press": scenario_config("press_slide_release", robot).replace(
                duration=args.duration),
        }
        best = {k: float("inf") for k in configs}
        for k, c in configs.items():  # warm-up: numba caches, Pinocchio data
            per_step_us(c.replace(duration=0.01))
        for _ in range(args.repeats):
            for k, c in configs.items():
                best[k] = min(best[k], per_step_us(c))
        print(f"{robot:8s} {best['joint']:9.1f} {best['task']:9.1f} "
              f"{best['task'] / best['joint']:6.2f} {best['press']:9.1f}")


if __name__ == "__main__":
    main()
