"""Contact tasks of the reproduction: press_slide_release on panda and ur5, in task space.

The paper's observer and sliding-mode controller run unchanged in their equations; the
reference is shaped by the task-space admittance on the in-loop wrench estimate (see
:mod:`arbitrary_time.scenarios`). Each arm runs the task twice: with the observer designed
for the task's switch windows (the scenario's ``CONTACT_OBSERVER``) and with the paper's
observer values (``paper_observer``).
Each run is judged by the theorem's claims under their premises (the force error within
T_α + T_o2 of its start and of each contact switch; e1 and s_ec counted from t0, the time the
estimate has re-entered its band, and also from t = 0), and by three task requirements: the
force estimate back in its band within ``FORCE_RECOVERY_REQUIREMENT`` of each switch, the
contact force at its target within ``FORCE_TOLERANCE`` while pressing and sliding, and every
joint torque within the URDF effort limit (no blow-up).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from .. import metrics
from ..functions import settling_time_bound
from ..model import load_robot
from ..scenarios import (
    FORCE_RECOVERY_REQUIREMENT,
    FORCE_TOLERANCE,
    PRESS_PHASES,
    TARGET_FORCE,
    scenario_config,
)
from . import claims as C
from .experiments import Job, Plan, RunOutput

#: (robot, scenario, paper_observer): the designed observer's runs first
CONTACT_RUNS = tuple((robot, "press_slide_release", paper) for paper in (False, True)
                     for robot in ("panda", "ur5"))
QUICK_PACE = 0.5  # the quick reproduction runs the same task twice as fast


def pace(plan: Plan) -> float:
    """Time scale of the contact tasks in this plan."""
    return QUICK_PACE if plan.quick else 1.0


def contact_job_name(robot: str, scenario: str, paper_observer: bool = False) -> str:
    """Name of the run of ``scenario`` on ``robot`` (with the paper's observer values)."""
    return f"{robot}_{scenario}" + ("_paper_observer" if paper_observer else "")


def contact_jobs(plan: Plan) -> list[Job]:
    """The contact tasks on panda and ur5, with each observer."""
    return [Job(contact_job_name(robot, name, paper),
                scenario_config(name, robot, pace(plan), paper_observer=paper))
            for robot, name, paper in CONTACT_RUNS]


def _plane(result) -> tuple[np.ndarray, np.ndarray]:
    env = result.metadata["config"]["environment_params"]
    n = np.array(env["normal"], dtype=float)
    return np.array(env["point"], dtype=float), n / np.linalg.norm(n)


def penetration(result) -> np.ndarray:
    """Depth of the tool below the surface, (N,) [m] (negative: above it)."""
    point, n = _plane(result)
    return (point - result["x_tool"]) @ n


def normal_forces(result) -> tuple[np.ndarray, np.ndarray]:
    """True and estimated force along the surface normal, (N,) each [N]."""
    _, n = _plane(result)
    return result["f_ext"] @ n, result["f_hat"][:, :3] @ n


def judged_window(result, plan_pace: float) -> np.ndarray:
    """Samples where the contact force is held to its target."""
    a, b = PRESS_PHASES.scaled(plan_pace).judged_window()
    t = result["t"]
    return (t >= a) & (t <= b)


def recovery_times(result) -> list[float | None]:
    """Per contact switch: time until the force error is back in its band for good [s]
    (None: not within 0.4 s).
    """
    t = result["t"]
    err = metrics.error_norm(result, "force_error")
    band = metrics.BANDS["force_error"][0]
    out: list[float | None] = []
    for s in metrics.switch_times(result):
        k, end = int(np.searchsorted(t, s)), int(np.searchsorted(t, s + 0.4))
        back = metrics.settling_time(t[k:end], err[k:end], band)
        out.append(None if back is None else back - float(s))
    return out


def force_error_through_inertia(result, robot: str, horizon: float = 0.15
                                ) -> tuple[float | None, float | None]:
    r"""After the first touch: (peak ‖s_ec‖, peak ‖∫ M⁻¹(τ_ext − τ̂_ext) dt‖) over ``horizon``
    [rad/s]. The controller cancels the dynamics with τ̂_ext, so the estimate's error enters
    the joint accelerations as :math:`M^{-1}(\tau_{ext} - \hat\tau_{ext})`; the second number
    is the velocity error that alone would cause.
    """
    import pinocchio as pin

    switches = metrics.switch_times(result)
    if switches.size == 0:
        return None, None
    t = result["t"]
    k0, k1 = (int(np.searchsorted(t, x)) for x in (switches[0], switches[0] + horizon))
    model = load_robot(robot)
    data = model.model.createData()
    err = result["tau_ext"][k0:k1] - result["tau_ext_hat"][k0:k1]
    acc = np.array([np.linalg.solve(pin.crba(model.model, data, q), e)
                    for q, e in zip(result["q"][k0:k1], err)])
    dt = np.diff(t[k0:k1 + 1])[:, None]
    drift = np.linalg.norm(np.cumsum(acc * dt, axis=0), axis=1)
    return (float(np.linalg.norm(result["s_ec"][k0:k1], axis=1).max()), float(drift.max()))


def settling_after_touch(result) -> dict[str, float | None] | None:
    r"""Lemma 1 restarted after the first touch, for s_ec and e1 [s].

    s_ec is pushed out of its band by the estimate's lag; from its peak
    :math:`\|s_{ec}\|_{pk}` Lemma 1 bounds the time to reach the band by
    :math:`T_{ec2}(1 - e^{-\|s_{ec}\|_{pk}^{\rho_{ec2}}})`. Reaching, not staying: the
    later phases (the slide, the lift-off) disturb it again. Returns ``s_ec_peak`` [rad/s],
    ``s_ec_peak_after_touch_s``, ``s_ec_back_after_peak_s`` (first time back in the band
    after the peak; None: never), ``s_ec_bound_from_peak_s``, ``e1_back_after_touch_s``
    (first time back in the band after the peak of e1) and ``e1_bound_s`` (T_ec1 + T_ec2);
    None without a touch or without the arbitrary-time surface's times.
    """
    params = result.metadata.get("controller", {}).get("params", {})
    switches = metrics.switch_times(result)
    if switches.size == 0 or not {"T_ec1", "T_ec2", "rho_ec2"} <= set(params):
        return None
    t = result["t"]
    k = int(np.searchsorted(t, switches[0]))
    s_ec = metrics.error_norm(result, "s_ec")[k:]
    e1 = metrics.error_norm(result, "e1")[k:]
    i, j = int(np.argmax(s_ec)), int(np.argmax(e1))
    s_ec_back = metrics.first_entry(t[k + i:], s_ec[i:], metrics.BANDS["s_ec"][0])
    e1_back = metrics.first_entry(t[k + j:], e1[j:], metrics.BANDS["e1"][0])
    return {"s_ec_peak": float(s_ec[i]), "s_ec_peak_after_touch_s": float(t[k + i] - t[k]),
            "s_ec_back_after_peak_s": None if s_ec_back is None else s_ec_back - t[k + i],
            "s_ec_bound_from_peak_s": settling_time_bound(float(s_ec[i]),
                                                          float(params["T_ec2"]),
                                                          float(params["rho_ec2"])),
            "e1_back_after_touch_s": None if e1_back is None else e1_back - t[k],
            "e1_bound_s": float(params["T_ec1"]) + float(params["T_ec2"])}


def tolerance_claim(claim_id: str, section: str, text: str, measured: float | None,
                    allowed: float, unit: str, detail: str) -> dict[str, Any]:
    """A claim that a measured maximum stays within ``allowed``."""
    return {"id": claim_id, "section": section, "text": text, "kind": "tolerance",
            "claim_type": "task", "premise": "task requirement (not a claim of the theorem)",
            "measured": measured, "allowed": allowed, "unit": unit, "detail": detail,
            "pass": bool(measured is not None and measured <= allowed)}


def contact_metrics(outputs: Mapping[str, RunOutput], plan: Plan
                    ) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Rows of physical diagnostics and the claims of every contact task."""
    rows, out = [], []
    for robot, scenario, paper in CONTACT_RUNS:
        name = contact_job_name(robot, scenario, paper)
        result = outputs[name].result()
        observer = "the paper's observer values" if paper else "observer designed for the task"
        section = f"{robot} / {scenario} (task-space admittance, {observer})"
        out += C.controller_claims(f"{name}.e1", section, "e1 within T_ec1 + T_ec2",
                                   name, result, "e1")
        out.append(C.settling_claim(f"{name}.force_error", section, "force estimate within "
                                    "T_α + T_o2 of its start and of each contact switch",
                                    name, result, "force_error"))
        out += C.controller_claims(f"{name}.s_ec", section, "s_ec within its Lemma-1 bound",
                                   name, result, "s_ec")
        out.append(C.recovery_claim(
            f"{name}.force_recovery", section, "task requirement: force estimate back in "
            f"its band within {1e3 * FORCE_RECOVERY_REQUIREMENT:g} ms of each contact switch",
            name, result, FORCE_RECOVERY_REQUIREMENT))
        f, f_hat = normal_forces(result)
        win = judged_window(result, pace(plan))
        dev = float(np.max(np.abs(f[win] - TARGET_FORCE))) if win.any() else None
        a, b = PRESS_PHASES.scaled(pace(plan)).judged_window()
        out.append(tolerance_claim(
            f"{name}.contact_force", section,
            f"contact force at its {TARGET_FORCE:g} N target while pressing and sliding",
            dev, FORCE_TOLERANCE * TARGET_FORCE, "N", f"max |f_n − F*| over [{a:g}, {b:g}] s"))
        limit = load_robot(robot).effort_limit
        ratio = float(np.max(np.abs(result["tau"]).max(axis=0) / limit))
        out.append(tolerance_claim(
            f"{name}.torque", section, "every joint torque within its URDF effort limit",
            ratio, 1.0, "", "max over joints of peak |τ_i| / limit_i"))
        row = contact_row(name, result, win, f, f_hat)
        row["s_ec_peak_after_touch"], row["integral_minv_force_error"] = \
            force_error_through_inertia(result, robot)
        row["after_touch"] = settling_after_touch(result)
        rows.append(row)
    return rows, out


def contact_row(name: str, result, win: np.ndarray, f: np.ndarray,
                f_hat: np.ndarray) -> dict[str, Any]:
    """Physical diagnostics of one contact task."""
    mask = metrics.switch_mask(result)
    t = result["t"]
    later = t >= metrics.bound_for(result, "force_error")[0]
    tool_err = np.linalg.norm(result["f_hat"][:, :3] - result["f_ext"], axis=1)
    point, n = _plane(result)
    observer = result.metadata.get("observer", {}).get("params", {})
    return {
        "run": name, "status": result.status,
        "observer": {k: observer.get(k) for k in ("T_o1", "T_o2", "implicit_injection")},
        "max_penetration_m": float(penetration(result).max()),
        "max_reference_depth_m": float(((point - result["x_d"]) @ n).max()),
        "force_in_window_N": ([float(f[win].mean()), float(f[win].min()), float(f[win].max())]
                              if win.any() else None),
        "max_wrench_error_N": float(tool_err[later & ~mask].max()),
        "max_wrench_error_in_windows_N": (float(tool_err[mask].max()) if mask.any()
                                          else None),
        "switch_times_s": [float(s) for s in metrics.switch_times(result)],
        "force_error_recovery_s": recovery_times(result),
        "force_error_bound_s": metrics.bound_for(result, "force_error")[0],
        "max_tracking_error_m": float(np.linalg.norm(result["x_tool"] - result["x_r"],
                                                     axis=1).max()),
        "max_compliance_m": float(np.linalg.norm(result["x_r"] - result["x_d"], axis=1).max()),
        "peak_alpha_o": float(result["alpha_o"].max()),
        "peak_torque": float(np.abs(result["tau"]).max()),
    }
