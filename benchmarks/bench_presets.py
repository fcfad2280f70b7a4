"""Per-step cost of each drive preset (issue #24), against ``ideal`` in the same process.

For each robot, ``Simulator.run`` of the joint-spring experiment under each preset of
:mod:`arbitrary_time.drive_presets`: µs per control step, µs per simulated millisecond
(a preset at 1 kHz takes ten plant steps per control step), and the ratio of the latter to
``ideal``'s. Minimum of ``--repeats`` interleaved runs, process CPU clock by default.

    python benchmarks/bench_presets.py [--repeats 3] [--duration 1]
"""

from __future__ import annotations

import argparse

from bench_step import (
    add_clock_option,
    config_for,
    interleaved_min,
    load_line,
    ours_us,
    set_clock,
    table,
)

from arbitrary_time.drive_presets import PRESETS
from arbitrary_time.simulation import build_simulator

ROBOTS = (("twolink", "paper"), ("panda", "sinusoid"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--duration", type=float, default=1.0)
    add_clock_option(ap)
    args = ap.parse_args()
    set_clock(args.clock)
    rows = []
    for robot, reference in ROBOTS:
        sims = {name: build_simulator(config_for(robot, reference, args.duration,
                                                 sensor={"preset": name}))
                for name in PRESETS}
        for sim in sims.values():
            sim.run()  # warm-up (compile)
        best = interleaved_min({name: (lambda s=sim: ours_us(s)) for name, sim in sims.items()},
                               args.repeats)
        per_ms = {name: best[name] / (sims[name].h * 1e3) for name in sims}
        for name in sims:
            rows.append((robot, name, sims[name].h * 1e3, best[name], per_ms[name],
                         per_ms[name] / per_ms["ideal"]))
    print(load_line())
    print(table(("robot", "preset", "control period [ms]", "us per control step",
                 "us per simulated ms", "ratio to ideal"), rows))


if __name__ == "__main__":
    main()
