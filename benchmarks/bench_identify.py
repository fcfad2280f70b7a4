"""``identify`` on 30 s of Panda data at 1 kHz (target: under 30 s on 2 cores).

The log is the [plant] Panda (mass x1.2, 0.5 kg payload, b = 0.3, f_c = 0.5) driven along an
random Fourier excitation (within the limits, not optimized): τ by the plant's inverse
dynamics minus its friction, written as a CSV
(t, q.<joint>, tau.<joint>), so the benchmark needs no closed-loop run. Timed, minimum of
``--repeats``: the whole ``identify`` (read, filter, regressor, base parameters, weighted LS,
consistent fit) and ``write_identification`` (URDF check, figure). The baseline, in the same
process: evaluating Pinocchio's regressor alone at every kept sample (the work no
implementation can skip), so the ratio shows the overhead around it.

    python benchmarks/bench_identify.py [--duration 30] [--repeats 2]
"""

from __future__ import annotations

import argparse
import io
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from arbitrary_time.identification.excitation import Designer
from arbitrary_time.identification.identify import IdentifySettings, identify
from arbitrary_time.identification.outputs import write_identification
from arbitrary_time.identification.regressor import inertial_regressor
from arbitrary_time.model import load_robot
from arbitrary_time.plant_model import PlantParams, build_plant

PLANT = {"mass_scale": [1.2], "payload_mass": 0.5, "viscous_friction": [0.3],
         "coulomb_friction": [0.5]}


def write_log(path: Path, duration: float, rate: float) -> Path:
    model = load_robot("panda")
    designer = Designer(model, period=10.0, harmonics=5, samples=60, coulomb_velocity=1e-3)
    free = np.random.default_rng(0).normal(size=2 * model.nv * 4)
    traj = designer.trajectory(free)  # a random (not optimized) Fourier excitation
    plant, friction = build_plant(model, PlantParams.from_mapping(PLANT))
    t = np.arange(int(duration * rate) + 1) / rate
    q, dq, ddq = traj.sample(t)
    data = plant.model.createData()
    tau = np.array([pin.rnea(plant.model, data, q[k], dq[k], ddq[k]) for k in range(len(t))])
    tau -= friction.torque(dq)
    out = io.StringIO()
    names = model.joint_names
    out.write(",".join(["t", *(f"q.{n}" for n in names), *(f"tau.{n}" for n in names)]) + "\n")
    np.savetxt(out, np.column_stack([t, q, tau]), delimiter=",", fmt="%.17g")
    path.write_text(out.getvalue())
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=30.0, help="seconds of data")
    parser.add_argument("--rate", type=float, default=1000.0, help="sampling rate [Hz]")
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    model = load_robot("panda")
    with tempfile.TemporaryDirectory() as tmp:
        log = write_log(Path(tmp) / "panda.csv", args.duration, args.rate)
        identify(model, log, IdentifySettings(max_condition=1e9))  # imports, caches
        best, best_write = float("inf"), float("inf")
        for k in range(args.repeats):
            start = time.perf_counter()
            result = identify(model, log, IdentifySettings(max_condition=1e9))
            best = min(best, time.perf_counter() - start)
            start = time.perf_counter()
            write_identification(result, Path(tmp) / f"id{k}")
            best_write = min(best_write, time.perf_counter() - start)
        d = result.fit.data
        start = time.perf_counter()
        inertial_regressor(model, d.q, d.dq, d.ddq)
        baseline = time.perf_counter() - start
    print(f"identify: {args.duration:g} s of Panda data at {args.rate:g} Hz "
          f"({d.n_samples} samples kept, decimation {d.decimation})")
    print(f"  identify {best:.2f} s, write_identification {best_write:.2f} s, total "
          f"{best + best_write:.2f} s (target < 30 s)")
    print(f"  baseline: Pinocchio's regressor alone {baseline:.3f} s; identify / baseline "
          f"{best / max(baseline, 1e-9):.1f}")


if __name__ == "__main__":
    main()
