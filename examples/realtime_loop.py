"""The control step on a clock: the blocks alone at 1 kHz against a recorded stream (issue #24).

First a `drive_1khz` run of the paper's 2-link experiment is simulated and its plant state
recorded at every control period (the "robot"). Then the blocks a robot's driver would call
run alone, paced by a 1 ms clock: the sensor chain (encoder, velocity), M, C, G, the force
observer, the admittance model and the controller -- no plant. For each period the compute
time is measured (``time.perf_counter_ns``) and a period whose compute ends after its
deadline is a miss (late wake-ups of the operating system count: that is what the robot
sees); the loop then waits for the next tick (sleep, then a short spin). Overruns, periods
whose compute alone exceeds the period, are counted apart.

Run: ``python examples/realtime_loop.py [--seconds 5] [--period 1e-3] [--robot twolink]``.
Prints median, p99, p99.9 and worst compute time and the deadline misses. On a shared or
non-real-time machine the tail is the operating system's, not the blocks': report the
machine with the numbers.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np

from arbitrary_time import load_config_file, simulate
from arbitrary_time.sensors import Sensor
from arbitrary_time.simulation import build_simulator

HERE = Path(__file__).resolve().parent


def record_stream(config):
    """The plant's true q, q̇ at every control period of a simulated run."""
    result = simulate(config.replace(record_every=1))
    return result["q"], result["dq"]


def run_on_clock(config, q_stream, dq_stream, period: float) -> tuple[np.ndarray, int]:
    """Compute times [s] of every period and the number of deadline misses."""
    sim = build_simulator(config)
    model, obs, ctrl, adm = sim.model, sim.observer, sim.controller, sim.admittance
    n = len(q_stream)
    q_m, dq_m = np.zeros(model.nq), np.zeros(model.nv)
    sensor = Sensor(sim.sensor_params, model, sim.h, config.seed, q_m, dq_m)
    times = np.linspace(0.0, (n - 1) * sim.h, n)
    q_d, dq_d, ddq_d = sim.reference.sample(times)
    tau_hat = obs.tau_ext_hat
    sensor.measure(0, q_stream[0], dq_stream[0])
    sim._reset(q_m, dq_m)  # the blocks' start, as the simulator does it
    compute = np.zeros(n)
    misses = 0
    tick = time.perf_counter_ns()
    step_ns = int(round(period * 1e9))
    for k in range(n):
        start = time.perf_counter_ns()
        if k:
            sensor.measure(k, q_stream[k], dq_stream[k])
        M, C, G = model.compute_mcg(q_m, dq_m)
        if k:
            obs.step(q_m, dq_m, ctrl.tau, M, C, G, None)
        adm.step(q_d[k], dq_d[k], ddq_d[k], tau_hat)
        ctrl.step(q_m, dq_m, adm.q_r, adm.dq_r, adm.ddq_r, tau_hat, M, C, G)
        end = time.perf_counter_ns()
        compute[k] = (end - start) * 1e-9
        tick += step_ns
        if end > tick:
            misses += 1
            tick = end  # the late period restarts the clock (no burst of catch-up steps)
        else:
            wait = tick - time.perf_counter_ns()
            if wait > 200_000:
                time.sleep((wait - 150_000) * 1e-9)
            while time.perf_counter_ns() < tick:
                pass
    return compute, misses


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--period", type=float, default=1e-3)
    parser.add_argument("--robot", default="twolink")
    args = parser.parse_args()
    base = load_config_file(HERE / "paper_setting.toml")
    if args.robot != "twolink":
        base = base.replace(robot=args.robot, reference="sinusoid", q0=(),
                            environment_params={"sign": "restoring"})
    config = base.replace(duration=args.seconds, sensor={"preset": "drive_1khz"})
    q_stream, dq_stream = record_stream(config)
    run_on_clock(config, q_stream[:200], dq_stream[:200], args.period)  # warm-up (JIT)
    compute, misses = run_on_clock(config, q_stream, dq_stream, args.period)
    us = compute * 1e6
    print(f"{args.robot}, drive_1khz blocks, {len(us)} periods of {args.period * 1e3:g} ms on "
          f"{platform.processor() or platform.machine()} ({os.cpu_count()} cores, load "
          f"{os.getloadavg()[0]:.2f}):")
    print(f"  compute per period: median {np.median(us):.1f} us, p99 "
          f"{np.percentile(us, 99):.1f} us, p99.9 {np.percentile(us, 99.9):.1f} us, worst "
          f"{us.max():.1f} us")
    overruns = int(np.sum(compute > args.period))
    print(f"  deadline misses: {misses} of {len(us)} (compute alone over the period: "
          f"{overruns})")


if __name__ == "__main__":
    main()
