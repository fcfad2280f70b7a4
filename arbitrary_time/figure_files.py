"""Saving a figure: the image in PNG, SVG or PDF, and the data behind it as CSV beside it.

:func:`save_figure` writes ``<name>.<format>`` and ``<name>.csv``. The CSV is in long form,
one row per plotted point: ``panel, series, kind, x, y``, where ``panel`` is the axes title,
``series`` the legend label (or ``series<N>``), and ``kind`` one of ``line``, ``bar`` (x = bar
center, y = height), ``vline`` (a vertical marker at x, e.g. a settling-time bound) or
``hline`` (a horizontal marker at y, e.g. a band). The values are the ones given to the plot,
before any axis limit, so anyone can re-plot them.

Log axes: :func:`log_floor` sets the lowest value a log-scale panel shows; at save time a
panel whose data reach below it gets that lower limit and a note on the panel saying how many
points are off the axis (nothing is clipped silently, and the CSV keeps the true values).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

import numpy as np

from .files import atomic_write

FORMATS = ("png", "svg", "pdf")
DPI = 150


def log_floor(ax: Any, floor: float) -> None:
    """Show ``ax`` (log scale) down to ``floor`` only; the note is added by save_figure."""
    current = getattr(ax, "_atc_log_floor", None)
    ax._atc_log_floor = floor if current is None else min(current, floor)


def _apply_floors(fig: Any) -> None:
    for ax in fig.axes:
        floor = getattr(ax, "_atc_log_floor", None)
        if floor is None:
            continue
        values = [np.asarray(line.get_ydata(), dtype=float) for line in ax.get_lines()
                  if line.get_transform() == ax.transData]
        ys = np.concatenate(values) if values else np.zeros(0)
        below = int(np.sum(np.isfinite(ys) & (ys < floor)))
        if below:
            top = ax.get_ylim()[1]
            ax.set_ylim(floor, top)
            points = "1 point" if below == 1 else f"{below} points"
            ax.text(0.01, 0.01, f"{points} below {floor:.0e} off the axis (values in the CSV)",
                    transform=ax.transAxes, fontsize=6, color="0.3", ha="left", va="bottom",
                    zorder=10)


def _panel_name(ax: Any, index: int) -> str:
    for title in (ax.get_title(loc="left"), ax.get_title(), ax.get_ylabel()):
        if title:
            return " ".join(title.split())
    return f"panel{index}"


def figure_rows(fig: Any) -> list[tuple[str, str, str, float, float]]:
    """The (panel, series, kind, x, y) rows of every line and bar of ``fig``."""
    rows: list[tuple[str, str, str, float, float]] = []
    for a, ax in enumerate(fig.axes):
        panel = _panel_name(ax, a)
        for n, line in enumerate(ax.get_lines()):
            label = line.get_label()
            series = label if label and not label.startswith("_") else f"series{n}"
            x = np.asarray(line.get_xdata(), dtype=float)
            y = np.asarray(line.get_ydata(), dtype=float)
            if line.get_transform() == ax.transData:
                rows += [(panel, series, "line", float(u), float(v)) for u, v in zip(x, y)]
            elif x.size and np.all(x == x[0]):
                rows.append((panel, series, "vline", float(x[0]), float("nan")))
            elif y.size and np.all(y == y[0]):
                rows.append((panel, series, "hline", float("nan"), float(y[0])))
        for c, container in enumerate(getattr(ax, "containers", [])):
            label = container.get_label()
            series = label if label and not label.startswith("_") else f"bars{c}"
            for patch in container:
                rows.append((panel, series, "bar", float(patch.get_x() + patch.get_width() / 2),
                             float(patch.get_height())))
    return rows


def save_figure(fig: Any, path: Path, fmt: str = "png") -> Path:
    """Write ``fig`` as ``path`` with suffix ``fmt`` and its data as ``path`` with ``.csv``.

    Both files are written atomically (an earlier figure stays intact on failure).

    Returns:
        The image's path. The figure is closed.

    Raises:
        ResultIOError: a file cannot be written.
    """
    import matplotlib.pyplot as plt

    if fmt not in FORMATS:
        raise ValueError(f"figure format {fmt!r} is not one of {FORMATS}")
    path = Path(path).with_suffix(f".{fmt}")
    _apply_floors(fig)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["panel", "series", "kind", "x", "y"])
    writer.writerows((p, s, k, repr(x), repr(y)) for p, s, k, x, y in figure_rows(fig))
    image = io.BytesIO()
    fig.savefig(image, dpi=DPI, format=fmt)
    plt.close(fig)
    atomic_write(path.with_suffix(".csv"), buffer.getvalue())
    return atomic_write(path, image.getvalue())
