"""The real-world conditions of the robustness issue, reproduced with configuration keys only.

Each row is the paper's 2-link experiment (``paper_setting.toml``) with one ``[plant]``,
``[sensor]``, rate or limit setting; the columns are measured on the run. Takes about a
minute. Run: ``python examples/realworld_table.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from arbitrary_time import SimulationDiverged, load_config_file, simulate
from arbitrary_time.metrics import error_norm, measure

BASE = load_config_file(Path(__file__).with_name("paper_setting.toml"))
ROWS = {
    "nominal": {},
    "model masses x1.2 = plant masses x1/1.2": {"plant": {"mass_scale": 1 / 1.2}},
    "model masses x0.8 = plant masses x1/0.8": {"plant": {"mass_scale": 1 / 0.8}},
    "velocity noise 1e-5 rad/s": {"sensor": {"noise_dq": 1e-5}},
    "velocity noise 1e-5 rad/s, levant": {"sensor": {"noise_dq": 1e-5},
                                          "observer_params": {"rate_source": "levant"}},
    "position noise 1e-5 rad": {"sensor": {"noise_q": 1e-5}},
    "control period 1 ms (plant 0.1 ms)": {"control_period": 1e-3, "plant_step": 1e-4},
    "control period 1 ms, implicit_injection": {
        "control_period": 1e-3, "plant_step": 1e-4,
        "observer_params": {"implicit_injection": True}},
    "control period 1 ms, implicit_injection, oracle (ablation)": {
        "control_period": 1e-3, "plant_step": 1e-4,
        "observer_params": {"implicit_injection": True, "rate_source": "oracle"}},
    "control period 0.5 ms (plant 0.1 ms)": {"control_period": 5e-4, "plant_step": 1e-4},
    "torque limit 30 N m": {"torque_limit": [30.0]},
    "torque limit 30 N m, freeze_on_saturation": {
        "torque_limit": [30.0], "observer_params": {"freeze_on_saturation": True}},
}


def _s(x: float | None) -> str:
    return "never" if x is None else f"{x:.2f} s"


def main() -> None:
    print("| condition | status | e1 settles | s_ec settles | force error settles | "
          "median force error after 2 s | max e1 after 2 s | max alpha_o |")
    print("|---|---|---|---|---|---|---|---|")
    for name, keys in ROWS.items():
        try:
            result = simulate(BASE.replace(**keys))
            status = "completed"
        except SimulationDiverged as exc:
            result = exc.result
            status = f"diverged at {exc.time:.2f} s"
        t = result["t"]
        late = t > 2.0
        force = error_norm(result, "force_error")
        e1 = error_norm(result, "e1")
        med = f"{np.median(force[late]):.3g} N m" if late.any() else "-"
        top = f"{e1[late].max():.2g} rad" if late.any() else "-"
        print(f"| {name} | {status} | {_s(measure(result, 'e1')['measured_s'])} | "
              f"{_s(measure(result, 's_ec')['measured_s'])} | "
              f"{_s(measure(result, 'force_error')['measured_s'])} | {med} | {top} | "
              f"{result['alpha_o'].max():.5g} |")


if __name__ == "__main__":
    main()
