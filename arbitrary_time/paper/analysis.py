"""Turn the runs of a reproduction into its metrics: claims, run summaries, sweep, parameters.

:func:`build_metrics` returns one JSON-ready dict; ``report.py`` writes it as ``metrics.json``
and renders ``report.md`` from it alone.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from .. import metrics
from ..config import SimulationConfig
from ..controllers import AdmittanceParams
from ..environments import ENVIRONMENTS, JointSpringParams
from ..exceptions import ConfigError
from ..model import load_robot
from ..premises import theorem_summary
from ..references import REFERENCES
from ..robots import ROBOTS
from ..scenarios import FORCE_RECOVERY_REQUIREMENT
from . import claims as C
from .contact import contact_metrics
from .experiments import (
    FAST_T_EC,
    RHO_VALUES,
    ROBOT_RUNS,
    Plan,
    RunOutput,
    base_rho,
    rho_job_name,
    robot_job_name,
    sweep_job_name,
)
from .report import overall
from .scalar import EFFORT_E0, ScalarRun, effort_ratio
from .scalar import parameters as scalar_parameters

TWOLINK_RUNS = {
    "base": "paper experiment (Figs. 2, 3 a/c)",
    "fast_tec": f"T_ec1 = T_ec2 = {FAST_T_EC:g} s (Fig. 3 b/d)",
    "predefined_time": "predefined-time SMC of [13] (Fig. 5 c/d)",
    "momentum": "classical momentum observer instead of the paper's",
    "oracle": "ABLATION: observer reads the true p-dot (oracle)",
}
QUANTITIES = ("e1", "s_ec", "force_error", "e_vir")
SWEEP_FIELDS = ("measured_s", "bound_s", "pass", "peak_after_bound", "force_error_while_outside")


def rho_runs(outputs: Mapping[str, RunOutput]) -> dict[float, RunOutput]:
    """The Fig. 4 runs by ρ (the base run supplies the default ρ)."""
    base = outputs["base"]
    rho0 = base_rho(SimulationConfig.from_mapping(base.metadata["config"]))
    return {rho: base if np.isclose(rho, rho0) else outputs[rho_job_name(rho)]
            for rho in RHO_VALUES}


def fraction_label(rho: float) -> str:
    """ρ as ``1/n``."""
    return f"1/{round(1 / rho)}"


# --------------------------------------------------------------------------------------------
def figure_claims(outputs: Mapping[str, RunOutput], scalar: Mapping[str, ScalarRun],
                  ) -> list[dict[str, Any]]:
    """The claims of Figs. 2-5 on the 2-link arm."""
    base, fast = outputs["base"].result(), outputs["fast_tec"].result()
    pt = outputs["predefined_time"].result()
    cfg = SimulationConfig.from_mapping(outputs["base"].metadata["config"])
    env = ENVIRONMENTS[cfg.environment].Params.from_mapping(cfg.environment_params)
    if not isinstance(env, JointSpringParams):
        raise ConfigError(f"Fig. 2's flattening claim needs the joint_spring environment, "
                          f"not {cfg.environment!r}", "paper.base")
    ke = env.ke[0]
    Kd = AdmittanceParams.from_mapping(cfg.admittance_params).Kd[0]
    tec = base.metadata["controller"]["params"]["T_ec1"]
    out = [
        C.settling_claim("fig2.force_error", "Fig. 2", "force estimate converges within T_o2",
                         "base", base, "force_error"),
        C.settling_claim("fig2.e_vir", "Fig. 2", "e_vir converges within T_o1 + T_o2",
                         "base", base, "e_vir"),
        C.flattening_claim("fig2.q1r_flattened", "Fig. 2",
                           "admittance lowers q1r's positive peak by ≈ ke/(Kd + ke)", base,
                           ke, Kd),
        *C.controller_claims(f"fig3.s_ec[Tec={tec:g}]", "Fig. 3",
                             "s_ec within its Lemma-1 bound", "base", base, "s_ec"),
        *C.controller_claims(f"fig3.e1[Tec={tec:g}]", "Fig. 3", "e1 within T_ec1 + T_ec2",
                             "base", base, "e1"),
        *C.controller_claims(f"fig3.s_ec[Tec={FAST_T_EC:g}]", "Fig. 3",
                             "s_ec within its Lemma-1 bound", "fast_tec", fast, "s_ec"),
        *C.controller_claims(f"fig3.e1[Tec={FAST_T_EC:g}]", "Fig. 3",
                             "e1 within T_ec1 + T_ec2", "fast_tec", fast, "e1"),
    ]
    by_rho = rho_runs(outputs)
    times = []
    for rho, run in by_rho.items():
        pair = C.controller_claims(f"fig4.e1[rho={fraction_label(rho)}]", "Fig. 4",
                                   "e1 within T_ec1 + T_ec2", run.name, run.result(), "e1")
        times.append(pair[1]["measured_s"])
        out += pair
    out.append(C.ordering_claim("fig4.ordering", "Fig. 4",
                                "smaller ρ_ec converges faster (settling time increases with ρ)",
                                [fraction_label(r) for r in by_rho], times))
    out += [
        C.scalar_claim("fig5a.ours", "Fig. 5", "scalar test, ours: e reaches 0 within its "
                       "Lemma-1 bound (< T_c)", scalar["ours"].t, scalar["ours"].e,
                       scalar["ours"].bound_s, "Lemma 1: T_c (1 − exp(−|e(0)|^ρ))",
                       scalar["ours"].u),
        C.scalar_claim("fig5a.predefined", "Fig. 5", "scalar test, [13]: e reaches 0 within "
                       "T_c", scalar["predefined"].t, scalar["predefined"].e,
                       scalar["predefined"].bound_s, "T_c", scalar["predefined"].u),
        C.not_applicable(
            C.effort_claim("fig5b.same_effort", "Fig. 5", "scalar test: both laws use the "
                           "same control force (peak ‖u‖∞), the premise of the comparison",
                           scalar["ours"].u, scalar["predefined"].u),
            "the peak is |ẋ_d(0) − F(e(0))| and the paper does not give e(0) (x(0) = "
            f"{scalar_parameters()['x0']:g} is assumed); |u(0)| ours / [13] at e(0) = " +
            ", ".join(f"{e0:g}: {effort_ratio(e0):.3g}" for e0 in EFFORT_E0)),
        C.settling_claim("fig5c.s_ec[13]", "Fig. 5", "[13]'s s_ec within its T_c",
                         "predefined_time", pt, "s_ec"),
        C.faster_claim("fig5d.faster", "Fig. 5", "ours: e1 settles before [13]'s", base, pt),
        C.ratio_claim("fig5d.ratio", "Fig. 5",
                      "[13]'s e1 decays only exponentially after s_ec = 0: much larger than "
                      "ours", base, pt),
    ]
    return out


def sweep_metrics(plan: Plan, outputs: Mapping[str, RunOutput],
                  q0s: np.ndarray) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Per-sample settling times of the initial-condition sweep and its claims."""
    samples: list[dict[str, Any]] = []
    for i, q0 in enumerate(q0s):
        result = outputs[sweep_job_name(i)].result()
        row: dict[str, Any] = {"index": i, "q0": [float(x) for x in q0],
               "s_ec0_norm": float(np.linalg.norm(result["s_ec"][0])),
               "peak_torque": float(np.max(np.abs(result["tau"]))), "status": result.status}
        for quantity in ("e1", "s_ec", "force_error"):
            m = metrics.measure(result, quantity)
            row[quantity] = {k: m.get(k) for k in SWEEP_FIELDS}
        row["theorem"] = theorem_summary(result)
        samples.append(row)
    params = outputs[sweep_job_name(0)].metadata["controller"]["params"]
    t_o2 = float(outputs[sweep_job_name(0)].metadata["observer"]["params"]["T_o2"])
    bounds = C.Bounds(float(params["T_ec1"] + params["T_ec2"]), float(params["T_ec2"]), t_o2)
    lo, hi = _joint_range("twolink")
    info = {"seed": plan.sweep_seed, "samples": len(samples), "horizon_s": plan.sweep_duration,
            "q0_low": lo, "q0_high": hi,
            "generator": "a sweep spec's uniform sample axis, numpy.random.default_rng(seed)",
            "rows": samples}
    judged = [{"status": r["status"], "theorem": r["theorem"],
               **{q: {"settling_s": r[q]["measured_s"], "pass": r[q]["pass"]}
                  for q in ("e1", "s_ec", "force_error")}} for r in samples]
    claims = C.ic_claims(judged, bounds, "Initial-condition sweep")
    return info, claims


def robot_metrics(outputs: Mapping[str, RunOutput]) -> tuple[list[dict[str, Any]],
                                                             list[dict[str, Any]]]:
    """Panda and UR5 runs: their claims and physical diagnostics."""
    rows, claims = [], []
    for robot, env, offset in ROBOT_RUNS:
        name = robot_job_name(robot, env, offset)
        result = outputs[name].result()
        section = f"{robot} / {env}" + ("" if offset is None else
                                         f", initial offset {offset:g} rad")
        row = robot_row(outputs[name], robot, env)
        out = row["joints_out_of_range"]
        reason = ""
        if out:
            worst = max(out, key=out.get)
            reason = (f"{len(out)} joint(s) left the URDF range, {worst} by {out[worst]:.3g} "
                      f"rad: the run is not a physical motion of this robot")
        mine = [*C.controller_claims(f"{name}.e1", section, "e1 within T_ec1 + T_ec2",
                                     name, result, "e1"),
                C.settling_claim(f"{name}.force_error", section, "force estimate within "
                                 "T_α + T_o2", name, result, "force_error"),
                *C.controller_claims(f"{name}.s_ec", section, "s_ec within its Lemma-1 "
                                     "bound", name, result, "s_ec")]
        claims += [C.not_applicable(c, reason) if reason else c for c in mine]
        rows.append(row)
    return rows, claims


def robot_row(output: RunOutput, robot: str, environment: str) -> dict[str, Any]:
    """Physical diagnostics of one panda / ur5 run: torques, excursions, contact."""
    result = output.result()
    lo, hi = (np.array(x) for x in _joint_range(robot))
    q, names = result["q"], result.metadata["robot"]["joint_names"]
    deviation = np.abs(q - result["q_d"])
    beyond = (np.maximum(q - hi, 0.0) + np.maximum(lo - q, 0.0)).max(axis=0)
    t_o2 = metrics.bound_for(result, "force_error")[0]
    err = metrics.error_norm(result, "force_error")[result["t"] >= t_o2]
    peak_ext = float(np.max(np.abs(result["tau_ext"])))
    return {
        "run": output.name, "robot": robot, "environment": environment,
        "status": result.status,
        "initial_offset_rad": result.metadata["config"]["initial_offset"],
        "duration_s": result.metadata["config"]["duration"],
        "peak_torque": float(np.max(np.abs(result["tau"]))),
        "peak_tau_ext": peak_ext,
        "initial_tau_ext_norm": float(np.linalg.norm(result["tau_ext"][0])),
        "initial_contact_force": (float(np.linalg.norm(result["f_ext"][0]))
                                  if "f_ext" in result else None),
        "peak_force_error_after_T_o2": float(err.max()) if err.size else None,
        "relative_force_error_after_T_o2": (float(err.max()) / peak_ext
                                            if err.size and peak_ext > 0 else None),
        "max_q_minus_qd": float(deviation.max()),
        "max_q_minus_qd_joint": names[int(np.argmax(deviation.max(axis=0)))],
        "contact_switches": int(metrics.switch_times(result).size),
        "joints_out_of_range": {names[j]: float(beyond[j]) for j in np.nonzero(beyond > 0)[0]},
        "wall_time_s": round(output.wall_time_s, 2),
    }


# --------------------------------------------------------------------------------------------
def run_summary(output: RunOutput, description: str) -> dict[str, Any]:
    """Settling of every error, peak torque, ṗ source and parameters of one run."""
    result = output.result()
    meta = result.metadata
    obs = meta["observer"]
    row: dict[str, Any] = {
        "run": output.name, "description": description, "status": result.status,
        "robot": meta["robot"]["name"],
        "robot_description": ROBOTS[meta["robot"]["name"]].description,
        "observer": obs["name"],
        "rate_source": obs["params"].get("rate_source"), "oracle": bool(obs["oracle"]),
        "controller": meta["controller"]["name"],
        "peak_torque": float(np.max(np.abs(result["tau"]))),
        "wall_time_s": round(output.wall_time_s, 2),
        "settling": {},
    }
    for quantity in QUANTITIES:
        if quantity == "force_error" or quantity in result:
            row["settling"][quantity] = metrics.measure(result, quantity)
    t = result["t"]
    row["max_force_error_second_half"] = metrics.max_or_none(
        metrics.error_norm(result, "force_error")[t >= t[-1] / 2])
    return row


def parameter_table(output: RunOutput) -> dict[str, Any]:
    """Every parameter of a run, defaults filled in, grouped by block."""
    meta = output.metadata
    cfg = SimulationConfig.from_mapping(meta["config"])
    return {
        "robot": {"name": cfg.robot, "description": ROBOTS[cfg.robot].description,
                  "urdf_sha256": meta["robot"]["urdf_sha256"],
                  "gravity": meta["robot"]["gravity"]},
        "observer": {"name": cfg.observer, **meta["observer"]["params"],
                     "oracle": meta["observer"]["oracle"]},
        "controller": {"name": cfg.controller, **meta["controller"]["params"]},
        "admittance": {"enabled": cfg.admittance,
                       **AdmittanceParams.from_mapping(cfg.admittance_params).to_dict()},
        "environment": {"name": cfg.environment, **ENVIRONMENTS[cfg.environment].Params
                        .from_mapping(cfg.environment_params).to_dict()},
        "reference": {"name": cfg.reference, **REFERENCES[cfg.reference].Params
                      .from_mapping(cfg.reference_params).to_dict()},
        "simulation": {"h": meta["control_period"], "plant_substeps": meta["plant_substeps"],
                       "integrator": cfg.integrator, "duration": cfg.duration,
                       "q0": list(cfg.q0), "dq0": list(cfg.dq0) or "zero",
                       "record_every": meta["record_every"]},
    }


def check_default_observer(output: RunOutput) -> dict[str, Any]:
    """The ṗ source of the default run; refuses an oracle observer (paper-notes §7).

    Raises:
        ConfigError: the default run reads the true external torque.
    """
    obs = output.metadata["observer"]
    if obs["oracle"] or obs["params"].get("rate_source") == "oracle":
        raise ConfigError("the default paper run must not use the oracle p-dot source",
                          "paper.base")
    return {"observer": obs["name"], "rate_source": obs["params"]["rate_source"],
            "oracle": bool(obs["oracle"])}


def build_metrics(plan: Plan, outputs: Mapping[str, RunOutput], q0s: np.ndarray,
                  scalar: Mapping[str, ScalarRun]) -> dict[str, Any]:
    """All measured content of the report (without the total wall time, added by the caller)."""
    base = outputs["base"]
    sweep, sweep_claims = sweep_metrics(plan, outputs, q0s)
    robots, robot_claims = robot_metrics(outputs)
    contact, contact_claims = contact_metrics(outputs, plan)
    claims = figure_claims(outputs, scalar) + sweep_claims + robot_claims + contact_claims
    runs = [run_summary(outputs[name], text) for name, text in TWOLINK_RUNS.items()]
    runs += [run_summary(outputs[rho_job_name(rho)], f"Fig. 4, ρ_ec = {fraction_label(rho)}")
             for rho in RHO_VALUES if rho_job_name(rho) in outputs]
    return {
        "schema": "arbitrary-time/paper-metrics", "schema_version": 1,
        "mode": "quick" if plan.quick else "full",
        "plan": {"twolink_duration_s": plan.twolink_duration,
                 "sweep_samples": plan.sweep_samples, "sweep_duration_s": plan.sweep_duration,
                 "robot_duration_s": plan.robot_duration,
                 "scalar_duration_s": plan.scalar_duration},
        "versions": base.metadata["versions"], "git_revision": base.metadata["git_revision"],
        "provenance": base.metadata.get("provenance"),
        "default_observer": check_default_observer(base),
        "bands": {k: {"band": b, "unit": u} for k, (b, u) in metrics.BANDS.items()},
        "conventions": {
            "settling_time": "first sample after which the error norm stays below the band "
                             "until the end of the run",
            "force_error": "true error tau_ext_hat - tau_ext (not the observer's s_o)",
            "switch_window_s": metrics.SWITCH_WINDOW,
            "force_recovery_requirement_s": FORCE_RECOVERY_REQUIREMENT,
            "scalar_band": C.SCALAR_BAND,
            "ratio_time_s": C.RATIO_TIME, "ratio_factor": C.RATIO_FACTOR,
            "flattening_tolerance": C.FLATTENING_TOLERANCE,
            "effort_tolerance": C.EFFORT_TOLERANCE,
            "sensitivity_bands": list(C.SENSITIVITY_BANDS),
        },
        "parameters": parameter_table(base),
        "runs": runs,
        "scalar_test": {"parameters": scalar_parameters(),
                        "peak_abs_u": {k: float(np.max(np.abs(r.u))) for k, r in
                                       scalar.items()}},
        "sweep": sweep,
        "robots": robots,
        "contact": contact,
        "claims": claims,
        "passed": overall(claims),
    }


def _joint_range(robot: str) -> tuple[list[float], list[float]]:
    model = load_robot(robot)
    return [float(x) for x in model.lower_limit], [float(x) for x in model.upper_limit]
