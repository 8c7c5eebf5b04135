"""The report's charts: one paired dot plot per measure (like the paper's Figs. 16–18), a
line per participant from their value in the first condition to their value in the second,
saved as SVG and PNG.

Equal values would hide each other, so each participant's line is drawn a little to the
side of the next (their order, not noise: the same report draws the same chart), and the
participants' labels sit beside their second value. The conditions' means are marked.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display, no GUI toolkit

from matplotlib import pyplot as plt
from matplotlib.axes import Axes
from matplotlib.figure import Figure

__all__ = ["paired_dot_plot"]

_SPREAD = 0.12
"""How far apart (in axis units, the conditions 1 apart) the outermost lines are drawn."""


def paired_dot_plot(
    path_stem: Path,
    *,
    title: str,
    unit: str,
    conditions: tuple[str, str],
    participants: Sequence[str],
    first: Sequence[float],
    second: Sequence[float],
) -> tuple[Path, Path]:
    """Draw one measure's paired values and save ``path_stem`` ``.svg`` and ``.png``."""
    with matplotlib.rc_context({"svg.hashsalt": "hri-console-report"}):
        return _draw(path_stem, title, unit, conditions, (participants, first, second))


def _draw(
    path_stem: Path,
    title: str,
    unit: str,
    conditions: tuple[str, str],
    paired: tuple[Sequence[str], Sequence[float], Sequence[float]],
) -> tuple[Path, Path]:
    participants, first, second = paired
    n = len(participants)
    figure: Figure = plt.figure(figsize=(5.2, 4.2), dpi=100)
    try:
        axes = figure.add_subplot()
        offsets = [(_SPREAD * (2 * i / (n - 1) - 1) if n > 1 else 0.0) for i in range(n)]
        for a, b, dx in zip(first, second, offsets, strict=True):
            axes.plot([0 + dx, 1 + dx], [a, b], color="#7a8ca3", linewidth=1.2, zorder=1)
            axes.scatter([0 + dx], [a], color="#c0392b", s=28, zorder=2)
            axes.scatter([1 + dx], [b], color="#1f6fb2", s=28, zorder=2)
        if n:
            for x, values in ((0, first), (1, second)):
                mean = sum(values) / len(values)
                axes.hlines(mean, x - 0.25, x + 0.25, colors="#222222", linewidth=2.5, zorder=3)
        axes.set_xticks([0, 1], labels=list(conditions))
        axes.set_xlim(-0.5, 1.65)
        axes.margins(y=0.12)  # a dot on the highest or lowest value shows whole
        _labels(axes, participants, second, offsets)
        axes.set_ylabel(f"{title} ({unit})" if unit else title)
        axes.set_title(title)
        axes.grid(axis="y", color="#e5e5e5")
        axes.set_axisbelow(True)
        figure.tight_layout()
        svg = path_stem.parent / f"{path_stem.name}.svg"
        png = path_stem.parent / f"{path_stem.name}.png"
        path_stem.parent.mkdir(parents=True, exist_ok=True)
        # No date in the files: the same results give the same charts, byte for byte.
        figure.savefig(svg, format="svg", metadata={"Date": None})
        figure.savefig(png, format="png", metadata={"Software": None})
    finally:
        plt.close(figure)
    return svg, png


def _labels(
    axes: Axes, participants: Sequence[str], values: Sequence[float], offsets: Sequence[float]
) -> None:
    """Each participant's name right of the second column, beside its dot, pushed apart
    where values tie (a thin line leads from the name to its dot)."""
    if not participants:
        return
    bottom, top = axes.get_ylim()
    gap = (top - bottom) / max(len(values) + 2, 14)
    order = sorted(range(len(values)), key=lambda i: (values[i], i))
    placed: list[float] = []
    for i in order:
        placed.append(values[i] if not placed else max(values[i], placed[-1] + gap))
    shift = max(placed[-1] - (top - gap / 2), 0.0)  # a stack pushed past the top comes down
    for i, y in zip(order, placed, strict=True):
        axes.annotate(
            participants[i], (1 + offsets[i], values[i]), xytext=(1.32, y - shift),
            textcoords="data", fontsize=7, va="center", color="#444444",
            arrowprops={"arrowstyle": "-", "color": "#c8c8c8", "linewidth": 0.6},
        )  # fmt: skip
