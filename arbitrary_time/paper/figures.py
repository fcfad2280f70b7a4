"""The paper's figures, redrawn from the reproduction's runs (matplotlib, Agg; PNG, SVG or PDF).

Each figure's data is saved beside it as CSV (:mod:`arbitrary_time.figure_files`).

Every panel has labelled axes with units. A designed settling-time bound is drawn as a
dashed vertical line (horizontal when time is on the y axis), and the error band as a
dotted horizontal line on log-scale panels. Torque plots name the robot's parameter set in
the figure title.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402
from mpl_toolkits.axes_grid1.inset_locator import inset_axes  # noqa: E402

from .. import metrics  # noqa: E402
from ..figure_files import FORMATS, log_floor, save_figure  # noqa: E402
from ..functions import settling_time_bound  # noqa: E402
from ..results import SimulationResult  # noqa: E402
from ..robots import ROBOTS  # noqa: E402
from . import claims as C  # noqa: E402
from .analysis import fraction_label, rho_runs  # noqa: E402
from .experiments import (  # noqa: E402
    ROBOT_RUNS,
    RunOutput,
    robot_job_name,
    sweep_job_name,
)
from .scalar import ScalarRun  # noqa: E402

if TYPE_CHECKING:
    from matplotlib.typing import RcKeyType

JOINT_COLORS = ("tab:blue", "tab:orange")
FLOOR_DECADES = 6  # log-scale panels show this many decades below the band (and say so)
STYLE: dict[RcKeyType, Any] = {
    "font.size": 10, "axes.titlesize": 10, "axes.labelsize": 10, "legend.fontsize": 8,
    "xtick.labelsize": 9, "ytick.labelsize": 9, "axes.grid": True, "grid.alpha": 0.3,
    "lines.linewidth": 1.3, "figure.titlesize": 12, "legend.framealpha": 0.85,
}
ROBOT_STYLES = {("joint_spring", True): ("tab:purple", "-"),
                ("joint_spring", False): ("tab:olive", ":")}  # (environment, default offset)
INSET_BOTTOM = {"lower": 0.16, "upper": 0.42}  # axes fraction of the inset's lower edge
UNITS = {"e1": "rad", "s_ec": "rad/s", "force_error": "N m", "e_vir": "N m s"}
TEX = {"e1": r"$\|e_1\|$", "s_ec": r"$\|s_{ec}\|$",
       "force_error": r"$\|\hat\tau_{ext}-\tau_{ext}\|$", "e_vir": r"$\|e_{vir}\|$"}


# --------------------------------------------------------------------------------------------
def _panel(ax, letter: str, title: str) -> None:
    ax.set_title(f"({letter}) {title}", loc="left")


def _bound(ax, x: float | None, label: str, color: str = "k") -> None:
    """A dashed vertical line at a designed bound, labelled along its top."""
    if x is None:
        return
    ax.axvline(x, ls="--", color=color, lw=1.0, zorder=1)
    ax.annotate(label, (x, 0.98), xycoords=("data", "axes fraction"), xytext=(-2, 0),
                textcoords="offset points", ha="right", va="top", rotation=90, fontsize=8,
                color=color)


def _band(ax, band: float) -> None:
    ax.axhline(band, ls=":", color="0.35", lw=1.0, zorder=1)


def _log_norm(ax, t: np.ndarray, norm: np.ndarray, floor: float, **kw: Any) -> None:
    """log ‖x(t)‖ shown down to ``floor``; points below it are noted on the panel."""
    with np.errstate(divide="ignore"):
        ax.semilogy(t, norm, **kw)
    log_floor(ax, floor)


def _log_error(ax, run: SimulationResult, quantity: str, **kw: Any) -> None:
    """log ‖x(t)‖ of a recorded error, shown down to FLOOR_DECADES decades below its band."""
    _log_norm(ax, run["t"], metrics.error_norm(run, quantity),
              metrics.BANDS[quantity][0] * 10.0 ** -FLOOR_DECADES, **kw)


def _set_name(result: SimulationResult) -> str:
    """The robot and its parameter set, e.g. "twolink: ... Set A (uniform 1 kg, 1 m rods)"."""
    name = result.metadata["robot"]["name"]
    return f"{name}: {ROBOTS[name].description}"


def _suptitle(fig, title: str, subtitle: str) -> None:
    fig.suptitle(f"{title}\n{subtitle}", linespacing=1.5)


def _per_joint(ax, t, x, label: str, style: str = "-", **kw: Any) -> None:
    for i in range(x.shape[1]):
        ax.plot(t, x[:, i], style, color=JOINT_COLORS[i % len(JOINT_COLORS)],
                label=f"{label}$_{{,{i + 1}}}$", **kw)


def _log_inset(ax, run: SimulationResult, quantity: str, region: str = "lower") -> None:
    """An inset of log ‖x‖ over the whole horizon (its band and bound) at the right of ``ax``,
    in its ``"lower"`` or ``"upper"`` part.
    """
    bottom = INSET_BOTTOM[region]
    inset = inset_axes(ax, width="100%", height="100%", loc="lower left",
                       bbox_to_anchor=(0.47, bottom, 0.5, 0.46), bbox_transform=ax.transAxes,
                       borderpad=0)
    _log_error(inset, run, quantity, color="k", lw=0.8)
    _band(inset, metrics.BANDS[quantity][0])
    bound = _bound_of(run, quantity)
    if bound is not None:
        inset.axvline(bound, ls="--", color="k", lw=0.9)
    inset.set_ylabel(TEX[quantity] + " (log)", fontsize=7)
    _inset_style(inset)


def _inset_style(inset) -> None:
    """Small ticks, an opaque background, drawn above the parent's lines."""
    inset.tick_params(labelsize=7)
    inset.xaxis.set_major_locator(MaxNLocator(4))
    inset.set_facecolor("white")
    inset.set_zorder(5)
    inset.grid(True, alpha=0.3)


def _save(fig, path: Path) -> Path:
    """The figure as ``path`` (its suffix gives the format) and its data as CSV beside it."""
    return save_figure(fig, path, path.suffix.lstrip("."))


def _bound_of(result: SimulationResult, quantity: str) -> float | None:
    return metrics.bound_for(result, quantity)[0]


# --------------------------------------------------------------------------------------------
def fig2(base: SimulationResult, path: Path) -> Path:
    """Fig. 2: force estimate, its error, e_vir and the admittance-modified reference."""
    t = base["t"]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.4), constrained_layout=True)
    rate = base.metadata["observer"]["params"]["rate_source"].replace("_", " ")
    _suptitle(fig, "Fig. 2 — arbitrary-time force observer",
              f"{_set_name(base)}; ṗ from the {rate}")
    t_o2 = _bound_of(base, "force_error")
    ax = axes[0, 0]
    _per_joint(ax, t, base["tau_ext_hat"], r"$\hat\tau_{ext}$")
    _per_joint(ax, t, base["tau_ext"], r"$\tau_{ext}$", "--", lw=1.0)
    _bound(ax, t_o2, "$T_{o2}$")
    ax.set(xlabel="time [s]", ylabel="joint torque [N m]")
    ax.legend(ncol=2, loc="upper right")
    _panel(ax, "a", r"estimate $\hat\tau_{ext} = v_F$ (solid) vs true $\tau_{ext}$ (dashed)")
    ax = axes[0, 1]
    _per_joint(ax, t, base["tau_ext_hat"] - base["tau_ext"], r"$\hat\tau_{ext}-\tau_{ext}$")
    _bound(ax, t_o2, "$T_{o2}$")
    ax.set(xlabel="time [s]", ylabel="estimation error [N m]")
    ax.legend(loc="lower left")
    _log_inset(ax, base, "force_error")
    _panel(ax, "b", r"$s_o$, plotted as the true error $\hat\tau_{ext}-\tau_{ext}$")
    ax = axes[1, 0]
    _per_joint(ax, t, base["e_vir"], r"$e_{vir}$")
    _bound(ax, _bound_of(base, "e_vir"), "$T_{o1}+T_{o2}$")
    ax.set(xlabel="time [s]", ylabel=r"$e_{vir}$ [N m s]")
    ax.legend(loc="lower left")
    _log_inset(ax, base, "e_vir")
    _panel(ax, "c", r"virtual error $e_{vir} = \xi - p$")
    ax = axes[1, 1]
    ax.plot(t, base["q_d"][:, 0], "-", color="tab:blue", label=r"$q_{1d}$ (desired)")
    ax.plot(t, base["q_r"][:, 0], ":", color="tab:green", lw=2.0,
            label=r"$q_{1r}$ (admittance output)")
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set(xlabel="time [s]", ylabel="joint 1 position [rad]")
    ax.legend(loc="lower left")
    _panel(ax, "d", r"reference reshaped by the admittance where $q_1 > q_{e1} = 0$")
    return _save(fig, path)


def fig3(base: SimulationResult, fast: SimulationResult, path: Path) -> Path:
    """Fig. 3: s_ec and e1 for T_ec1 = T_ec2 = 1.5 s and the fast setting."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.4), constrained_layout=True)
    _suptitle(fig, "Fig. 3 — arbitrary-time tracking for two settling times",
              _set_name(base))
    for col, run in enumerate((base, fast)):
        tec = run.metadata["controller"]["params"]["T_ec1"]
        for row, (key, symbol) in enumerate((("s_ec", "s_{ec}"), ("e1", "e_1"))):
            ax = axes[row, col]
            _per_joint(ax, run["t"], run[key], f"${symbol}$")
            _bound(ax, _bound_of(run, key),
                   "Lemma 1" if key == "s_ec" else "$T_{ec1}+T_{ec2}$")
            ax.set(xlabel="time [s]", ylabel=f"${symbol}$ [{UNITS[key]}]")
            ax.legend(loc="upper right")
            _log_inset(ax, run, key)
            _panel(ax, "abcd"[2 * row + col],
                   f"${symbol}$ with $T_{{ec1}} = T_{{ec2}}$ = {tec:g} s")
    return _save(fig, path)


def fig4(by_rho: Mapping[float, SimulationResult], path: Path) -> Path:
    """Fig. 4: e1 for ρ_ec1 = ρ_ec2 in RHO_VALUES, and the measured settling times."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.4), constrained_layout=True)
    any_run = next(iter(by_rho.values()))
    tec = any_run.metadata["controller"]["params"]["T_ec1"]
    _suptitle(fig, rf"Fig. 4 — influence of $\rho_{{ec1}} = \rho_{{ec2}}$ "
                   rf"($T_{{ec1}} = T_{{ec2}}$ = {tec:g} s)", _set_name(any_run))
    colors = plt.cm.viridis(np.linspace(0.0, 0.85, len(by_rho)))
    bound = _bound_of(any_run, "e1")
    for color, (rho, run) in zip(colors, by_rho.items()):
        label = rf"$\rho$ = {fraction_label(rho)}"
        for j in range(2):
            axes[0, j].plot(run["t"], run["e1"][:, j], color=color, label=label)
        _log_error(axes[1, 0], run, "e1", color=color, label=label)
    for j in range(2):
        ax = axes[0, j]
        _bound(ax, bound, "$T_{ec1}+T_{ec2}$")
        ax.set(xlabel="time [s]", ylabel=f"$e_{{1,{j + 1}}}$ [rad]")
        ax.legend(loc="center right")
        _panel(ax, "ab"[j], f"joint {j + 1} tracking error $e_{{1,{j + 1}}}$")
    ax = axes[1, 0]
    _band(ax, metrics.BANDS["e1"][0])
    _bound(ax, bound, "$T_{ec1}+T_{ec2}$")
    ax.set(xlabel="time [s]", ylabel=r"$\|e_1\|$ [rad]")
    ax.legend(loc="center right")
    _panel(ax, "c", r"$\|e_1\|$, log scale (dotted: band)")
    _settling_bars(axes[1, 1], by_rho, colors, bound)
    return _save(fig, path)


def _settling_bars(ax, by_rho: Mapping[float, SimulationResult], colors,
                   bound: float | None) -> None:
    """Fig. 4(d): measured settling time of e1 against ρ, with the bound (if there is one)."""
    band = metrics.BANDS["e1"][0]
    times = [metrics.measure(run, "e1")["measured_s"] for run in by_rho.values()]
    heights = [np.nan if x is None else x for x in times]
    ax.bar([fraction_label(r) for r in by_rho], heights, color=colors, width=0.6)
    for i, h in enumerate(heights):
        ax.annotate(f"{h:.3f} s", (i, h), xytext=(0, 3), textcoords="offset points",
                    ha="center", fontsize=8)
    ax.set(xlabel=r"$\rho_{ec1} = \rho_{ec2}$",
           ylabel=rf"time until $\|e_1\|$ < {band:g} rad [s]")
    if bound is not None:
        ax.axhline(bound, ls="--", color="k", lw=1.0, label="$T_{ec1}+T_{ec2}$ (bound)")
        ax.set_ylim(0.0, 1.15 * bound)
        ax.legend(loc="upper left")
    _panel(ax, "d", "measured settling time against ρ")


def fig5(scalar: Mapping[str, ScalarRun], ours: SimulationResult, other: SimulationResult,
         path: Path) -> Path:
    """Fig. 5: scalar test (a, b) and the robot with ours vs the controller of [13] (c, d)."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.4), constrained_layout=True)
    _suptitle(fig, "Fig. 5 — ours vs the predefined-time design of [13]",
              f"(a, b) scalar test; (c, d) {_set_name(ours)}")
    _scalar_panels(axes[0, 0], axes[0, 1], scalar)
    runs = ((ours, "tab:red", "-", "ours", "Lemma 1"),
            (other, "tab:blue", "--", "[13]", "$T_c$"))
    ax = axes[1, 0]
    for run, color, ls, name, bound_name in runs:
        for j in range(run["s_ec"].shape[1]):
            ax.plot(run["t"], run["s_ec"][:, j], ls, color=color, alpha=1.0 / (1 + j),
                    label=f"{name}, joint {j + 1}")
        _bound(ax, _bound_of(run, "s_ec"), bound_name, color=color)
    ax.set(xlabel="time [s]", ylabel="$s_{ec}$ [rad/s]")
    e1_bound = _bound_of(ours, "e1")
    ax.set_xlim(0.0, ours["t"][-1] if e1_bound is None else min(ours["t"][-1], 2.0 * e1_bound))
    ax.legend(loc="center right", ncol=2)
    _panel(ax, "c", "sliding variable $s_{ec}$ (joint 2 lighter)")
    ax = axes[1, 1]
    for run, color, ls, name, _ in runs:
        _log_error(ax, run, "e1", color=color, ls=ls, label=name)
    _band(ax, metrics.BANDS["e1"][0])
    _bound(ax, _bound_of(ours, "e1"), "$T_{ec1}+T_{ec2}$", color="tab:red")
    ax.axvline(C.RATIO_TIME, ls="-.", color="0.4", lw=0.9,
               label=f"t = {C.RATIO_TIME:g} s (compared)")
    ax.set(xlabel="time [s]", ylabel=r"$\|e_1\|$ [rad]")
    ax.legend(loc="lower left")
    _panel(ax, "d", r"$\|e_1\|$: finite time (ours) vs exponential ([13])")
    return _save(fig, path)


def _scalar_panels(ax_e, ax_u, scalar: Mapping[str, ScalarRun]) -> None:
    """Fig. 5(a, b): error and control input of the scalar test."""
    styles = {"ours": ("tab:red", "-", "Lemma 1"), "predefined": ("tab:blue", "--", "$T_c$")}
    for key, run in scalar.items():
        color, ls, bound_name = styles[key]
        ax_e.plot(run.t, run.e, ls, color=color, label=run.label)
        ax_u.plot(run.t, run.u, ls, color=color, label=run.label)
        _bound(ax_e, run.bound_s, bound_name, color=color)
    ax_e.set(xlabel="time [s]", ylabel="tracking error $e = x - x_d$")
    ax_e.legend(loc="upper right")
    inset = inset_axes(ax_e, width="45%", height="40%", loc="center right", borderpad=1.2)
    for key, run in scalar.items():
        color, ls, _ = styles[key]
        _log_norm(inset, run.t, np.abs(run.e), C.SCALAR_BAND * 10.0 ** -FLOOR_DECADES,
                  color=color, ls=ls, lw=1.0)
    inset.axhline(C.SCALAR_BAND, ls=":", color="0.35", lw=1.0)
    inset.set_ylabel("|e| (log)", fontsize=7)
    _inset_style(inset)
    _panel(ax_e, "a", r"scalar test $\dot x = u$, $x_d = 0.5\sin 0.4t$: error")
    ax_u.set(xlabel="time [s]", ylabel="control input u [1/s]")
    ax_u.legend(loc="lower right")
    _panel(ax_u, "b", "scalar test: control input")


def fig_momentum(ours: SimulationResult, momentum: SimulationResult, path: Path) -> Path:
    """The paper's observer against the classical momentum observer on the same experiment."""
    gain = momentum.metadata["observer"]["params"]["gain"]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.4), constrained_layout=True)
    _suptitle(fig, f"Classical momentum observer (K = {gain:g} 1/s) in place of the paper's",
              f"{_set_name(ours)}; same controller, admittance and environment")
    t = momentum["t"]
    ax = axes[0, 0]
    _per_joint(ax, t, momentum["tau_ext_hat"], r"$\hat\tau_{ext}$")
    _per_joint(ax, t, momentum["tau_ext"], r"$\tau_{ext}$", "--", lw=1.0)
    ax.set(xlabel="time [s]", ylabel="joint torque [N m]")
    ax.legend(ncol=2, loc="upper right")
    _panel(ax, "a", r"momentum observer: $\hat\tau_{ext}$ (solid) vs $\tau_{ext}$ (dashed)")
    runs = ((ours, "tab:red", "-", "paper's observer"),
            (momentum, "tab:blue", "--", f"momentum observer, K = {gain:g}"))
    ax = axes[0, 1]
    for run, color, ls, name in runs:
        _log_error(ax, run, "force_error", color=color, ls=ls, lw=0.9, label=name)
    _band(ax, metrics.BANDS["force_error"][0])
    _bound(ax, _bound_of(ours, "force_error"), "$T_{o2}$", color="tab:red")
    ax.set(xlabel="time [s]", ylabel=TEX["force_error"] + " [N m]")
    ax.legend(loc="upper right")
    _panel(ax, "b", "force estimation error (dotted: band)")
    ax = axes[1, 0]
    _per_joint(ax, t, momentum["e1"], "$e_1$")
    ax.set(xlabel="time [s]", ylabel="$e_1$ [rad]")
    ax.legend(loc="upper right")
    _panel(ax, "c", "tracking error $e_1$ with the momentum observer")
    ax = axes[1, 1]
    for run, color, ls, name in runs:
        _log_error(ax, run, "e1", color=color, ls=ls, label=name)
    _band(ax, metrics.BANDS["e1"][0])
    _bound(ax, _bound_of(ours, "e1"), "$T_{ec1}+T_{ec2}$", color="tab:red")
    ax.set(xlabel="time [s]", ylabel=r"$\|e_1\|$ [rad]")
    ax.legend(loc="center right")
    _panel(ax, "d", r"$\|e_1\|$ with either observer")
    return _save(fig, path)


def fig_robots(outputs: Mapping[str, RunOutput], path: Path) -> Path:
    """Panda and UR5: ‖e1‖ and the force error of every run (log scale)."""
    robots = list(dict.fromkeys(robot for robot, _, _ in ROBOT_RUNS))
    fig, axes = plt.subplots(len(robots), 2, figsize=(11, 3.8 * len(robots) + 0.6),
                             constrained_layout=True, squeeze=False)
    _suptitle(fig, "Beyond the 2-link arm: the same observer and controller, sinusoid "
                   "reference", "; ".join(f"{r}: {ROBOTS[r].description}" for r in robots))
    letters = iter("abcdefgh")
    for row, robot in enumerate(robots):
        for col, quantity in enumerate(("e1", "force_error")):
            ax = axes[row, col]
            for r, env, offset in ROBOT_RUNS:
                if r != robot:
                    continue
                run = outputs[robot_job_name(robot, env, offset)].result()
                color, ls = ROBOT_STYLES.get((env, offset is None), ("tab:gray", "-."))
                label = env.replace("_", " ") + \
                    f", offset {run.metadata['config']['initial_offset']:g} rad"
                _log_error(ax, run, quantity, color=color, ls=ls, lw=1.0, label=label)
            _band(ax, metrics.BANDS[quantity][0])
            _bound(ax, _bound_of(run, quantity),
                   "$T_{ec1}+T_{ec2}$" if quantity == "e1" else "$T_{o2}$")
            ax.set(xlabel="time [s]", ylabel=f"{TEX[quantity]} [{UNITS[quantity]}]")
            ax.legend(loc="lower left" if quantity == "e1" else "upper right")
            what = "tracking error" if quantity == "e1" else "force estimation error"
            _panel(ax, next(letters), f"{robot}: {what} (dotted: band)")
    return _save(fig, path)


def fig_contact(outputs: Mapping[str, RunOutput], path: Path) -> Path:
    """press_slide_release on panda and ur5 with the designed observer: contact force true vs
    estimated, penetration, task-space errors; and the force-estimate error at the touch with
    the designed observer and with the paper's values.
    """
    from ..scenarios import TARGET_FORCE
    from .contact import CONTACT_RUNS, contact_job_name, normal_forces, penetration

    designed = [(robot, scenario) for robot, scenario, paper in CONTACT_RUNS if not paper]
    fig, axes = plt.subplots(len(designed), 4, figsize=(18, 3.6 * len(designed) + 0.6),
                             constrained_layout=True, squeeze=False)
    _suptitle(fig, "Contact in task space: press 10 N on a 10 kN/m surface, slide 8 cm, lift",
              "the paper's observer (designed for the task) and controller; task-space "
              r"admittance on $\hat F = (J^T)^+\hat\tau_{ext}$")
    letters = iter("abcdefghijklmnop")
    for row, (robot, scenario) in enumerate(designed):
        run = outputs[contact_job_name(robot, scenario)].result()
        t = run["t"]
        f, f_hat = normal_forces(run)
        ax = axes[row, 0]
        ax.plot(t, f, color="tab:blue", label="true $f_n$")
        ax.plot(t, f_hat, color="tab:red", ls="--", label=r"estimated $\hat F_n$")
        ax.axhline(TARGET_FORCE, ls=":", color="0.35", lw=1.0, label="target")
        ax.set(xlabel="time [s]", ylabel="normal force [N]")
        ax.legend(loc="upper right")
        _panel(ax, next(letters), f"{robot}: contact force")
        ax = axes[row, 1]
        ax.plot(t, 1e3 * penetration(run), color="tab:green", label="tool")
        point = np.array(run.metadata["config"]["environment_params"]["point"])
        ax.plot(t, 1e3 * (point[2] - run["x_d"][:, 2]), color="0.4", ls="--",
                label="reference $x_d$")
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set(xlabel="time [s]", ylabel="depth below the surface [mm]")
        ax.legend(loc="upper right")
        _panel(ax, next(letters), f"{robot}: penetration")
        ax = axes[row, 2]
        floor = 1e-9
        _log_norm(ax, t, np.linalg.norm(run["x_tool"] - run["x_r"], axis=1), floor,
                  color="tab:purple", label=r"tracking $\|x - x_r\|$")
        _log_norm(ax, t, np.linalg.norm(run["x_r"] - run["x_d"], axis=1), floor,
                  color="tab:orange", label=r"compliance $\|x_r - x_d\|$")
        ax.set(xlabel="time [s]", ylabel="task-space error [m]")
        ax.legend(loc="lower right")
        _panel(ax, next(letters), f"{robot}: task-space errors")
        _touch_panel(axes[row, 3], run,
                     outputs[contact_job_name(robot, scenario, True)].result())
        _panel(axes[row, 3], next(letters), f"{robot}: force estimate at the touch")
    return _save(fig, path)


def _touch_panel(ax, designed: SimulationResult, paper: SimulationResult,
                 before: float = 0.02, after: float = 0.15) -> None:
    """‖τ̂_ext − τ_ext‖ from ``before`` s ahead of the first touch to ``after`` s past it, for
    the designed observer and the paper's values, with the band and the switch window.
    """
    band = metrics.BANDS["force_error"][0]
    for run, color, label in ((designed, "tab:red", "designed observer"),
                              (paper, "tab:gray", "paper's observer values")):
        touch = float(metrics.switch_times(run)[0])
        t = run["t"]
        k = (t >= touch - before) & (t <= touch + after)
        _log_norm(ax, 1e3 * (t[k] - touch), metrics.error_norm(run, "force_error")[k],
                  band * 10.0 ** -FLOOR_DECADES, color=color, label=label)
    ax.axhline(band, ls=":", color="0.35", lw=1.0, label="band")
    ax.axvspan(0.0, 1e3 * metrics.SWITCH_WINDOW, color="0.85", zorder=0,
               label="switch window")
    ax.set(xlabel="time after the touch [ms]", ylabel="force error [N m]")
    ax.legend(loc="upper right")


def fig_sweep(outputs: Mapping[str, RunOutput], sweep: Mapping[str, Any], path: Path) -> Path:
    """Initial-condition sweep: settling times against ‖s_ec(0)‖, and every ‖e1(t)‖."""
    rows = sweep["rows"]
    first = outputs[sweep_job_name(0)].result()
    params = first.metadata["controller"]["params"]
    t_ec2, rho = params["T_ec2"], params["rho_ec2"]
    t_ec = params["T_ec1"] + t_ec2
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), constrained_layout=True)
    _suptitle(fig, f"{len(rows)} random q(0) within the joint ranges (seed {sweep['seed']})",
              _set_name(first))
    ax = axes[0]
    s0 = np.array([r["s_ec0_norm"] for r in rows])
    for key, marker, color in (("e1", "o", "tab:red"), ("s_ec", "s", "tab:blue")):
        y = np.array([np.nan if r[key]["measured_s"] is None else r[key]["measured_s"]
                      for r in rows])
        ax.scatter(s0, y, marker=marker, s=18, color=color,
                   label=f"measured: {TEX[key]} < {metrics.BANDS[key][0]:g} {UNITS[key]}")
    grid = np.linspace(0.0, s0.max() * 1.05, 200)
    ax.plot(grid, [settling_time_bound(s, t_ec2, rho) for s in grid], "-", color="tab:blue",
            lw=1.0, label="Lemma 1 bound of $s_{ec}$")
    ax.axhline(t_ec, ls="--", color="tab:red", lw=1.0, label="$T_{ec1}+T_{ec2}$ (bound of $e_1$)")
    ax.axhline(t_ec2, ls="--", color="tab:blue", lw=1.0, label="$T_{ec2}$ (any q(0))")
    measured = [r[k]["measured_s"] for r in rows for k in ("e1", "s_ec")]
    ax.set_ylim(0.0, 1.1 * max([t_ec] + [m for m in measured if m is not None]))
    ax.set(xlabel=r"$\|s_{ec}(0)\|$ [rad/s]", ylabel="settling time [s]")
    ax.legend(loc="lower right")
    _panel(ax, "a", "measured settling times and their bounds")
    ax = axes[1]
    for i in range(len(rows)):
        _log_error(ax, outputs[sweep_job_name(i)].result(), "e1", color="0.3", lw=0.6,
                   alpha=0.5)
    _band(ax, metrics.BANDS["e1"][0])
    _bound(ax, t_ec, "$T_{ec1}+T_{ec2}$")
    ax.set(xlabel="time [s]", ylabel=r"$\|e_1\|$ [rad]")
    _panel(ax, "b", r"$\|e_1(t)\|$ of every sample (dotted: band)")
    return _save(fig, path)


# --------------------------------------------------------------------------------------------
FIGURE_NAMES = ("fig2", "fig3", "fig4", "fig5", "fig_momentum_observer", "fig_robots",
                "fig_contact", "fig_sweep")
"""Every figure of the reproduction, in the report's order."""


def figure_files() -> frozenset[str]:
    """The file names a reproduction may hold: every figure in every format, with its CSV."""
    return frozenset(f"{name}.{ext}" for name in FIGURE_NAMES for ext in (*FORMATS, "csv"))


def make_figures(outputs: Mapping[str, RunOutput], scalar: Mapping[str, ScalarRun],
                 sweep: Mapping[str, Any], out_dir: Path, fmt: str = "png") -> dict[str, Path]:
    """Draw every figure into ``out_dir`` as ``fmt`` (png, svg, pdf), each with its data as
    CSV beside it, and return their paths by name.
    """
    base, fast = outputs["base"].result(), outputs["fast_tec"].result()
    by_rho = {rho: run.result() for rho, run in rho_runs(outputs).items()}
    pt, mom = outputs["predefined_time"].result(), outputs["momentum"].result()
    jobs: dict[str, Callable[[Path], Path]] = {
        "fig2": lambda p: fig2(base, p),
        "fig3": lambda p: fig3(base, fast, p),
        "fig4": lambda p: fig4(by_rho, p),
        "fig5": lambda p: fig5(scalar, base, pt, p),
        "fig_momentum_observer": lambda p: fig_momentum(base, mom, p),
        "fig_robots": lambda p: fig_robots(outputs, p),
        "fig_contact": lambda p: fig_contact(outputs, p),
        "fig_sweep": lambda p: fig_sweep(outputs, sweep, p),
    }
    assert tuple(jobs) == FIGURE_NAMES
    with plt.rc_context(STYLE):
        return {name: draw(out_dir / f"{name}.{fmt}") for name, draw in jobs.items()}
