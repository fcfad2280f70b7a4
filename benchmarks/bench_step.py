"""Cost of the full paper step against the Pinocchio calls it cannot avoid.

For each robot, in one process:

* ours: ``Simulator.run`` of ``SimulationConfig(robot, environment="joint_spring",
  reference="paper" (twolink) / "sinusoid" (panda))``: observer + admittance + arbitrary-time
  SMC + RK4 plant + divergence check + recording, per control step [µs];
* Pinocchio floor: a bare Python loop over the same number of steps that makes only the
  Pinocchio calls one step needs (crba, computeCoriolisMatrix, computeGeneralizedGravity once
  and aba four times) on the same robot;
* ratio = ours / floor (targets: panda ≤ 2, twolink ≤ 3).

Then the paper's 2-link experiment (q0 = (3π/4, π/4), 20 s at h = 1e-4 = 200,000 steps; target
≤ 2 s): ``Simulator.run`` alone, ``simulate()`` including the model load and reference
sampling, and a fresh interpreter that imports the package and calls ``simulate()`` (numba's
cache is warm on disk; the first ever run also compiles).

Each number is the minimum of ``--repeats`` runs, interleaved so that load changes hit both
sides alike. The load average is printed next to the results: the machine may be shared.
``--breakdown`` (default on) times each call of the loop body in isolation; ``--profile`` runs
pyinstrument (or cProfile) over one run of each robot.

    python benchmarks/bench_step.py [--repeats 5] [--duration 2] [--no-paper] [--profile]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from typing import Callable, Sequence

import numpy as np
import pinocchio as pin

from arbitrary_time.config import SimulationConfig
from arbitrary_time.model import DynamicsTerms
from arbitrary_time.simulation import Simulator, build_simulator

ROBOTS = (("twolink", "paper", 3.0), ("panda", "sinusoid", 2.0))  # (robot, reference, target)
PAPER_Q0 = (3 * math.pi / 4, math.pi / 4)

# Per-step timings use the process CPU clock by default: on a shared machine it leaves out the
# time this process waits for a core (a descheduled wall-clock run can be 2x slower), while
# cache and frequency effects still show. ``--clock wall`` switches to time.perf_counter.
CLOCKS = {"cpu": time.process_time, "wall": time.perf_counter}
_clock = [time.process_time]


def set_clock(name: str) -> None:
    """Select the timer of ours_us / floor_us / per_call_us ("cpu" or "wall")."""
    _clock[0] = CLOCKS[name]


def clock() -> float:
    return _clock[0]()


def add_clock_option(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--clock", choices=tuple(CLOCKS), default="cpu",
                    help="timer for per-step costs: process CPU time (default) or wall time")


# --- shared helpers (the other benchmarks import these) ------------------------------------
def load_line() -> str:
    """The machine load, to print next to every table."""
    la = os.getloadavg()
    return (f"load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f} (1/5/15 min) on "
            f"{os.cpu_count()} cores; {platform.python_implementation()} "
            f"{platform.python_version()}, pinocchio {pin.__version__}, numpy {np.__version__}")


def table(headers: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """A plain-text table (Markdown pipe syntax, so it pastes into the README)."""
    cells = [[str(h) for h in headers]] + [[_fmt(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    line = lambda r: "| " + " | ".join(c.rjust(w) for c, w in zip(r, widths)) + " |"  # noqa: E731
    sep = "|" + "|".join("-" * (w + 1) + ":" for w in widths) + "|"
    return "\n".join([line(cells[0]), sep] + [line(r) for r in cells[1:]])


def _fmt(c: object) -> str:
    if isinstance(c, float):
        if c == 0 or 0.01 <= abs(c) < 1e5:
            return f"{c:.2f}" if abs(c) < 100 else f"{c:.1f}"
        return f"{c:.3g}"
    return str(c)


def interleaved_min(fns: dict[str, Callable[[], float]], repeats: int) -> dict[str, float]:
    """Minimum over ``repeats`` rounds of each timing function, run in turn every round."""
    best = {k: math.inf for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            best[k] = min(best[k], fn())
    return best


def config_for(robot: str, reference: str, duration: float, **kw) -> SimulationConfig:
    return SimulationConfig(robot=robot, environment="joint_spring", reference=reference,
                            environment_params={"sign": "paper"},
                            duration=duration, **kw)


def ours_us(sim: Simulator) -> float:
    """One ``Simulator.run`` [µs per control step]."""
    t0 = clock()
    result = sim.run()
    dt = clock() - t0
    assert result.status == "completed"
    return dt / sim.n_steps * 1e6


def floor_us(sim: Simulator) -> float:
    """The bare Pinocchio calls of one step (crba, C, G + 4 aba), same robot and step count
    [µs per step]. Two Data objects, like the simulator (dynamics terms and plant).
    """
    m = sim.model.model
    d, d_plant = m.createData(), m.createData()
    q = np.array(sim.q0, dtype=float)
    v = np.full(m.nv, 0.1)
    tau = np.ones(m.nv)
    crba, cor, grav, aba = (pin.crba, pin.computeCoriolisMatrix, pin.computeGeneralizedGravity,
                            pin.aba)
    n = sim.n_steps
    t0 = clock()
    for _ in range(n):
        crba(m, d, q)
        cor(m, d, q, v)
        grav(m, d, q)
        aba(m, d_plant, q, v, tau)
        aba(m, d_plant, q, v, tau)
        aba(m, d_plant, q, v, tau)
        aba(m, d_plant, q, v, tau)
    return (clock() - t0) / n * 1e6


def per_call_us(fn: Callable[[], object], n: int, repeats: int = 5) -> float:
    """Minimum over repeats of the mean cost of ``fn()`` over n calls [µs]."""
    best = math.inf
    for _ in range(repeats):
        t0 = clock()
        for _ in range(n):
            fn()
        best = min(best, (clock() - t0) / n)
    return best * 1e6


def breakdown(sim: Simulator, n: int = 20000) -> list[tuple[str, float]]:
    """Cost of each call of the loop body in isolation [µs], at the state a run ended in."""
    sim.run()
    model, obs, adm, ctrl, env, plant = (sim.model, sim.observer, sim.admittance,
                                         sim.controller, sim.environment, sim.plant)
    saved = [b.signals.data.copy() for b in (obs, adm, ctrl)]
    q, dq = sim.sim["q"].copy(), sim.sim["dq"].copy()
    tau, text = ctrl.tau.copy(), np.zeros(model.nv)
    M, C, G = model.compute_mcg(q, dq)
    terms = DynamicsTerms(q, dq, M, C, G)
    signals = (sim.sim, obs.signals, adm.signals, ctrl.signals, env.signals)
    sources = [sig.data for sig in signals]
    columns = [sig.recorded_columns() for sig in signals]
    records = [np.zeros((1, c.size)) for c in columns]
    check = (sim.sim.data, obs.signals.data, adm.signals.data, ctrl.signals.data)
    q_d, dq_d, ddq_d = sim.reference.sample(np.zeros(1))  # the reference at t = 0

    from arbitrary_time.simulation import DIVERGENCE_LIMIT, _first_bad, _record

    def record() -> None:
        _record(tuple(sources), tuple(columns), tuple(records), 0)

    qp, vp = q.copy(), dq.copy()
    rows = [
        ("model.compute_mcg (crba + C + G)", per_call_us(lambda: model.compute_mcg(q, dq), n)),
        ("DynamicsTerms(...)", per_call_us(lambda: DynamicsTerms(q, dq, M, C, G), n)),
        ("environment.torque", per_call_us(lambda: env.torque(0.0, q, dq, text), n)),
        ("observer.update", per_call_us(lambda: obs.update(q, dq, tau, terms), n)),
        ("admittance.update", per_call_us(
            lambda: adm.update(q_d[0], dq_d[0], ddq_d[0], obs.tau_ext_hat), n)),
        ("controller.update", per_call_us(
            lambda: ctrl.update(q, dq, adm.q_r, adm.dq_r, adm.ddq_r, obs.tau_ext_hat, terms),
            n)),
        ("_first_bad (divergence check)",
         per_call_us(lambda: _first_bad(check, DIVERGENCE_LIMIT), n)),
        (f"recording (5 row gathers, 1 step in {sim.record_every}; amortized)",
         per_call_us(record, n) / sim.record_every),
        ("plant.step (RK4, 4 aba)", per_call_us(lambda: plant.step(0.0, qp, vp, tau, 1), n)),
    ]
    for b, s in zip((obs, adm, ctrl), saved):
        b.signals.data[:] = s
    return rows


def _noop(*args) -> None:
    return None


def _no_divergence(*args) -> tuple[int, int]:
    return -1, -1


#: each part of the loop and how to leave it out of ``Simulator.run``: (object, attribute,
#: stand-in). Instance attributes are read by the loop when it starts; module functions at
#: every call.
def _ablations(sim: Simulator) -> dict[str, list[tuple[object, str, Callable]]]:
    import arbitrary_time.simulation as simulation

    return {
        "observer": [(sim.observer, "step", _noop)],
        "admittance": [(sim.admittance, "step", _noop)],
        "controller": [(sim.controller, "step", _noop)],
        "check": [(simulation, "_first_bad", _no_divergence)],
        "recording": [(simulation, "_record", _noop)],
        "plant (RK4 with the environment)": [(sim.plant, "single_step", _noop),
                                             (sim.plant, "step", _noop)],
    }


def ablated_us(sim: Simulator, patches: Sequence[tuple[object, str, Callable]]) -> float:
    """``Simulator.run`` with some parts replaced by no-op stand-ins [µs per step].

    Leaving a part out and taking the difference gives its marginal cost inside the loop
    (minus a Python no-op call, ~0.05 µs), larger than the same call timed alone (caches,
    branch predictors). The loop itself is the simulator's: nothing is copied here.
    """
    saved = [(obj, attr, obj.__dict__.get(attr) if attr in vars(obj) else None)
             for obj, attr, _ in patches]
    try:
        for obj, attr, stand_in in patches:
            setattr(obj, attr, stand_in)
        t0 = clock()
        sim.run()
        return (clock() - t0) / sim.n_steps * 1e6
    finally:
        for obj, attr, old in saved:
            if old is None:
                delattr(obj, attr)  # back to the class attribute (a bound method)
            else:
                setattr(obj, attr, old)


def ablation(sim: Simulator, repeats: int) -> list[tuple[str, float, object]]:
    """(variant, µs per step, marginal µs) for the full run and each part left out.

    A run without its controller (the arm falls) or without its plant (the state frozen
    while the torque acts) leaves the physics and grows without bound, which the divergence
    check would stop; so every variant but the full run also leaves the check out, and each
    part's marginal cost is taken against the run without the check.
    """
    parts = _ablations(sim)
    check = parts.pop("check")
    fns: dict[str, Callable[[], float]] = {"Simulator.run": lambda: ablated_us(sim, ()),
                                           "without check": lambda: ablated_us(sim, check)}
    fns.update({f"without check and {p}": (lambda ps=ps: ablated_us(sim, check + ps))
                for p, ps in parts.items()})
    best = interleaved_min(fns, repeats)
    full, unchecked = best["Simulator.run"], best["without check"]
    return [(k, v, "(reference)" if k == "Simulator.run"
             else full - v if k == "without check" else unchecked - v)
            for k, v in best.items()]


def cold_paper_run(duration: float) -> dict:
    """A fresh interpreter: import + simulate() the paper experiment; times inside it [s]."""
    code = f"""
import json, math, time
t0 = time.perf_counter()
from arbitrary_time.config import SimulationConfig
from arbitrary_time.simulation import simulate
t1 = time.perf_counter()
r = simulate(SimulationConfig(robot="twolink", environment="joint_spring", reference="paper",
                              environment_params={{"sign": "paper"}},
                              q0=(3 * math.pi / 4, math.pi / 4), duration={duration!r}))
t2 = time.perf_counter()
print(json.dumps({{"import": t1 - t0, "simulate": t2 - t1, "status": r.status,
                  "run_reported": r.metadata["wall_time_s"]}}))
"""
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    info = json.loads(out.stdout.strip().splitlines()[-1])
    info["process"] = time.perf_counter() - t0
    return info


def profile(sim: Simulator, use_pyinstrument: bool = False) -> str:
    """Profile one run with cProfile (or pyinstrument, falling back to cProfile)."""
    try:
        if not use_pyinstrument:
            raise ImportError
        from pyinstrument import Profiler
    except ImportError:
        import cProfile
        import io
        import pstats

        pr = cProfile.Profile()
        pr.enable()
        sim.run()
        pr.disable()
        buf = io.StringIO()
        pstats.Stats(pr, stream=buf).sort_stats("tottime").print_stats(22)
        return buf.getvalue()
    prof = Profiler(interval=1e-4)
    prof.start()
    sim.run()
    prof.stop()
    return prof.output_text(unicode=False, color=False, show_all=False)


# -------------------------------------------------------------------------------------------
def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5, help="runs per measurement (min taken)")
    ap.add_argument("--duration", type=float, default=2.0,
                    help="simulated seconds per step measurement (h = 1e-4)")
    ap.add_argument("--paper-duration", type=float, default=20.0)
    ap.add_argument("--no-paper", action="store_true", help="skip the 20 s paper experiment")
    ap.add_argument("--no-breakdown", action="store_true")
    ap.add_argument("--profile", action="store_true",
                    help="print a cProfile of one run of each robot")
    ap.add_argument("--pyinstrument", action="store_true",
                    help="profile with pyinstrument instead (it misattributes numba frames)")
    add_clock_option(ap)
    args = ap.parse_args(argv)
    set_clock(args.clock)

    print(f"# bench_step: {load_line()}")
    print(f"# {args.repeats} repeats, min taken; {args.duration:g} s simulated "
          f"= {round(args.duration / 1e-4)} steps per run; clock: {args.clock}\n")
    rows, sims = [], {}
    for robot, reference, target in ROBOTS:
        sim = build_simulator(config_for(robot, reference, args.duration))
        sims[robot] = sim
        sim.run()  # warm-up: numba cache load, first-touch of the buffers
        floor_us(sim)
        best = interleaved_min({"ours": lambda: ours_us(sim), "floor": lambda: floor_us(sim)},
                               args.repeats)
        ratio = best["ours"] / best["floor"]
        rows.append((robot, sim.model.nv, sim.n_steps, best["floor"], best["ours"], ratio,
                     f"<= {target:g}", "yes" if ratio <= target else "NO"))
    print(table(["robot", "nv", "steps", "Pinocchio floor [us/step]", "ours [us/step]",
                 "ratio", "target", "met"], rows))
    print(f"\n# {load_line()}")

    if not args.no_breakdown:
        for (robot, sim), row in zip(sims.items(), rows):
            parts = breakdown(sim)
            total = sum(v for _, v in parts)
            step = row[4]
            parts.append(("unaccounted: step - sum (in-loop costs exceed isolated ones)",
                          step - total))
            print(f"\n## loop body of {robot}, each call timed alone [us per step] "
                  f"(step {step:.2f} us as measured above)")
            print(table(["call", "us", "share of step"],
                        [(k, v, f"{100 * v / step:.0f} %") for k, v in parts]))

        for robot, sim in sims.items():
            rows_a = ablation(sim, args.repeats)
            print(f"\n## {robot}: marginal cost of each part inside the loop [us per step] "
                  f"(Simulator.run with the part replaced by a no-op; min of {args.repeats})")
            print(table(["variant", "us/step", "marginal (check: full - variant; others: "
                         "without check - variant)"], rows_a))

    if not args.no_paper:
        dur = args.paper_duration
        cfg = config_for("twolink", "paper", dur, q0=PAPER_Q0)
        from arbitrary_time.simulation import simulate

        def run_only() -> float:
            sim = build_simulator(cfg)
            t0, c0 = time.perf_counter(), time.process_time()
            r = sim.run()
            assert r.status == "completed"
            cpu_run.append(time.process_time() - c0)
            return time.perf_counter() - t0

        cpu_run: list[float] = []

        def end_to_end() -> float:
            t0 = time.perf_counter()
            simulate(cfg)
            return time.perf_counter() - t0

        n_paper = max(1, args.repeats - 2)
        best = interleaved_min({"run": run_only, "simulate": end_to_end}, n_paper)
        cold = min((cold_paper_run(dur) for _ in range(n_paper)), key=lambda c: c["process"])
        steps = round(dur / 1e-4)
        print(f"\n## paper 2-link experiment: q0 = (3pi/4, pi/4), {dur:g} s at h = 1e-4 "
              f"({steps} steps), min of {n_paper}")
        print(table(["measurement", "wall [s]", "us/step", "target [s]", "met"], [
            ("Simulator.run", best["run"], best["run"] / steps * 1e6,
             "<= 2" if dur == 20 else "(20 s only)",
             ("yes" if best["run"] <= 2 else "NO") if dur == 20 else ""),
            ("Simulator.run, CPU time", min(cpu_run), min(cpu_run) / steps * 1e6, "", ""),
            ("simulate() (load + sample + run)", best["simulate"],
             best["simulate"] / steps * 1e6, "", ""),
            ("fresh process: import", cold["import"], "", "", ""),
            ("fresh process: simulate()", cold["simulate"], cold["simulate"] / steps * 1e6,
             "", ""),
            ("fresh process: whole interpreter", cold["process"], "", "", ""),
        ]))
        print(f"\n# {load_line()}")

    if args.profile or args.pyinstrument:
        for robot, sim in sims.items():
            print(f"\n## profile of one {robot} run ({sim.n_steps} steps)\n")
            print(profile(sim, args.pyinstrument))
    return 0


if __name__ == "__main__":
    sys.exit(main())
