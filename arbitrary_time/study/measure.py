"""What the study measures in each cell, and the verdict: does the method hold there?

Per cell: e1 settling time against the paper's bound T_ec1 + T_ec2 (the same target for the
computed-torque baseline, which has no bound of its own), the RMS of the true force-estimate
error ‖τ̂_ext − τ_ext‖ after T_o2 (contact-switch windows left out, as in the paper's force
claims), the peak torque and whether the run diverged. A cell *holds* when the run completes,
e1 settles within the target and the force RMS stays below the force band (1e-2 N m). A cell
whose run the simulator refuses before its first step (the sampling check of
:mod:`arbitrary_time.sampling_check`: the sensor's noise beyond what the explicit Φ2 step
takes) is a FAIL with status ``refused``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..controllers import ArbitraryTimeSMCParams
from ..metrics import BANDS, error_norm, measure, switch_mask
from ..observers import ArbitraryTimeParams
from ..results import SimulationResult

FORCE_RMS_BAND = BANDS["force_error"][0]  # [N m]
_SMC = ArbitraryTimeSMCParams()
E1_TARGET = float(_SMC.T_ec1 + _SMC.T_ec2)  # [s], the paper's e1 bound (3 s)
FORCE_FROM = float(ArbitraryTimeParams().T_o2)  # [s], T_o2: the force window starts here


def cell_metrics(result: SimulationResult, horizon_factor: float = 3.0) -> dict[str, Any]:
    """The cell's numbers (JSON-ready: None where a quantity does not exist).

    ``horizon_limited``: the run is shorter than ``horizon_factor`` times the e1 target, so
    a settling seen by its end may not last (a verdict of that cell is provisional).
    """
    t = result["t"]
    e1 = measure(result, "e1")
    params = result.metadata.get("observer", {}).get("params", {})
    start = float(params.get("T_o2", FORCE_FROM))
    window = (t >= start) & ~switch_mask(result)
    fe = error_norm(result, "force_error")[window]
    diverged = result.status != "completed"
    force_rms = float(np.sqrt(np.mean(fe ** 2))) if fe.size and not diverged else None
    e1_s = e1["measured_s"]
    tau = result["tau"]
    out = {
        "status": result.status,
        "diverged": diverged,
        "ended_at_s": float(t[-1]) if len(t) else 0.0,
        "e1_settling_s": e1_s,
        "e1_target_s": E1_TARGET,
        "e1_ok": bool(not diverged and e1_s is not None and e1_s <= E1_TARGET),
        "force_rms": force_rms,
        "force_ok": bool(force_rms is not None and force_rms < FORCE_RMS_BAND),
        "peak_torque": float(np.abs(tau).max()) if tau.size else None,
        "alpha_max": float(result["alpha_o"].max()) if "alpha_o" in result and len(t) else None,
        "oracle": bool(result.metadata.get("observer", {}).get("oracle")),
        "horizon_limited": bool(float(result.metadata.get("config", {}).get(
            "duration", t[-1] if len(t) else 0.0)) < horizon_factor * E1_TARGET),
    }
    out["holds"] = bool(out["e1_ok"] and out["force_ok"])
    for k, v in out.items():
        if isinstance(v, float) and not math.isfinite(v):
            out[k] = None
    return out


def refused_metrics(duration: float, reason: str, horizon_factor: float = 3.0
                    ) -> dict[str, Any]:
    """The numbers of a cell refused before its first step (status ``refused``, no run):
    nothing measured, nothing held; ``reason`` is the simulator's message.
    """
    return {"status": "refused", "diverged": False, "ended_at_s": 0.0, "e1_settling_s": None,
            "e1_target_s": E1_TARGET, "e1_ok": False, "force_rms": None, "force_ok": False,
            "peak_torque": None, "alpha_max": None, "oracle": False,
            "horizon_limited": bool(duration < horizon_factor * E1_TARGET), "holds": False,
            "refusal": reason}
