"""Ours against what a user would otherwise assemble: MuJoCo as the plant plus the same
observer, admittance and controller written in plain Python + numpy.

"Theirs", per control step h = 1e-4:

* read (q, q̇) from MuJoCo, M, C, G from Pinocchio at that state (crba, computeCoriolisMatrix,
  computeGeneralizedGravity);
* the paper's observer (Eqs. 7-14, backward-difference ṗ), admittance (Eq. 2) and
  arbitrary-time SMC (Eq. 15) as straightforward numpy on whole vectors;
* record the same signals as ours at the same rate (one sample per ms);
* ``mujoco.mj_step`` with integrator RK4 and timestep h, the model compiled from the same URDF
  (visual/collision meshes, joint damping and the Panda's finger joints stripped to fixed, so
  the bodies and inertias are exactly Pinocchio's; gravity -9.81 z; contact, constraints and
  joint limits disabled). Two ways to apply the paper's joint spring:

  - ``held``: τ + τ_ext(q_k) in ``qfrc_applied``, held over the step (cheapest; the spring is
    then zero-order held, a slightly different plant);
  - ``stage``: τ in ``qfrc_applied`` and the spring added by a Python ``mjcb_passive``
    callback at each of RK4's four stages (the same plant as ours).

"Ours": ``Simulator.run`` on the same configuration (twolink: reference "paper", panda:
"sinusoid"; environment joint_spring). Ratio = ours / theirs (target ≤ 1.0). Every time is the
minimum of ``--repeats`` interleaved runs.

A second table: the per-step cost of ``Simulator.run`` with the MuJoCo plant
(``[plant] engine = "mujoco"``) against the same run with the Pinocchio plant (ratio = MuJoCo /
Pinocchio, same process, interleaved): the paper's 2-link experiment (joint spring added at
every RK4 stage by MuJoCo's passive callback), Panda and UR5 free (no contact) and pressing
on MuJoCo's contact (press_slide_release while pressing, μ = 0.5: MuJoCo's collision and
constraint solver, plus one mj_forward per step for the true τ_ext).

Checks printed under the table: MuJoCo's mass matrix and bias forces against Pinocchio's at a
random state, the numpy implementation run on a Pinocchio RK4 plant against ``Simulator.run``
(same algorithm: should agree to ~1e-12), and the MuJoCo runs' largest |q - q_ours|.

    python benchmarks/bench_mujoco.py [--repeats 5] [--duration 1] [--engine-only]
"""

from __future__ import annotations

import argparse
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Sequence

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_step import (  # noqa: E402
    add_clock_option,
    clock,
    config_for,
    interleaved_min,
    load_line,
    ours_us,
    set_clock,
    table,
)

from arbitrary_time.config import SimulationConfig  # noqa: E402
from arbitrary_time.simulation import Simulator, build_simulator  # noqa: E402

try:
    import mujoco
except ImportError as exc:  # the table rows are skipped, not the script
    mujoco = None
    MUJOCO_ERROR = str(exc)

ROBOTS = (("twolink", "paper"), ("panda", "sinusoid"))
# paper parameters (paper-notes §11)
T_O1 = T_O2 = 1.0
RHO_O1 = RHO_O2 = 1 / 3
BETA_OD, A_O, DELTA_OD, GAMMA_O, EPS_O, IOTA_O = 0.1, 0.999, 0.09, 470.0, 0.65, 1e-3
T_EC1 = T_EC2 = 1.5
RHO_EC1 = RHO_EC2 = 1 / 3
BAND = 1e-3
MD, CD, KD = 1.0, 20.0, 100.0
KE = 10.0


# --- the model, for MuJoCo -----------------------------------------------------------------
def mujoco_urdf(urdf_path: Path, fixed: Sequence[str]) -> str:
    """The URDF without what MuJoCo cannot read or Pinocchio ignores, ``fixed`` joints welded."""
    root = ET.parse(urdf_path).getroot()
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for e in link.findall(tag):
                link.remove(e)
    for joint in root.iter("joint"):
        for tag in ("dynamics", "safety_controller", "mimic", "calibration"):
            for e in joint.findall(tag):
                joint.remove(e)
        if joint.get("name") in fixed:  # Pinocchio locks these at 0 (their neutral)
            joint.set("type", "fixed")
            for tag in ("axis", "limit"):
                for e in joint.findall(tag):
                    joint.remove(e)
    for tag in ("transmission", "gazebo"):
        for e in root.findall(tag):
            root.remove(e)
    extra = ET.SubElement(root, "mujoco")
    ET.SubElement(extra, "compiler", discardvisual="true", balanceinertia="false")
    return ET.tostring(root, encoding="unicode")


def mujoco_model(sim: Simulator):
    robot = sim.model
    m = mujoco.MjModel.from_xml_string(mujoco_urdf(robot.urdf_path, robot.locked_joints))
    m.opt.timestep = sim.h
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    m.opt.gravity[:] = (0.0, 0.0, -robot.gravity)
    m.opt.disableflags |= (mujoco.mjtDisableBit.mjDSBL_CONTACT
                           | mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
                           | mujoco.mjtDisableBit.mjDSBL_LIMIT)
    m.dof_damping[:] = 0.0
    m.dof_armature[:] = 0.0
    m.dof_frictionloss[:] = 0.0
    names = tuple(m.joint(i).name for i in range(m.njnt))
    if names != robot.joint_names:
        raise RuntimeError(f"joint order differs: MuJoCo {names}, Pinocchio {robot.joint_names}")
    return m


def model_agreement(sim: Simulator, m) -> tuple[float, float]:
    """max |M_mj - M_pin| and max |bias_mj - (C q̇ + G)_pin| at a random state."""
    robot = sim.model
    rng = np.random.default_rng(0)
    q = robot.home() + rng.uniform(-0.5, 0.5, robot.nv)
    v = rng.uniform(-1, 1, robot.nv)
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = q, v
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    pd = robot.model.createData()
    return (float(np.abs(M - pin.crba(robot.model, pd, q)).max()),
            float(np.abs(d.qfrc_bias - pin.nonLinearEffects(robot.model, pd, q, v)).max()))


# --- plants ----------------------------------------------------------------------------------
class MujocoPlant:
    """mj_step RK4; the spring held (``held``) or evaluated per stage by mjcb_passive."""

    def __init__(self, m, qe: np.ndarray, mode: str) -> None:
        self.m, self.d, self.qe, self.mode = m, mujoco.MjData(m), qe, mode

    def reset(self, q0: np.ndarray, dq0: np.ndarray) -> None:
        mujoco.mj_resetData(self.m, self.d)
        self.d.qpos[:], self.d.qvel[:] = q0, dq0
        if self.mode == "stage":
            qe = self.qe

            def passive(m, d):
                d.qfrc_passive += KE * np.maximum(d.qpos - qe, 0.0)
            mujoco.set_mjcb_passive(passive)
        else:
            mujoco.set_mjcb_passive(None)

    def close(self) -> None:
        mujoco.set_mjcb_passive(None)


class PinocchioPlant:
    """Classical RK4 on Pinocchio's aba in numpy (for the correctness check only)."""

    def __init__(self, model: pin.Model, qe: np.ndarray, h: float) -> None:
        self.m, self.d, self.qe, self.h = model, model.createData(), qe, h

    def step(self, q, dq, tau):
        m, d, qe, h = self.m, self.d, self.qe, self.h

        def acc(qs, vs):
            return pin.aba(m, d, qs, vs, tau + KE * np.maximum(qs - qe, 0.0))
        a1 = acc(q, dq)
        v2 = dq + 0.5 * h * a1
        a2 = acc(q + 0.5 * h * dq, v2)
        v3 = dq + 0.5 * h * a2
        a3 = acc(q + 0.5 * h * v2, v3)
        v4 = dq + h * a3
        a4 = acc(q + h * v3, v4)
        return q + h / 6 * (dq + 2 * v2 + 2 * v3 + v4), dq + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)


# --- the paper step in plain Python + numpy ------------------------------------------------
def phi(x, T, rho):
    n = math.sqrt(x @ x)
    if n == 0.0:
        return np.zeros_like(x)
    nr = n ** rho
    return math.exp(nr) / (T * rho * nr) * x


def numpy_run(sim: Simulator, plant) -> dict[str, np.ndarray]:
    """The paper's closed loop, plain numpy, on ``plant``; returns the recorded signals."""
    robot = sim.model
    m, d = robot.model, robot.model.createData()
    crba, cor, grav = pin.crba, pin.computeCoriolisMatrix, pin.computeGeneralizedGravity
    h, n_steps, every, nv = sim.h, sim.n_steps, sim.record_every, robot.nv
    q_d, dq_d, ddq_d = sim.reference.sample(np.arange(n_steps) * h)  # t_k = k h
    qe = sim.environment.qe
    zeta = math.exp(BAND ** RHO_EC1) * BAND ** (1 - RHO_EC1) / (T_EC1 * RHO_EC1)
    k1, k2 = zeta * (2 - RHO_EC1) / BAND, zeta * (RHO_EC1 - 1) / BAND ** 2
    c_o = 1.0 / (T_EC1 * RHO_EC1)
    filt = 1.0 - math.exp(-h / IOTA_O)
    n_rec = (n_steps + every - 1) // every
    names = ("q", "dq", "tau_ext", "tau", "tau_ext_hat", "s_o", "e_vir", "u_bar", "q_r",
             "dq_r", "e1", "s_ec")
    rec = {k: np.zeros((n_rec, nv)) for k in names}
    rec["alpha_o"], rec["r_o"] = np.zeros((n_rec, 1)), np.zeros((n_rec, 1))

    q, dq = sim.q0.copy(), sim.dq0.copy()
    mj = isinstance(plant, MujocoPlant)
    if mj:
        plant.reset(q, dq)
        mdl, dat, held = plant.m, plant.d, plant.mode == "held"
        step = mujoco.mj_step
    M, C, G = crba(m, d, q), cor(m, d, q, dq), grav(m, d, q)
    xi = p_prev = M @ dq
    w_prev = C.T @ dq - G
    v_f, s_o, e_vir, u_bar = (np.zeros(nv) for _ in range(4))
    alpha = r_o = 0.0
    z, dz = np.zeros(nv), np.zeros(nv)
    tau = np.zeros(nv)
    j = 0
    for k in range(n_steps):
        M, C, G = crba(m, d, q), cor(m, d, q, dq), grav(m, d, q)
        tau_ext = KE * np.maximum(q - qe, 0.0)
        p = M @ dq
        w = C.T @ dq - G
        if k:
            tau_raw = (p - p_prev) / h - w_prev - tau
            xi = xi + h * (w_prev + tau - phi(e_vir, T_O1, RHO_O1) + v_f)
            e_vir = xi - p
            s_o = v_f - tau_raw
            u = -alpha * np.sign(s_o) - phi(s_o, T_O2, RHO_O2)
            u_bar = u_bar + filt * (u - u_bar)
            v_f = v_f + h * u
            delta = alpha - math.sqrt(u_bar @ u_bar) / A_O - EPS_O
            if abs(delta) > DELTA_OD:
                r_o += h * GAMMA_O * abs(delta)
            alpha = max(0.0, alpha - h * (BETA_OD + r_o) * np.sign(delta))
        p_prev, w_prev = p, w
        ddz = (-v_f - CD * dz - KD * z) / MD
        q_r, dq_r, ddq_r = q_d[k] + z, dq_d[k] + dz, ddq_d[k] + ddz
        z, dz = z + h * dz, dz + h * ddz
        e1, e2 = q - q_r, dq - dq_r
        a = np.abs(e1)
        ar = a ** RHO_EC1
        ex = np.exp(ar)
        out = a > BAND
        pe1 = np.where(out, c_o * ex * a ** (1 - RHO_EC1) * np.sign(e1), k1 * e1 + k2 * a * e1)
        with np.errstate(divide="ignore"):
            slope = np.where(out, c_o * ex * (RHO_EC1 + (1 - RHO_EC1) / ar), k1 + 2 * k2 * a)
        s_ec = e2 + pe1
        tau = C @ dq + G - v_f + M @ (ddq_r - slope * e2 - phi(s_ec, T_EC2, RHO_EC2))
        if not np.all(np.isfinite(tau)):
            raise FloatingPointError(f"diverged at step {k}")
        if k % every == 0:
            for name, value in (("q", q), ("dq", dq), ("tau_ext", tau_ext), ("tau", tau),
                                ("tau_ext_hat", v_f), ("s_o", s_o), ("e_vir", e_vir),
                                ("u_bar", u_bar), ("q_r", q_r), ("dq_r", dq_r), ("e1", e1),
                                ("s_ec", s_ec)):
                rec[name][j] = value
            rec["alpha_o"][j] = alpha
            rec["r_o"][j] = r_o
            j += 1
        if mj:
            dat.qfrc_applied[:] = tau + tau_ext if held else tau
            step(mdl, dat)
            q, dq = dat.qpos.copy(), dat.qvel.copy()
        else:
            q, dq = plant.step(q, dq, tau)
    if mj:
        plant.close()
    return rec


def mujoco_floor_us(sim: Simulator, m) -> float:
    """MuJoCo RK4 plus the Pinocchio M, C, G calls and nothing else [µs per step]: what
    theirs would cost with an infinitely fast controller (spring held, no callback).
    """
    robot = sim.model
    pm, pd = robot.model, robot.model.createData()
    crba, cor, grav = pin.crba, pin.computeCoriolisMatrix, pin.computeGeneralizedGravity
    d = mujoco.MjData(m)
    d.qpos[:] = sim.q0
    mujoco.set_mjcb_passive(None)
    tau = np.zeros(robot.nv)
    step = mujoco.mj_step
    t0 = clock()
    for _ in range(sim.n_steps):
        q, dq = d.qpos.copy(), d.qvel.copy()
        crba(pm, pd, q)
        cor(pm, pd, q, dq)
        grav(pm, pd, q)
        d.qfrc_applied[:] = tau
        step(m, d)
    return (clock() - t0) / sim.n_steps * 1e6


def numpy_us(sim: Simulator, plant) -> float:
    t0 = clock()
    numpy_run(sim, plant)
    return (clock() - t0) / sim.n_steps * 1e6


# --- the MuJoCo plant engine against the Pinocchio plant -----------------------------------
def engine_cases(duration: float) -> list[tuple[str, SimulationConfig]]:
    """(name, configuration with the Pinocchio plant) of each engine-cost row."""
    from arbitrary_time.model import load_robot
    from arbitrary_time.paper.experiments import paper_config
    from arbitrary_time.scenarios import (
        SURFACE_DAMPING,
        SURFACE_STIFFNESS,
        _tool_position,
        scenario_config,
    )

    cases = [("twolink, paper experiment (joint spring)", paper_config(duration))]
    for robot in ("panda", "ur5"):
        cases.append((f"{robot}, free space", SimulationConfig(
            robot=robot, environment="none", reference="sinusoid", duration=duration)))
        hold = scenario_config("push", robot)  # a task-space set-point at the home posture
        tool = _tool_position(load_robot(robot))
        plane = {"kind": "plane", "point": (tool + [0.0, 0.0, 1e-3]).tolist(),
                 "normal": [0.0, 0.0, 1.0], "stiffness": SURFACE_STIFFNESS,
                 "damping": SURFACE_DAMPING}  # the tool 1 mm deep from the start: pressing
        cases.append((f"{robot}, pressing (engine contact, mu = 0.5)", hold.replace(
            duration=duration, environment_params=plane)))
    return cases


def engine_plant(config: SimulationConfig) -> SimulationConfig:
    plant = {"engine": "mujoco"}
    if config.environment == "contact":
        plant["contact_friction"] = 0.5
    return config.replace(plant=plant)


def engine_rows(duration: float, repeats: int) -> list[tuple]:
    """(case, nv, Pinocchio plant [us/step], MuJoCo plant [us/step], ratio) rows."""
    rows = []
    for name, config in engine_cases(duration):
        sims = {"pinocchio": build_simulator(config),
                "mujoco": build_simulator(engine_plant(config))}
        best = interleaved_min({k: (lambda s=s: ours_us(s)) for k, s in sims.items()},
                               repeats)
        rows.append((name, sims["pinocchio"].model.nv, best["pinocchio"], best["mujoco"],
                     best["mujoco"] / best["pinocchio"]))
    return rows


ENGINE_HEADERS = ["run (h = 1e-4 s, RK4)", "nv", "Pinocchio plant [us/step]",
                  "MuJoCo plant [us/step]", "ratio MuJoCo / Pinocchio"]


# -------------------------------------------------------------------------------------------
def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--duration", type=float, default=1.0,
                    help="simulated seconds per run (h = 1e-4)")
    ap.add_argument("--engine-only", action="store_true",
                    help="only the MuJoCo plant engine against the Pinocchio plant")
    add_clock_option(ap)
    args = ap.parse_args(argv)
    set_clock(args.clock)

    print(f"# bench_mujoco: {load_line()}")
    if mujoco is None:
        print(f"# import mujoco failed ({MUJOCO_ERROR}): every MuJoCo row is skipped")
        return 0
    print(f"# mujoco {mujoco.__version__}; {round(args.duration / 1e-4)} steps per run, "
          f"min of {args.repeats} interleaved runs; clock: {args.clock}\n")
    if args.engine_only:
        print(table(ENGINE_HEADERS, engine_rows(args.duration, args.repeats)))
        print(f"\n# {load_line()}")
        return 0
    rows, checks = [], []
    for robot, reference in ROBOTS:
        sim = build_simulator(config_for(robot, reference, args.duration))
        ours = sim.run()
        m = mujoco_model(sim)
        qe = sim.environment.qe
        plants = {mode: MujocoPlant(m, qe, mode) for mode in ("held", "stage")}
        # correctness of "theirs": same algorithm on a Pinocchio RK4 plant, and the MuJoCo runs
        ref = numpy_run(sim, PinocchioPlant(sim.model.model, qe, sim.h))
        same = max(float(np.abs(ref[k] - ours[k]).max() / max(1.0, np.abs(ours[k]).max()))
                   for k in ref)
        dq_mj = {mode: float(np.abs(numpy_run(sim, p)["q"] - ours["q"]).max())
                 for mode, p in plants.items()}
        dm, db = model_agreement(sim, m)
        checks.append((robot, dm, db, same, dq_mj["held"], dq_mj["stage"]))

        fns = {"ours": lambda: ours_us(sim), "floor": lambda: mujoco_floor_us(sim, m)}
        fns.update({mode: (lambda p=p: numpy_us(sim, p)) for mode, p in plants.items()})
        best = interleaved_min(fns, args.repeats)
        for mode in ("held", "stage"):
            rows.append((robot, sim.model.nv, f"MuJoCo RK4, spring {mode}", best[mode],
                         best["ours"], best["ours"] / best[mode],
                         "yes" if best["ours"] <= best[mode] else "NO"))
        rows.append((robot, sim.model.nv, "MuJoCo RK4 + M, C, G only (no controller)",
                     best["floor"], best["ours"], best["ours"] / best["floor"], ""))
    print(table(["robot", "nv", "theirs: plant + numpy observer/controller",
                 "theirs [us/step]", "ours [us/step]", "ratio ours/theirs (<= 1.0)", "met"],
                rows))
    print("\nchecks (max abs differences; the numpy loop's relative to max(1, |signal|)):")
    print(table(["robot", "M mj-pin", "bias mj-pin", "numpy loop on pin RK4 vs ours (all signals)",
                 "q: MuJoCo held vs ours", "q: MuJoCo stage vs ours"], checks))
    print("\nthe MuJoCo plant engine ([plant] engine = \"mujoco\") against the Pinocchio plant:")
    print(table(ENGINE_HEADERS, engine_rows(args.duration, args.repeats)))
    print(f"\n# {load_line()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
