"""Measure the identification workflow and write docs/results/identification.md.

    PYTHONPATH=. python examples/identification_study.py [--out docs/results/identification.md]

1. Panda whose plant differs from the model (mass x1.2, 0.5 kg payload at the tool, joint
   friction b = 0.3, f_c = 0.5 on every joint), ideal sensing: excite -> run -> identify
   (validated on a second excitation, another seed) -> free-space runs with the nominal and
   the identified model: the force-estimate error after T_o2 and e1's settling.
2. The same Panda pipeline under ``[sensor] preset = "drive_1khz"``: the excitation recorded
   with the drive's sensing (the run folder's measured q, q-dot, what a real log holds), identify,
   free-space runs under drive_1khz with the nominal, the drive-identified and the
   ideally-identified model (the last separates the identification's error from the preset's
   own force-estimate floor), the latter again with f_c = 0 in plant and model, and the
   preset on an arm equal to its URDF (no model error).
3. The 2-link arm: base-parameter error against encoder resolution and position noise.
4. FIGAROH's QR base parameters on the same 2-link data (if figaroh is installed).

``--drive-only`` skips the validation recording and sections 3-4 (a quicker check of section
2; the page then says so).
"""

from __future__ import annotations

import argparse
import platform
import shutil
import subprocess
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from arbitrary_time.config import SimulationConfig
from arbitrary_time.identification.excitation import design
from arbitrary_time.identification.excite_output import excitation_config, write_excitation
from arbitrary_time.identification.friction import FRICTION_FILE, read_friction
from arbitrary_time.identification.identify import IdentifySettings, identify
from arbitrary_time.identification.outputs import write_identification
from arbitrary_time.identification.regressor import standard_parameters
from arbitrary_time.metrics import measure
from arbitrary_time.model import load_robot
from arbitrary_time.plant_model import PlantParams, build_plant
from arbitrary_time.simulation import simulate

PANDA_PLANT = {"mass_scale": [1.2], "payload_mass": 0.5, "viscous_friction": [0.3],
               "coulomb_friction": [0.5]}
NO_COULOMB_PLANT = {**PANDA_PLANT, "coulomb_friction": [0.0]}
TWOLINK_PLANT = {"mass_scale": [1.2], "viscous_friction": [0.3], "coulomb_friction": [0.5]}
NOISE = [(0, 0.0), (2**20, 0.0), (2**16, 0.0), (0, 1e-5), (0, 1e-4), (2**14, 1e-4)]


def excite_and_record(robot: str, plant: dict, folder: Path, seed: int, duration: float,
                      sensor: dict | None = None) -> tuple[Path, float]:
    """Excitation folder + recorded run folder; returns the run folder and cond."""
    model = load_robot(robot)
    traj, cond = design(model, seed=seed)
    ex = folder / f"excite-{robot}-{seed}"
    write_excitation(ex, excitation_config(SimulationConfig(robot=robot), duration), traj,
                     model.joint_names)
    from arbitrary_time.config import load_config_file

    config = load_config_file(ex / "config.toml").replace(plant=plant, sensor=sensor or {})
    run = folder / f"run-{robot}-{seed}-{abs(hash(str(sensor))) % 10**6}"
    simulate(config).save(run)
    return run, cond


DRIVE = {"preset": "drive_1khz"}
#: [rad/s] a joint slower than this is "near a reversal": about one encoder count per control
#: period of drive_1khz (2 pi / 2^20 / 1e-3 s = 6.0e-3 rad/s), six times the tanh's v_s
SLOW_SPEED = 6e-3


def free_space(robot: str, plant: dict, identified: str, duration: float,
               sensor: dict | None = None) -> dict:
    """Median force-estimate error after T_o2 and e1's settling of a free-space run."""
    result = simulate(SimulationConfig(robot=robot, environment="none", duration=duration,
                                       plant=plant, identified=identified,
                                       sensor=sensor or {}))
    force = measure(result, "force_error")
    e1 = measure(result, "e1")
    t = result["t"]
    err = np.linalg.norm(result["tau_ext_hat"] - result["tau_ext"], axis=1)
    after = t >= (force["bound_s"] or 0.0)
    slow = np.any(np.abs(result["dq"]) < SLOW_SPEED, axis=1) & after
    return {"median": float(np.median(err[after])), "bound": force["bound_s"],
            "e1_settle": e1["measured_s"], "e1_bound": e1["bound_s"], "e1_pass": e1["pass"],
            "e1_peak": e1["peak_after_bound"], "slow_fraction": float(slow.sum() / after.sum()),
            "median_slow": float(np.median(err[slow])) if slow.any() else float("nan"),
            "median_fast": float(np.median(err[after & ~slow]))}


def without_coulomb(id_dir: Path, out: Path) -> Path:
    """A copy of an identification folder whose friction has f_c = 0 (offset kept)."""
    panda = load_robot("panda")
    shutil.copytree(id_dir, out)
    fr = read_friction(out / FRICTION_FILE, panda.joint_names)
    (out / FRICTION_FILE).write_text(replace(fr, coulomb=np.zeros_like(fr.coulomb)).to_toml())
    return out


def base_errors(result, plant_model) -> tuple[float, float]:
    """Largest relative error of the base parameters with |beta| > 1e-3, and the largest
    absolute error of the others.
    """
    true = result.base.E @ standard_parameters(plant_model)
    est = result.estimate.x_ls[:result.base.count]
    big = np.abs(true) > 1e-3
    rel = float(np.max(np.abs(est[big] - true[big]) / np.abs(true[big])))
    small = float(np.max(np.abs(est[~big] - true[~big]))) if np.any(~big) else 0.0
    return rel, small


def figaroh_row(result) -> str:
    """FIGAROH's QR-pivoting base parameters (OLS) on our equations, against the truth."""
    try:
        from figaroh.tools.qrdecomposition import QRDecomposer
    except ImportError as exc:
        return f"FIGAROH is not installed ({exc}); pip install '.[identify]'"
    eq = result.fit.eq
    names = [*result.base.names, *result.estimate.names[result.base.count:]]
    W = np.hstack([eq.Y, eq.F])
    dec = QRDecomposer()
    W_b, params = dec.decompose_with_pivoting(eq.y, W, names)
    phi = np.array(list(params.values()))
    ours = result.fit.predicted_ls.reshape(-1)[eq.rows]
    theirs = W_b @ phi
    return (f"FIGAROH {getattr(__import__('figaroh'), '__version__', '?')}: "
            f"{len(phi)} base parameters (ours: {result.base.count} + "
            f"{len(result.estimate.names) - result.base.count} friction); largest "
            f"difference of the predicted torques {np.max(np.abs(ours - theirs)):.3g} N m")


def free_space_table(rows: list[tuple[str, dict]], split: bool = False) -> list[str]:
    """The free-space runs as a Markdown table."""
    head = "| model | median ‖τ̂_ext − τ_ext‖ after T_o2 [N m] | e1 settles [s] | e1 bound [s] |"
    rule = "|---|---|---|---|"
    if split:
        head += (" max e1 after its bound [rad] | share of samples with a joint slower than "
                 f"{SLOW_SPEED:g} rad/s | median error there / elsewhere [N m] |")
        rule += "---|---|---|"
    lines = [head, rule]
    for label, row in rows:
        settle = "never" if row["e1_settle"] is None else f"{row['e1_settle']:.3f}"
        line = (f"| {label} | {row['median']:.4g} | {settle} | "
                f"{row['e1_bound']} ({'PASS' if row['e1_pass'] else 'FAIL'}) |")
        if split:
            line += (f" {row['e1_peak']:.2g} | {100 * row['slow_fraction']:.1f} % | "
                     f"{row['median_slow']:.3g} / {row['median_fast']:.3g} |")
        lines.append(line)
    return lines


def fit_lines(res, plant, rms_label: str = "identification data") -> list[str]:
    """Base-parameter, friction and residual lines of one identification."""
    rel, small = base_errors(res, plant)
    rms_id = res.rms(res.fit)
    fr = res.friction
    return [
        f"- base parameters (|beta| > 1e-3): largest relative error {100 * rel:.3g} %; "
        f"others: largest absolute error {small:.2g}",
        f"- friction: b in [{fr.viscous.min():.4f}, {fr.viscous.max():.4f}], f_c in "
        f"[{fr.coulomb.min():.4f}, {fr.coulomb.max():.4f}] (true 0.3, 0.5)",
        f"- torque residual RMS, {rms_label}: max {rms_id.max():.3g} N m "
        f"(per joint: {', '.join(f'{v:.2g}' for v in rms_id)})",
    ]


def panda_ideal(folder: Path, validate: bool) -> tuple[list[str], Path]:
    """Section 1; returns its lines and the identification folder."""
    panda = load_robot("panda")
    start = time.perf_counter()
    run, cond = excite_and_record("panda", PANDA_PLANT, folder, 0, 30.0)
    val = excite_and_record("panda", PANDA_PLANT, folder, 1, 30.0)[0] if validate else None
    recorded = time.perf_counter() - start
    start = time.perf_counter()
    res = identify(panda, run, IdentifySettings(), validation=val)
    id_time = time.perf_counter() - start
    id_dir = folder / "id-panda"
    write_identification(res, id_dir)
    nominal = free_space("panda", PANDA_PLANT, "", 10.0)
    ident = free_space("panda", PANDA_PLANT, str(id_dir), 10.0)
    plant, _ = build_plant(panda, PlantParams.from_mapping(PANDA_PLANT))
    validation = "validation trajectory: seed 1" if validate else "no validation recording"
    lines = [
        "## Panda: excite -> run (plant mismatch, ideal sensing) -> identify -> run",
        "",
        "Plant: mass x1.2 on every body, 0.5 kg point payload at `panda_hand_tcp`, joint "
        "friction b = 0.3 N m s/rad and f_c = 0.5 N m (tanh, v_s = 1e-3 rad/s) on all 7 "
        "joints. Ideal sensing here; the `drive_1khz` sensing is the next section.",
        "",
        f"- excitation (seed 0, 3 periods of 10 s, 5 harmonics): condition number "
        f"{cond:.4g}; {validation}",
        f"- identification: {res.base.count} base parameters + {2 * panda.nv} friction, "
        f"condition number of the recording's regressor {res.condition:.4g}, "
        f"{res.fit.data.n_samples} samples, {id_time:.1f} s (recording the "
        f"run(s): {recorded:.0f} s)",
        *fit_lines(res, plant),
    ]
    if res.validation is not None:
        rms_val = res.rms(res.validation)
        lines.append(f"- torque residual RMS, validation recording: max {rms_val.max():.3g} "
                     f"N m (per joint: {', '.join(f'{v:.2g}' for v in rms_val)})")
    lines += [
        f"- consistent fit / LS residual sum of squares: {res.estimate.cost_ratio:.6f}",
        "",
        "Free-space run (default reference, 10 s, `environment = \"none\"`, the same "
        "plant):",
        "",
        *free_space_table([("nominal URDF", nominal), ("identified", ident)]),
        "", f"Ratio nominal / identified: {nominal['median'] / ident['median']:.1f}x "
        f"(T_o2 = {nominal['bound']} s).", ""]
    return lines, id_dir


def panda_drive(folder: Path, ideal_id: Path) -> list[str]:
    """Section 2: the same pipeline with the drive_1khz sensing in the recording and the loop."""
    panda = load_robot("panda")
    start = time.perf_counter()
    run, cond = excite_and_record("panda", PANDA_PLANT, folder, 0, 30.0, DRIVE)
    recorded = time.perf_counter() - start
    res = identify(panda, run, IdentifySettings())
    id_dir = folder / "id-panda-drive"
    write_identification(res, id_dir)
    plant, _ = build_plant(panda, PlantParams.from_mapping(PANDA_PLANT))
    nominal = free_space("panda", PANDA_PLANT, "", 10.0, DRIVE)
    ident = free_space("panda", PANDA_PLANT, str(id_dir), 10.0, DRIVE)
    ideal = free_space("panda", PANDA_PLANT, str(ideal_id), 10.0, DRIVE)
    no_coulomb = free_space("panda", NO_COULOMB_PLANT,
                            str(without_coulomb(ideal_id, folder / "id-no-coulomb")), 10.0,
                            DRIVE)
    exact = free_space("panda", {}, "", 10.0, DRIVE)
    return [
        "## Panda: the same pipeline under `[sensor] preset = \"drive_1khz\"`",
        "",
        "The excitation run (seed 0, 30 s) with the drive's sensing: control at 1 kHz, 20-bit "
        "encoder, velocity the encoder difference over the period, 16-bit torque command "
        "(docs/results/real_arm.md). `identify` reads the run folder's measured `q_meas` and "
        "`dq_meas` (what the controller saw, what a real log holds) and the commanded `tau`, "
        "not the plant's true state. Default filter (10 Hz).",
        "",
        f"- excitation condition number {cond:.4g}; regressor condition number "
        f"{res.condition:.4g}, {res.fit.data.n_samples} samples (recording: "
        f"{recorded:.0f} s)",
        *fit_lines(res, plant),
        "",
        "Free-space runs under drive_1khz (default reference, 10 s, the same plant); "
        "\"identified (ideal recording)\" is the model of the previous section, identified "
        "from the ideal-sensing recording, in the same drive_1khz loop:",
        "",
        *free_space_table([("nominal URDF", nominal),
                           ("identified (drive_1khz recording)", ident),
                           ("identified (ideal recording)", ideal),
                           ("identified (ideal recording), f_c = 0 in plant and model",
                            no_coulomb),
                           ("nominal URDF, plant = the URDF (no mismatch, no friction)",
                            exact)], split=True),
        "",
        f"Ratio nominal / identified (drive_1khz recording): "
        f"{nominal['median'] / ident['median']:.1f}x (T_o2 = {nominal['bound']} s). "
        "The last three rows separate the causes: the model identified from the ideal "
        "recording in the same drive_1khz loop (the identification's error taken out), the "
        "same with the Coulomb friction removed from the plant and the model, and the "
        "preset with no model error at all (its own floor on this task). \"Slower than\": "
        "any joint's true speed below one encoder count per control period (6e-3 rad/s = "
        "6 v_s), i.e. around its velocity reversals; there the Coulomb term "
        "f_c tanh(q̇/v_s) turns within less than one count of the measured velocity (the "
        "observer's friction model is evaluated at that measured velocity, the plant's at "
        "the true one). The f_c = 0 row removes both; which of the two (the observer's "
        "friction estimate, or the plant sticking under the torque held for 1 ms) "
        "dominates is not separated here.",
        "",
        f"Reached with drive_1khz: median {ident['median']:.3g} N m; the identification's "
        f"own share {ident['median'] - ideal['median']:+.2g} N m (against the ideally "
        f"identified model in the same loop); the preset's floor with no model error "
        f"{exact['median']:.3g} N m (docs/results/real_arm.md reports the same loop's band, "
        "the largest error after T_o2, about 0.14 N m; this page gives medians).",
        "",
    ]


def twolink_table(folder: Path) -> list[str]:
    """Sections 3 and 4: the 2-link noise table and FIGAROH."""
    twolink = load_robot("twolink")
    plant2, _ = build_plant(twolink, PlantParams.from_mapping(TWOLINK_PLANT))
    lines = ["## 2-link arm: base-parameter error against sensing", "",
             "Plant mass x1.2, b = 0.3, f_c = 0.5; excitation seed 0, 20 s; sensing "
             "through `[sensor]` (encoder counts per revolution, Gaussian noise on q; "
             "q̇ measured with the same noise model), default filter (10 Hz).", "",
             "| encoder counts/rev | noise_q [rad] | max rel. error |β|>1e-3 | "
             "max abs. error (others) | torque RMS [N m] |", "|---|---|---|---|---|"]
    first = None
    for counts, noise in NOISE:
        sensor = {"encoder_counts": counts, "noise_q": noise} if counts or noise else {}
        run2, _ = excite_and_record("twolink", TWOLINK_PLANT, folder, 0, 20.0, sensor)
        r2 = identify(twolink, run2, IdentifySettings())
        first = first or r2
        rel2, small2 = base_errors(r2, plant2)
        lines.append(f"| {counts or 'exact'} | {noise:g} | {100 * rel2:.3g} % | "
                     f"{small2:.2g} | {r2.rms(r2.fit).max():.3g} |")
    return lines + ["", "## FIGAROH on the same 2-link recording (ideal sensing)", "",
                    figaroh_row(first), ""]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="docs/results/identification.md")
    parser.add_argument("--drive-only", action="store_true",
                        help="skip the validation recording and the 2-link sections")
    args = parser.parse_args()
    lines: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        ideal_lines, ideal_id = panda_ideal(folder, validate=not args.drive_only)
        print("\n".join(ideal_lines), flush=True)
        drive_lines = panda_drive(folder, ideal_id)
        print("\n".join(drive_lines), flush=True)
        lines = ideal_lines + drive_lines
        if not args.drive_only:
            lines += twolink_table(folder)
    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                         text=True).stdout.strip()
    flag = " --drive-only" if args.drive_only else ""
    header = ["# Identification: measured results", "",
              f"Generated by `PYTHONPATH=. python examples/identification_study.py{flag}` "
              f"(git {rev}, Python {platform.python_version()}, {platform.machine()}). "
              "Do not edit by hand.", ""]
    if args.drive_only:
        header += ["--drive-only: no validation recording, no 2-link sections.", ""]
    Path(args.out).write_text("\n".join(header + lines) + "\n")
    if not args.drive_only:
        print("\n".join(lines[len(ideal_lines) + len(drive_lines):]))


if __name__ == "__main__":
    main()
