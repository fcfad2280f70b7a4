"""Writes docs/results/real_arm.md: the real-arm loop measured (issue #24, extensions).

Sections: the velocity chain per preset (noise of q-dot and p-dot, group delay), the
discretization ablation at 1 kHz, and the done-when runs (2-link paper experiment and Panda
under ``drive_1khz`` / ``drive_500hz``, press-slide-release). e1 and s_ec are judged on the
plant's TRUE state (q, q-dot against q_r, q-dot_r), the controller's view beside; the force
error is the estimate against the true tau_ext, the band it stays in after T_o2 given in N m
and as the equivalent force at the tool [N]. Run (a few minutes on one core):
``python examples/real_arm_results.py [--only encoder,chain,ablation,done,delays,sweep]``.
"""

from __future__ import annotations

import argparse
import math
import platform
import subprocess
import time
from pathlib import Path

import numpy as np

from arbitrary_time import SimulationDiverged, load_config_file, simulate
from arbitrary_time.drive_presets import expand_preset
from arbitrary_time.functions import phi_e1, settling_time_bound
from arbitrary_time.metrics import settling_time, switch_mask
from arbitrary_time.model import load_robot
from arbitrary_time.scenarios import scenario_config
from arbitrary_time.sensors import Sensor, SensorParams
from arbitrary_time.wrench import frame_jacobian, wrench_from_torque

HERE = Path(__file__).resolve().parent
PAGE = HERE.parent / "docs" / "results" / "real_arm.md"
PAPER = load_config_file(HERE / "paper_setting.toml")
PANDA = PAPER.replace(robot="panda", reference="sinusoid", q0=(),
                      environment_params={"sign": "restoring"})
BAND_E1, BAND_S, BAND_F = 1e-3, 1e-3, 1e-2


# --- judging on the true state ---------------------------------------------------------
def true_errors(result) -> tuple[np.ndarray, np.ndarray]:
    """‖e1‖ and ‖s_ec‖ of the plant's true state against the reshaped reference."""
    ctrl = result.metadata["controller"]["params"]
    e1 = result["q"] - result["q_r"]
    e2 = result["dq"] - result["dq_r"]
    s = np.empty_like(e1)
    for k in range(len(e1)):
        s[k] = e2[k] + phi_e1(e1[k], ctrl["T_ec1"], ctrl["rho_ec1"], ctrl["band"],
                              ctrl["variant"])[0]
    return np.linalg.norm(e1, axis=1), np.linalg.norm(s, axis=1)


def tool_force(model, q: np.ndarray, dtau: np.ndarray) -> float:
    """‖(J^T)^+ Δτ‖ [N] at the default end-effector frame (damped pseudo-inverse)."""
    data = model.model.createData()
    fid = model.frame_id(model.default_ee_frame())
    J = frame_jacobian(model, data, q, fid, 3)
    return float(np.linalg.norm(wrench_from_torque(J, dtau)))


def judge(result, model) -> dict:
    """Settling of the true e1 and s_ec, and the force band after T_o2."""
    t = result["t"]
    ctrl = result.metadata["controller"]["params"]
    obs = result.metadata["observer"]["params"]
    e1, s = true_errors(result)
    e1_seen = np.linalg.norm(result["e1"], axis=1)
    s_seen = np.linalg.norm(result["s_ec"], axis=1)
    t_o2 = float(obs.get("T_o2", 1.0))
    force = np.linalg.norm(result["tau_ext_hat"] - result["tau_ext"], axis=1)
    late = (t >= t_o2) & ~switch_mask(result)
    floor = float(force[late].max()) if late.any() else math.nan
    worst = int(np.nonzero(late)[0][np.argmax(force[late])]) if late.any() else 0
    dtau = result["tau_ext_hat"][worst] - result["tau_ext"][worst]
    return {"e1": settling_time(t, e1, BAND_E1), "e1_seen": settling_time(t, e1_seen, BAND_E1),
            "s_ec": settling_time(t, s, BAND_S), "s_seen": settling_time(t, s_seen, BAND_S),
            "e1_bound": ctrl["T_ec1"] + ctrl["T_ec2"],
            "s_bound": settling_time_bound(float(s[0]), ctrl["T_ec2"], ctrl["rho_ec2"]),
            "e1_floor": float(e1[t >= ctrl["T_ec1"] + ctrl["T_ec2"]].max()),
            "e1_floor_away": float(np.max(e1[(t >= ctrl["T_ec1"] + ctrl["T_ec2"])
                                             & ~switch_mask(result, 0.5)], initial=0.0)),
            "s_floor": float(s[t >= 1.5].max()),
            "force_floor": floor, "force_median": float(np.median(force[late])),
            "tool_N": tool_force(model, result["q"][worst], dtau), "T_o2": t_o2,
            }


def run(cfg):
    try:
        return simulate(cfg), "completed"
    except SimulationDiverged as exc:
        return exc.result, f"diverged at {exc.time:.3g} s ({exc.variable})"


def _s(x) -> str:
    return "never" if x is None else f"{x:.2f}"


# --- the velocity chain ----------------------------------------------------------------
def chain_row(model, sensor: dict, h: float, plant_step: float, seconds: float = 4.0):
    """Noise std of q̇ and ṗ and group delay of the sensor chain on a known motion.

    Joint j follows 0.5 sin(2π 0.5 t + j) at the plant rate; the sensor samples it as the
    simulator does (drive_rate: every plant step). ṗ̂ is the backward difference of
    M(q̃) q̇̂ at the control period, against the central difference of the true p.
    """
    prm = SensorParams.from_mapping(sensor)
    n_sub = int(round(h / plant_step))
    nv = model.nv
    w = 2 * math.pi * 0.5
    phase = np.arange(nv)
    q_of = lambda t: 0.5 * np.sin(w * t + phase)  # noqa: E731
    dq_of = lambda t: 0.5 * w * np.cos(w * t + phase)  # noqa: E731
    q_out, dq_out = np.zeros(nv), np.zeros(nv)
    sensor_block = Sensor(prm, model, h, 0, q_out, dq_out, plant_step)
    steps = int(seconds / h)
    v_hat, v_true, p_hat = np.zeros((steps, nv)), np.zeros((steps, nv)), np.zeros((steps, nv))
    p_true = np.zeros((steps, nv))
    for k in range(steps):
        t = k * h
        if prm.drive_rate and k:
            for i in range(n_sub):
                ts = (k - 1) * h + (i + 1) * plant_step
                sensor_block.sample(q_of(ts), dq_of(ts))
        sensor_block.measure(k, q_of(t), dq_of(t))
        v_hat[k], v_true[k] = dq_out, dq_of(t)
        p_hat[k] = model.terms(q_out, dq_out).M @ dq_out
        p_true[k] = model.terms(q_of(t), dq_of(t)).M @ dq_of(t)
    use = slice(int(1.0 / h), None)  # after the filters' start
    delays = np.arange(0, 0.02, plant_step)
    errs = [np.sqrt(np.mean((v_hat[use] - dq_of(np.arange(steps)[use, None] * h - d)) ** 2))
            for d in delays]
    d_best = float(delays[int(np.argmin(errs))])
    noise_v = float(np.std(v_hat[use] - dq_of(np.arange(steps)[use, None] * h - d_best)))
    pdot_hat = np.diff(p_hat, axis=0) / h
    pdot_true = np.diff(p_true, axis=0) / h
    noise_p = float(np.std(pdot_hat[use] - pdot_true[use]))
    return noise_v, noise_p, d_best


def chain_section(lines: list[str]) -> None:
    model = load_robot("twolink")
    lines += ["## The velocity chain per preset", "",
              "2-link arm, joint j at 0.5 sin(π t + j) rad, 4 s (the first second left out); "
              "q̇ noise = std of q̇̂ − q̇(t − d) at the best-fit delay d; ṗ noise = std of the "
              "backward difference of M(q̃) q̇̂ at the control period against that of the true "
              "p (what the observer's `backward_difference` source sees).", "",
              "| chain | control period | q̇ noise std [rad/s] | ṗ noise std [N m] | "
              "group delay [ms] |", "|---|---|---|---|---|"]
    rows = {"ideal": ({}, 1e-4, 1e-4)}
    for name in ("drive_1khz", "drive_500hz"):
        cfg = expand_preset({"sensor": {"preset": name}})
        rows[name] = (cfg["sensor"], cfg["control_period"], cfg["plant_step"])
    base = expand_preset({"sensor": {"preset": "drive_1khz"}})["sensor"]
    rows["drive_1khz, velocity = lowpass 100 Hz at the drive's 10 kHz"] = (
        {**base, "velocity": "lowpass", "drive_rate": True}, 1e-3, 1e-4)
    rows["drive_1khz, velocity = difference at the drive's 10 kHz"] = (
        {**base, "drive_rate": True}, 1e-3, 1e-4)
    for chain in ("levant", "kalman"):
        rows[f"drive_1khz, velocity = {chain} (at 1 kHz)"] = ({**base, "velocity": chain},
                                                              1e-3, 1e-4)
    rows["20-bit, difference, h = 1e-4 (issue's case)"] = (
        {"encoder_counts": 1 << 20, "velocity": "difference"}, 1e-4, 1e-4)
    for name, (sensor, h, plant_step) in rows.items():
        sensor = {k: v for k, v in sensor.items() if k != "preset"}
        nv_, npd, d = chain_row(model, sensor, h, plant_step)
        lines.append(f"| {name} | {h * 1e3:g} ms | {nv_:.3g} | {npd:.3g} | {d * 1e3:.2f} |")
    lines.append("")


# --- ablation at 1 kHz ------------------------------------------------------------------
PRESET_OBS = expand_preset({"sensor": {"preset": "drive_1khz"}})["observer_params"]
PRESET_CTRL = expand_preset({"sensor": {"preset": "drive_1khz"}})["controller_params"]
PAPER_STEPS = {"implicit_injection": False, "implicit_gain_update": False, "phi_step": "euler",
               "residual_delay": 0.0}
#: name: (observer changes, controller changes) applied to the drive_1khz preset's options
ABLATION = {
    "all of drive_1khz's options": ({}, {}),
    "- implicit injection (Eq. 8)": ({"implicit_injection": False}, {}),
    "- implicit gain update (Eq. 10)": ({"implicit_gain_update": False}, {}),
    "- exact flow of Phi_1, Phi_2 (explicit Euler)": ({"phi_step": "euler"}, {}),
    "- exact flow of Phi_1, Phi_2, + bounded exponential phi_cap = 6": (
        {"phi_step": "euler", "phi_cap": 6.0}, {}),
    "- exact flow of Phi_e2 (explicit)": ({}, {"phi_step": "euler"}),
    "- zoh_lead (estimate not extrapolated)": ({}, {"zoh_lead": 0.0}),
    "- residual_delay (sigma not aligned)": ({"residual_delay": 0.0}, {}),
    "none (the paper's steps)": (PAPER_STEPS, {"phi_step": "euler", "zoh_lead": 0.0}),
}


def ablation_section(lines: list[str]) -> None:
    lines += ["## Discretization ablation at 1 kHz", "",
              "The paper's 2-link experiment and Panda (sinusoid, restoring spring), 10 s, at "
              "1 kHz: each row is `drive_1khz` with one discrete-time piece switched off "
              "(last row: all off). Three sensings: the preset's (20-bit encoder, period "
              "difference, ṗ by `levant_filtering`); the exact state with the default "
              "`backward_difference` ṗ (`residual_delay` has no effect there); the exact state "
              "with the `oracle` residual (ablation: isolates the sampled loop). Times in s on "
              "the true state (the controller's view in brackets); e1 bound T_ec1 + T_ec2 = "
              "3 s, s_ec bound Lemma 1's (in parentheses).", "",
              "| robot | sensing | options | status | e1 [s] | s_ec [s] (bound) | max s_ec "
              "after 1.5 s [rad/s] | force band after T_o2 [N m] | median force error [N m] |",
              "|---|---|---|---|---|---|---|---|---|"]
    drive = expand_preset({"sensor": {"preset": "drive_1khz"}})
    sensor = {k: v for k, v in drive["sensor"].items() if k != "preset"}
    for robot, base in (("2-link", PAPER), ("Panda", PANDA)):
        model = load_robot(base.robot)
        for sensing, rate, sensed in (("drive_1khz", "levant_filtering", sensor),
                                      ("exact state", "backward_difference", {}),
                                      ("exact state, oracle", "oracle", {})):
            for name, (obs, ctrl) in ABLATION.items():
                cfg = base.replace(control_period=1e-3, plant_step=1e-4, sensor=sensed,
                                   observer_params={**PRESET_OBS, **obs, "rate_source": rate},
                                   controller_params={**PRESET_CTRL, **ctrl})
                result, status = run(cfg)
                if status != "completed":
                    lines.append(f"| {robot} | {sensing} | {name} | {status} | | | | | |")
                    continue
                j = judge(result, model)
                lines.append(f"| {robot} | {sensing} | {name} | completed | {_s(j['e1'])} "
                             f"[{_s(j['e1_seen'])}] | {_s(j['s_ec'])} [{_s(j['s_seen'])}] "
                             f"({j['s_bound']:.2f}) | {j['s_floor']:.2g} | "
                             f"{j['force_floor']:.3g} | {j['force_median']:.3g} |")
    lines.append("")


# --- done-when runs -----------------------------------------------------------------------
def done_configs() -> dict:
    out = {}
    for preset in ("drive_1khz", "drive_500hz"):
        out[f"2-link paper experiment, {preset}"] = PAPER.replace(sensor={"preset": preset})
        out[f"Panda sinusoid, restoring spring, {preset}"] = PANDA.replace(
            sensor={"preset": preset})
    out["Panda sinusoid, restoring spring, drive_500hz with levant_bound = 250 (tuned to "
        "this task)"] = PANDA.replace(sensor={"preset": "drive_500hz"},
                                      observer_params={"levant_bound": 250.0})
    psr = scenario_config("press_slide_release", "panda")
    out["Panda press-slide-release, drive_1khz"] = psr.replace(
        sensor={**psr.sensor, "preset": "drive_1khz"})
    return out


def done_section(lines: list[str]) -> None:
    lines += ["## Done-when runs", "",
              "e1, s_ec on the true state (controller's view in brackets) against T_ec1 + "
              "T_ec2 and Lemma 1's bound; the force band is the largest ‖τ̂ext − τext‖ after "
              "T_o2 outside the 20 ms contact-switch windows (the smallest band it then stays "
              "in), with the equivalent force at the tool at that sample.", "",
              "| run | status | e1 [s] (bound) | max e1 after its bound [rad] (> 0.5 s after "
              "a contact switch) | s_ec [s] "
              "(bound) | max s_ec after 1.5 s [rad/s] | force band after T_o2 [N m] | at the "
              "tool [N] | median force error [N m] | wall [s] |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for name, cfg in done_configs().items():
        model = load_robot(cfg.robot)
        start = time.perf_counter()
        result, status = run(cfg)
        wall = time.perf_counter() - start
        if status != "completed":
            lines.append(f"| {name} | {status} | | | | | | | | {wall:.1f} |")
            continue
        j = judge(result, model)
        lines.append(f"| {name} | completed | {_s(j['e1'])} [{_s(j['e1_seen'])}] "
                     f"({j['e1_bound']:.2f}) | {j['e1_floor']:.2g} ({j['e1_floor_away']:.2g}) | "
                     f"{_s(j['s_ec'])} "
                     f"[{_s(j['s_seen'])}] ({j['s_bound']:.2f}) | {j['s_floor']:.2g} | "
                     f"{j['force_floor']:.3g} | {j['tool_N']:.3g} | "
                     f"{j['force_median']:.3g} | {wall:.1f} |")
    lines.append("")


def encoder_section(lines: list[str]) -> None:
    """The issue's case: the default observer on a 20-bit encoder with differenced q̇."""
    from arbitrary_time import ConfigError

    model = load_robot("twolink")
    encoder = {"encoder_counts": 1 << 20, "velocity": "difference"}
    lines += ["## The default observer on a 20-bit encoder with differenced velocity", "",
              "The paper's 2-link experiment, 10 s (paper-notes §16 for the mechanism and the "
              "bound N against the radius r*).", "",
              "| setting | outcome | e1 [s] | force band after T_o2 [N m] | median force error "
              "[N m] |", "|---|---|---|---|---|"]
    cases = {
        "h = 1e-4 s, default observer (backward_difference)": PAPER.replace(sensor=encoder),
        "h = 1e-4 s, rate_source = levant_filtering (the message's advice)": PAPER.replace(
            sensor=encoder, observer_params={"rate_source": "levant_filtering"}),
        "h = 1e-3 s (plant 1e-4), default observer": PAPER.replace(
            sensor=encoder, control_period=1e-3, plant_step=1e-4),
        "16-bit, h = 1e-3 s (plant 1e-4), default observer": PAPER.replace(
            sensor={**encoder, "encoder_counts": 1 << 16}, control_period=1e-3,
            plant_step=1e-4),
    }
    for name, cfg in cases.items():
        try:
            result, status = run(cfg)
        except ConfigError as exc:
            lines.append(f"| {name} | refused before the first step: *{exc}* | | | |")
            continue
        if status != "completed":
            lines.append(f"| {name} | {status} | | | |")
            continue
        j = judge(result, model)
        lines.append(f"| {name} | completed | {_s(j['e1'])} | {j['force_floor']:.3g} | "
                     f"{j['force_median']:.3g} |")
    lines.append("")


def delay_section(lines: list[str]) -> None:
    """The presets' assumed delays (0 periods) against one period of each."""
    model = load_robot("twolink")
    lines += ["## Sensitivity to the assumed delays", "",
              "The presets assume no measurement or actuation delay beyond the zero-order hold "
              "(no vendor states one). The 2-link experiment, 10 s, `drive_1khz` with one "
              "period of each:", "",
              "| sensor change | status | e1 [s] (bound 3 s) | max e1 after 3 s [rad] | force "
              "band after T_o2 [N m] |", "|---|---|---|---|---|"]
    for name, extra in (("none (the preset)", {}), ("actuation_delay = 1", {
            "actuation_delay": 1}), ("delay = 1 (measurement)", {"delay": 1})):
        result, status = run(PAPER.replace(sensor={"preset": "drive_1khz", **extra}))
        if status != "completed":
            lines.append(f"| {name} | {status} | | | |")
            continue
        j = judge(result, model)
        lines.append(f"| {name} | completed | {_s(j['e1'])} | {j['e1_floor']:.2g} | "
                     f"{j['force_floor']:.3g} |")
    lines.append("")


def sweep_section(lines: list[str]) -> None:
    """The 100 random 2-link starts of ``real_arm_sweep.toml``, judged on the true state."""
    from arbitrary_time.sweep.spec import load_spec

    spec = load_spec(HERE / "real_arm_sweep.toml")
    model = load_robot(spec.base.robot)
    diverged, e1_times, e1_worst, s_worst, f_worst = [], [], [], [], []
    bound = 0.0
    for point in spec.points:
        result, status = run(point.config)
        if status != "completed":
            diverged.append(f"{point.index}: {status}")
            continue
        j = judge(result, model)
        bound = j["e1_bound"]
        e1_times.append(math.inf if j["e1"] is None else j["e1"])
        e1_worst.append(j["e1_floor"])
        s_worst.append(j["s_floor"])
        f_worst.append(j["force_floor"])
    times = np.array(e1_times)
    within = int(np.sum(times <= bound))
    lines += ["## 100 random 2-link starts with drive_1khz", "",
              f"`examples/real_arm_sweep.toml` ({len(spec.points)} starts uniform in the joint "
              f"ranges, 5 s each), run in this process and judged on the true state.", "",
              f"* diverged: {len(diverged)}" + (f" ({'; '.join(diverged)})" if diverged else ""),
              f"* true e1 settled within its bound T_ec1 + T_ec2 = {bound:.2f} s: {within} of "
              f"{len(times)} (slowest {np.max(times):.2f} s, median {np.median(times):.2f} s)",
              f"* largest true ‖e1‖ after the bound over all starts: {max(e1_worst):.2g} rad",
              f"* largest true ‖s_ec‖ after 1.5 s: {max(s_worst):.2g} rad/s",
              f"* force band after T_o2 (worst start / median start): {max(f_worst):.3g} / "
              f"{np.median(f_worst):.3g} N m", ""]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="encoder,chain,ablation,done,delays,sweep")
    parser.add_argument("--out", type=Path, default=PAGE)
    args = parser.parse_args()
    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                         text=True, cwd=HERE).stdout.strip()
    lines = ["# The loop of a real arm (issue #24, extensions beyond the paper)", "",
             f"Generated by `python examples/real_arm_results.py` at git {rev or '?'} on "
             f"{platform.node()} (Python {platform.python_version()}); not edited by hand.", ""]
    sections = {"encoder": encoder_section, "chain": chain_section,
                "ablation": ablation_section, "done": done_section, "delays": delay_section,
                "sweep": sweep_section}
    for key in args.only.split(","):
        sections[key](lines)
        print("\n".join(lines), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
