"""MuJoCo as the plant (extension): the runs behind ``docs/results/mujoco.md``.

1. The paper's 2-link experiment (Section IV) on the Pinocchio plant and on the MuJoCo plant
   (RK4 at h = 1e-4 s, the joint spring added at every stage): the verdicts of e1, s_ec and
   the force estimate, and the largest difference of the trajectories.
2. Free space on every registered arm: the plants alone (open loop, 0.2 s under a held
   0.9 G(q0)) and the closed loop (0.3 s, no contact).
3. press_slide_release on Panda and UR5 with MuJoCo's contact and friction mu = 0.5: the contact
   force against its 10 N target, the friction force while sliding, the force estimate
   against the torque MuJoCo applied (the settling claims of ``atc-sim paper``), beside the
   same task on the Pinocchio plant (frictionless Kelvin-Voigt plane).
4. The per-step cost of the MuJoCo plant against the Pinocchio plant
   (``benchmarks/bench_mujoco.py --engine-only``).

    python examples/mujoco_plant.py [--quick] [--out docs/results/mujoco.md]

``--quick`` halves the contact task's timeline and shortens the 2-link run to 3 s (a smoke
test; the page says so).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pinocchio as pin

from arbitrary_time import load_robot, metrics
from arbitrary_time.config import SimulationConfig
from arbitrary_time.environments import make_environment
from arbitrary_time.integrators import Plant
from arbitrary_time.mujoco_plant import MujocoPlant
from arbitrary_time.paper.contact import judged_window, normal_forces, settling_after_touch
from arbitrary_time.paper.experiments import paper_config
from arbitrary_time.plant_model import PlantParams
from arbitrary_time.plotting import contact as contact_figure
from arbitrary_time.provenance import provenance
from arbitrary_time.results import SimulationResult
from arbitrary_time.robots import ROBOTS
from arbitrary_time.scenarios import (
    FORCE_TOLERANCE,
    PRESS_PHASES,
    TARGET_FORCE,
    scenario_config,
)
from arbitrary_time.simulation import simulate, versions

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

MU = 0.5  # friction coefficient of the contact tasks
H = 1e-4  # [s]
CONTACT_ROBOTS = ("panda", "ur5")


def mujoco(config: SimulationConfig, **plant: Any) -> SimulationConfig:
    """``config`` with the MuJoCo plant."""
    return config.replace(plant={"engine": "mujoco", **plant})


def verdicts(result: SimulationResult) -> dict[str, dict[str, Any]]:
    """measure() of e1, s_ec and the force error."""
    return {q: metrics.measure(result, q) for q in ("e1", "s_ec", "force_error")}


def fmt(x: Any, spec: str = ".4g") -> str:
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "PASS" if x else "FAIL"
    return format(x, spec)


# --- 1 ---------------------------------------------------------------------------------------
def paper_section(duration: float) -> list[str]:
    cfg = paper_config(duration)
    a, b = simulate(cfg), simulate(mujoco(cfg))
    va, vb = verdicts(a), verdicts(b)
    lines = [f"## 1 The paper's 2-link experiment ({duration:g} s, h = {cfg.control_period:g} s)",
             "",
             "Section IV of the paper (q(0) = (3π/4, π/4), the joint spring as printed, the "
             "paper's gains); the MuJoCo plant is compiled from the same URDF and steps RK4 at "
             "h with the spring added at every stage (MuJoCo's passive callback).", "",
             "| claim | band | bound [s] | Pinocchio plant: settled [s] | verdict | "
             "MuJoCo plant: settled [s] | verdict | same verdict |",
             "|---|---:|---:|---:|---|---:|---|---|"]
    for q in va:
        x, y = va[q], vb[q]
        lines.append(f"| {q} | {x['band']:g} {x['unit']} | {fmt(x['bound_s'])} | "
                     f"{fmt(x['measured_s'])} | {fmt(x['pass'])} | {fmt(y['measured_s'])} | "
                     f"{fmt(y['pass'])} | {'yes' if x['pass'] == y['pass'] else 'NO'} |")
    dq = float(np.abs(a["q"] - b["q"]).max())
    dt = float(np.abs(a["tau_ext"] - b["tau_ext"]).max())
    dh = float(np.abs(a["tau_ext_hat"] - b["tau_ext_hat"]).max())
    lines += ["", f"Largest differences over the run: |q_pin − q_mj| = {dq:.2e} rad, "
              f"|τ_ext| {dt:.2e} N m, |τ̂_ext| {dh:.2e} N m (tolerance stated by the tests: "
              f"1e-10 rad over 0.5 s, `tests/test_mujoco_plant.py`)."]
    return lines


# --- 2 ---------------------------------------------------------------------------------------
def open_loop_difference(robot: str) -> float:
    """max |q_pin − q_mj| [rad] over 0.2 s from home + 0.3 rad under a held 0.9 G(q0)."""
    model = load_robot(robot)
    env = make_environment("none", model)
    ours = Plant(model, env, "rk4", H)
    theirs = MujocoPlant(model, env, "rk4", H, None, PlantParams(engine="mujoco"))
    q0 = model.integrate(model.home(), np.full(model.nv, 0.3))
    tau = 0.9 * pin.computeGeneralizedGravity(model.model, model.model.createData(), q0)
    qa, va, qb, vb = q0.copy(), np.zeros(model.nv), q0.copy(), np.zeros(model.nv)
    out, worst = np.zeros(model.nv), 0.0
    for k in range(2000):
        ours.step(k * H, qa, va, tau, 1)
        theirs.single_step(k * H, qb, vb, tau, H, (k + 1) * H, out)
        worst = max(worst, float(np.abs(model.difference(qa, qb)).max()))
    return worst


def free_space_section() -> list[str]:
    lines = ["## 2 Free space on every registered arm", "",
             "RK4 at h = 1e-4 s on both plants. *Open loop*: the plants alone, 0.2 s from the "
             "home posture + 0.3 rad under a held 0.9 G(q0) (the cross-check of the tests, "
             "tolerance 1e-12 rad). *Closed loop*: the default run (sinusoid, the paper's "
             "observer and controller, no contact) for 0.3 s.", "",
             "| robot | nv | open loop: max abs q difference [rad] | closed loop: max abs q "
             "difference [rad] |", "|---|---:|---:|---:|"]
    for robot in sorted(ROBOTS):
        cfg = SimulationConfig(robot=robot, environment="none", duration=0.3)
        closed = float(np.abs(simulate(cfg)["q"] - simulate(mujoco(cfg))["q"]).max())
        lines.append(f"| {robot} | {load_robot(robot).nv} | {open_loop_difference(robot):.1e} "
                     f"| {closed:.1e} |")
    lines += ["", "The plants agree to round-off. In closed loop the observer's sign term "
              "switches on differences of that size, so on some arms (the largest entries) "
              "the runs part by more than round-off: the closed loop, not the plant, "
              "amplifies them."]
    return lines


# --- 3 ---------------------------------------------------------------------------------------
def contact_numbers(result: SimulationResult, pace: float) -> dict[str, Any]:
    f, f_hat = normal_forces(result)
    win = judged_window(result, pace)
    ph = PRESS_PHASES.scaled(pace)
    t = result["t"]
    slide = (t >= ph.press + 0.1 * pace) & (t <= ph.slide - 0.1 * pace)
    out: dict[str, Any] = {
        "status": result.status,
        "force_dev": float(np.max(np.abs(f[win] - TARGET_FORCE))),
        "force_mean": float(f[win].mean()),
        "v": verdicts(result),
        "after_touch": settling_after_touch(result),
        "wrench_err": float(np.linalg.norm(result["f_hat"][:, :3] - result["f_ext"],
                                           axis=1)[win & ~metrics.switch_mask(result)].max()),
    }
    if "f_tangent" in result:
        ft = np.linalg.norm(result["f_tangent"], axis=1)
        out["friction"] = float(ft[slide].mean())
        out["friction_ratio"] = float((ft[slide] / result["f_normal"][slide, 0]).mean())
    return out


def contact_section(pace: float, figures: Path) -> list[str]:
    ph = PRESS_PHASES.scaled(pace)
    a, b = ph.judged_window()
    lines = [f"## 3 press_slide_release with MuJoCo's contact and friction μ = {MU:g}", "",
             f"The scenario of `atc-sim run --scenario press_slide_release` (pace {pace:g}: "
             f"approach until {ph.approach:g} s, press, slide 8 cm from {ph.press:g} to "
             f"{ph.slide:g} s, hold, lift at {ph.hold:g} s). MuJoCo plant: the plane in "
             f"MuJoCo's scene, K = 10 kN/m and C = 100 N s/m mapped to solref/solimp "
             f"(docs/paper-notes.md §15), the tool a 1 mm sphere at the TCP, μ = {MU:g}; the "
             f"true τ_ext is MuJoCo's contact force through the contact Jacobian. Pinocchio "
             f"plant: the frictionless Kelvin–Voigt plane of the scenario. Claims as in "
             f"`atc-sim paper`: the contact force within {FORCE_TOLERANCE * TARGET_FORCE:g} N "
             f"of {TARGET_FORCE:g} N over [{a:g}, {b:g}] s; e1, s_ec and the force estimate "
             f"(‖τ̂_ext − τ_ext‖ ≤ 1e-2 N m outside 20 ms after each contact switch) within "
             f"their designed bounds.", "",
             "| robot | plant | max abs(f_n − 10 N) [N] | contact force | mean f_n [N] | "
             "friction ‖f_t‖ while sliding [N] (‖f_t‖/f_n) | force estimate: settled [s] / "
             "bound [s] | verdict | e1 | s_ec | max ‖F̂ − f‖ in window [N] |",
             "|---|---|---:|---|---:|---:|---:|---|---|---|---:|"]
    links = []
    for robot in CONTACT_ROBOTS:
        cfg = scenario_config("press_slide_release", robot, pace)
        runs = {"Pinocchio": simulate(cfg),
                f"MuJoCo μ = {MU:g}": simulate(mujoco(cfg, contact_friction=MU))}
        for plant, result in runs.items():
            n = contact_numbers(result, pace)
            fe = n["v"]["force_error"]
            friction = (f"{n['friction']:.3f} ({n['friction_ratio']:.3f})"
                        if "friction" in n else "0 (frictionless)")
            ok = n["force_dev"] <= FORCE_TOLERANCE * TARGET_FORCE
            lines.append(
                f"| {robot} | {plant} | {n['force_dev']:.4f} | {fmt(ok)} | "
                f"{n['force_mean']:.4f} | {friction} | {fmt(fe['measured_s'])} / "
                f"{fmt(fe['bound_s'])} | {fmt(fe['pass'])} | {fmt(n['v']['e1']['pass'])} | "
                f"{fmt(n['v']['s_ec']['pass'])} | {n['wrench_err']:.4f} |")
            if "f_tangent" in result:
                path = figures / f"{robot}_press_slide_release_contact.png"
                contact_figure(result).savefig(path, dpi=90)
                links.append(f"![{robot}: MuJoCo's contact forces](mujoco/{path.name})")
    lines += [""] + links + [""]
    lines += ["The figures are `atc-sim plot`'s *contact* figure of the MuJoCo runs (the "
              "normal force and the friction force); the replay (`atc-sim replay`) draws the "
              "friction force as its own arrow beside the true and estimated contact "
              "forces."]
    return lines


# --- 4 ---------------------------------------------------------------------------------------
def cost_section(duration: float, repeats: int) -> list[str]:
    from bench_mujoco import ENGINE_HEADERS, engine_rows
    from bench_step import table

    rows = engine_rows(duration, repeats)
    return ["## 4 Per-step cost", "",
            f"`python benchmarks/bench_mujoco.py --engine-only --duration {duration:g} "
            f"--repeats {repeats}` (process CPU time per control step of `Simulator.run`, "
            f"minimum of interleaved runs in this process; the machine is shared, so the "
            f"ratios are the result, not the absolute numbers):", "", table(ENGINE_HEADERS, rows)]


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs (smoke test)")
    ap.add_argument("--out", default=str(ROOT / "docs" / "results" / "mujoco.md"))
    args = ap.parse_args(argv)
    out = Path(args.out)
    figures = out.parent / "mujoco"
    figures.mkdir(parents=True, exist_ok=True)
    start = time.time()
    origin = provenance()
    v = versions()
    import mujoco as mj

    pace = 0.5 if args.quick else 1.0
    body = (paper_section(3.0 if args.quick else 10.0) + [""] + free_space_section() + [""]
            + contact_section(pace, figures) + [""]
            + cost_section(0.2 if args.quick else 0.5, 2 if args.quick else 3))
    head = ["# MuJoCo as the plant (extension)", "",
            f"Generated by `python examples/mujoco_plant.py{' --quick' if args.quick else ''}` "
            f"({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, git "
            f"{origin.get('git_revision') or 'unknown'}; mujoco {mj.__version__}, pinocchio "
            f"{v['pinocchio']}, numpy {v['numpy']}, Python {v['python']}; "
            f"{time.time() - start:.0f} s). Do not edit by hand.", ""]
    if args.quick:
        head += ["**Quick variant** (shortened runs): not the reference numbers.", ""]
    out.write_text("\n".join(head + body) + "\n", encoding="utf-8")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
