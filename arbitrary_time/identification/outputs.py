"""The identification's folder, written as one unit (nothing is left on failure):
``model.urdf``, ``friction.toml``, ``identification.json``, ``torque.png`` (+ ``torque.csv``,
the plotted data). The URDF must pass the dynamics check of ``atc-sim check`` first.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..check import check_robot, require_pass
from ..files import output_lock, staged_directory
from ..model import load_robot
from .friction import FRICTION_FILE
from .identify import Fit, Identification, summary

URDF_FILE = "model.urdf"
SUMMARY_FILE = "identification.json"
FIGURE_FILE = "torque.png"
FILES = frozenset({URDF_FILE, FRICTION_FILE, SUMMARY_FILE, FIGURE_FILE, "torque.csv"})


def write_identification(result: Identification, out: str | Path) -> Path:
    """Check the identified URDF, then publish the folder ``out``.

    Raises:
        CheckFailed: the identified URDF fails ``atc-sim check``'s identities (nothing written).
        OutputError, ResultIOError: the folder cannot be written.
    """
    out = Path(out)
    with output_lock(out), staged_directory(out, FILES) as new:
        (new / URDF_FILE).write_text(result.urdf)
        model = load_robot(new / URDF_FILE, lock=list(result.model.locked_joints),
                           gravity=result.model.gravity, package_dirs=result.model.package_dirs)
        report = check_robot(model)
        require_pass(report)
        (new / FRICTION_FILE).write_text(result.friction.to_toml())
        data = summary(result)
        data["check"] = {"passed": report.passed, "defects": [str(d) for d in model.defects]}
        (new / SUMMARY_FILE).write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
        torque_figure(result, new / FIGURE_FILE)
    return out


def torque_figure(result: Identification, path: Path) -> None:
    """Measured (filtered) against predicted torque per joint; validation data if given."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..figure_files import save_figure

    fits: list[tuple[str, Fit]] = [("identification", result.fit)]
    if result.validation is not None:
        fits.append(("validation", result.validation))
    nv = result.model.nv
    fig, axes = plt.subplots(nv, len(fits), figsize=(6 * len(fits), 1.8 * nv + 1),
                             squeeze=False, sharex="col")
    for col, (label, fit) in enumerate(fits):
        rms = result.rms(fit)
        for i, name in enumerate(result.model.joint_names):
            ax = axes[i, col]
            ax.plot(fit.data.t, fit.measured[:, i], lw=1.0, label="measured (filtered)")
            ax.plot(fit.data.t, fit.predicted[:, i], lw=0.8, ls="--", label="predicted")
            ax.set_title(f"{label}: {name} (RMS {rms[i]:.3g} N m)", fontsize=8)
            ax.set_ylabel("N m", fontsize=8)
            ax.tick_params(labelsize=7)
        axes[-1, col].set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, "png")


def residual_text(result: Identification) -> str:
    """Lines printed by the command: condition number, regrouping, parameters, RMS."""
    est = result.estimate
    lines = [f"condition number of the base regressor: {result.condition:.4g}",
             f"{result.base.count} base parameters (regrouping):",
             *(f"  {line}" for line in result.base.regrouping()),
             "parameters (weighted LS +- standard error; physically consistent):"]
    for k, name in enumerate(est.names):
        lines.append(f"  {name:28s} {est.x_ls[k]: .6g} +- {est.se[k]:.3g};  "
                     f"{est.x_consistent[k]: .6g}")
    for label, fit in (("identification", result.fit), ("validation", result.validation)):
        if fit is None:
            continue
        rms = result.rms(fit)
        lines.append(f"torque residual RMS on the {label} data [N m]: " + ", ".join(
            f"{n} {v:.3g}" for n, v in zip(result.model.joint_names, rms)))
    lines.append(f"consistent fit / LS residual sum of squares: {est.cost_ratio:.6g}")
    masses = ", ".join(f"{k} {v:.4g}" for k, v in result.body_masses().items())
    lines.append(f"identified body masses [kg]: {masses}")
    return "\n".join(lines) + ("" if np.isfinite(result.condition) else "\n")
