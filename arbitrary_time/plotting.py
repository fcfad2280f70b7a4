"""``atc-sim plot DIR``: the standard figures of any saved run, with the data behind each.

Figures (each as ``<name>.<format>`` plus ``<name>.csv``, see :mod:`arbitrary_time.figure_files`):

``tracking``
    q, q_r (admittance output) and q_d per joint [rad or m].
``force``
    τ̂_ext against the true τ_ext per joint [N m or N].
``torque``
    the applied τ per joint [N m or N].
``convergence``
    ‖e1‖ and ‖s_ec‖ (and the force error ‖τ̂_ext − τ_ext‖) on log axes with their bands
    (dotted) and designed settling-time bounds (dashed), as in the run's summary.
``gain``
    the observer's adaptive gain αo (runs of the ``arbitrary_time`` observer only).
``contact``
    the engine's normal contact force and the magnitude of its tangential (friction) force
    [N] (runs whose plant is MuJoCo with engine contact).
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np

from . import metrics
from .exceptions import EXIT_OK, ConfigError, ResultIOError
from .figure_files import FORMATS, log_floor, save_figure
from .results import SimulationResult

FLOOR_DECADES = 6  # log panels show this many decades below the band
MAX_COLUMNS = 4  # joints per row of a per-joint figure


def _pyplot() -> Any:
    """pyplot; on the Agg backend when nothing has chosen one (files, no display needed)."""
    import sys

    import matplotlib

    if "matplotlib.pyplot" not in sys.modules and not os.environ.get("MPLBACKEND"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _labels(result: SimulationResult, key: str) -> tuple[list[str], list[str]]:
    """Column labels and units of a joint-space signal (numbered when unknown)."""
    info = result.signals.get(key, {})
    width = result[key].shape[1]
    cols = info.get("columns") or [str(i + 1) for i in range(width)]
    units = info.get("units") or [""] * width
    return list(cols), list(units)


def _per_joint(result: SimulationResult, title: str,
               series: list[tuple[str, str, dict[str, Any]]], unit_of: str) -> Any:
    """One panel per column of the first signal, each with every signal in ``series``."""
    plt = _pyplot()
    names, units = _labels(result, unit_of)
    n = len(names)
    cols = min(n, MAX_COLUMNS)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 2.5 * rows + 0.6), squeeze=False,
                             sharex=True)
    t = result.t
    for i, ax in enumerate(axes.flat):
        if i >= n:
            ax.set_visible(False)
            continue
        for key, label, style in series:
            if key in result and result[key].shape[1] > i:
                ax.plot(t, result[key][:, i], label=label, **style)
        ax.set_title(f"{title}: {names[i]}", loc="left", fontsize=9)
        ax.set_ylabel(f"[{units[i]}]" if units[i] else "")
        ax.grid(True, alpha=0.3)
        if i == 0:
            ax.legend(fontsize=7)
        if i >= n - cols:
            ax.set_xlabel("time [s]")
    fig.suptitle(_subtitle(result), fontsize=9)
    fig.tight_layout()
    return fig


def _subtitle(result: SimulationResult) -> str:
    meta = result.metadata
    cfg = meta.get("config", {})
    return (f"{meta.get('robot', {}).get('name', '?')}: observer {cfg.get('observer', '?')}, "
            f"controller {cfg.get('controller', '?')}, environment "
            f"{cfg.get('environment', '?')} (status {result.status})")


def tracking(result: SimulationResult) -> Any:
    """q, q_r and q_d per joint."""
    return _per_joint(result, "q", [("q", "q", {"color": "k"}),
                                    ("q_r", "q_r", {"color": "tab:blue", "ls": "--"}),
                                    ("q_d", "q_d", {"color": "tab:orange", "ls": ":"})], "q")


def force(result: SimulationResult) -> Any:
    """τ̂_ext against τ_ext per joint."""
    return _per_joint(result, "tau_ext", [("tau_ext", "true", {"color": "k"}),
                                          ("tau_ext_hat", "estimate",
                                           {"color": "tab:red", "ls": "--"})], "tau_ext")


def torque(result: SimulationResult) -> Any:
    """The applied torque per joint."""
    return _per_joint(result, "tau", [("tau", "tau", {"color": "tab:green"})], "tau")


def convergence(result: SimulationResult) -> Any:
    """‖e1‖, ‖s_ec‖ and the force error on log axes with bands and designed bounds."""
    plt = _pyplot()
    quantities = [q for q in ("e1", "s_ec", "force_error")
                  if q == "force_error" or q in result]
    fig, axes = plt.subplots(len(quantities), 1, figsize=(7, 2.3 * len(quantities) + 0.6),
                             sharex=True, squeeze=False)
    t = result.t
    for ax, quantity in zip(axes[:, 0], quantities):
        band, unit = metrics.BANDS[quantity]
        ax.semilogy(t, metrics.error_norm(result, quantity), color="k", lw=1.0,
                    label=f"‖{quantity}‖")
        ax.axhline(band, ls=":", color="0.35", label=f"band {band:g} {unit}")
        bound, name = metrics.bound_for(result, quantity)
        if bound is not None:
            ax.axvline(bound, ls="--", color="tab:red", label=f"bound {name} = {bound:.3g} s")
        log_floor(ax, band * 10.0 ** -FLOOR_DECADES)
        ax.set_title(f"‖{quantity}‖ [{unit}]", loc="left", fontsize=9)
        ax.set_ylabel(f"[{unit}] (log)")
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(_subtitle(result), fontsize=9)
    fig.tight_layout()
    return fig


def gain(result: SimulationResult) -> Any:
    """The observer's adaptive gain αo."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 2.8))
    alpha = result["alpha_o"].reshape(result.n_samples, -1)
    unit = (result.signals.get("alpha_o", {}).get("units") or [""])[0]
    for i in range(alpha.shape[1]):
        ax.plot(result.t, alpha[:, i], label=f"alpha_o[{i}]" if alpha.shape[1] > 1 else
                "alpha_o")
    ax.set_title("observer gain alpha_o", loc="left", fontsize=9)
    ax.set(xlabel="time [s]", ylabel=f"[{unit}]" if unit else "")
    ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    fig.suptitle(_subtitle(result), fontsize=9)
    fig.tight_layout()
    return fig


def contact(result: SimulationResult) -> Any:
    """The engine's normal and tangential (friction) contact forces."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 2.8))
    ax.plot(result.t, result["f_normal"][:, 0], color="k", label="normal f_n")
    ax.plot(result.t, np.linalg.norm(result["f_tangent"], axis=1), color="tab:purple",
            ls="--", label="tangential ‖f_t‖ (friction)")
    ax.set_title("contact forces (MuJoCo)", loc="left", fontsize=9)
    ax.set(xlabel="time [s]", ylabel="[N]")
    ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    fig.suptitle(_subtitle(result), fontsize=9)
    fig.tight_layout()
    return fig


FIGURES: dict[str, tuple[Callable[[SimulationResult], Any], tuple[str, ...]]] = {
    "tracking": (tracking, ("q", "q_d")),
    "force": (force, ("tau_ext", "tau_ext_hat")),
    "torque": (torque, ("tau",)),
    "convergence": (convergence, ("q", "tau_ext", "tau_ext_hat")),
    "gain": (gain, ("alpha_o",)),
    "contact": (contact, ("f_normal", "f_tangent")),
}


def figure(result: SimulationResult, name: str = "convergence") -> Any:
    """One standard figure of a run as a ``matplotlib.figure.Figure`` (``result.plot()``).

    Args:
        result: the run.
        name: one of :data:`FIGURES` (``tracking``, ``force``, ``torque``, ``convergence``,
            ``gain``).

    Raises:
        ConfigError: an unknown figure, a run without the signals it needs, or fewer than
            two samples.
    """
    if name not in FIGURES:
        raise ConfigError(f"unknown figure {name!r}; choose from {', '.join(FIGURES)}", "plot")
    draw, needs = FIGURES[name]
    missing = [key for key in needs if key not in result]
    if missing:
        raise ConfigError(f"figure {name!r} needs the recorded {', '.join(missing)}", "plot")
    if result.n_samples < 2:
        raise ConfigError("the run has fewer than two samples; nothing to plot", "plot")
    plt = _pyplot()
    with np.errstate(divide="ignore"), plt.rc_context({"font.size": 9}):
        return draw(result)


def plot_run(result: SimulationResult, out_dir: Path, fmt: str = "png") -> dict[str, Path]:
    """Draw every standard figure the run's signals allow into ``out_dir``.

    Returns:
        Figure name -> image path (each with a ``.csv`` of its data beside it).
    """
    if fmt not in FORMATS:
        raise ConfigError(f"unknown figure format {fmt!r}; choose from {', '.join(FORMATS)}",
                          "--format")
    if result.n_samples < 2:
        raise ConfigError("the run has fewer than two samples; nothing to plot", "plot")
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ResultIOError(f"cannot create the folder: {exc.strerror or exc}",
                            str(out_dir)) from exc
    plt = _pyplot()
    paths: dict[str, Path] = {}
    with np.errstate(divide="ignore"), plt.rc_context({"font.size": 9}):
        for name, (draw, needs) in FIGURES.items():
            if all(key in result for key in needs):
                paths[name] = save_figure(draw(result), out_dir / name, fmt)
    return paths


def add_parser(sub: argparse._SubParsersAction, formatter: type[argparse.HelpFormatter]) -> None:
    """Register ``atc-sim plot``."""
    p = sub.add_parser("plot", formatter_class=formatter,
                       help="standard figures of a saved run (and their data as CSV)",
                       description="Draw tracking, force, torque, convergence (log) and gain "
                                   "figures of a saved run; each figure's data is saved "
                                   "beside it as CSV.")
    p.add_argument("directory", metavar="DIR", help="a run's output folder")
    p.add_argument("--format", choices=FORMATS, default="png", help="image format")
    p.add_argument("--out", metavar="DIR", help="where to write (default: DIR/figures)")
    p.add_argument("--debug", action="store_true", help="show tracebacks on errors")


def run(args: argparse.Namespace) -> int:
    """``atc-sim plot``: load, verify and draw."""
    result = SimulationResult.load(args.directory)
    out = Path(args.out) if args.out else Path(args.directory) / "figures"
    for path in plot_run(result, out, args.format).values():
        print(f"figure: {path} (data: {path.with_suffix('.csv').name})")
    return EXIT_OK
