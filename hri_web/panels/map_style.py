"""How the 3-D map looks: a colour, a box height and a legend text per cell category, the
unit cube the grid is drawn with, and the legend (``hri_web.panels.map`` draws with them)."""

from __future__ import annotations

import html
from dataclasses import dataclass

import numpy as np

from server.deliberation.cells import CellBelief

__all__ = [
    "CATEGORY_STYLE",
    "CELL_COLORS",
    "CELL_HEIGHTS",
    "CUBE_FACES",
    "CUBE_VERTICES",
    "CategoryStyle",
    "legend_html",
]


@dataclass(frozen=True, slots=True)
class CategoryStyle:
    """How one cell category looks: its colour, its box height (m) and its legend text."""

    color: tuple[int, int, int]
    height_m: float
    label: str


CATEGORY_STYLE: dict[CellBelief, CategoryStyle] = {
    CellBelief.UNKNOWN: CategoryStyle((70, 72, 80), 0.02, "unknown"),
    CellBelief.UNKNOWN_OBSTACLE: CategoryStyle((235, 150, 40), 0.45, "obstacle (IR, unclassified)"),
    CellBelief.OPEN_UNVISITED: CategoryStyle((160, 215, 160), 0.05, "open, not visited"),
    CellBelief.OPEN_VISITED: CategoryStyle((60, 165, 90), 0.05, "open, visited"),
    CellBelief.CLIMBABLE_UNVISITED: CategoryStyle((215, 185, 120), 0.22, "climbable, not visited"),
    CellBelief.CLIMBABLE_VISITED: CategoryStyle((165, 120, 55), 0.22, "climbable, visited"),
    CellBelief.NON_CLIMBABLE: CategoryStyle((120, 120, 135), 0.85, "non-climbable"),
    CellBelief.DROP: CategoryStyle((15, 15, 20), 0.01, "drop"),
    CellBelief.VICTIM: CategoryStyle((225, 30, 60), 0.35, "victim"),
}
# viser hands instance colours to three.js as linear values and the renderer encodes them to
# sRGB on output, which washes them out; decoding them here shows the legend's colours.
CELL_COLORS = np.round(
    255 * (np.array([CATEGORY_STYLE[c].color for c in CellBelief], dtype=float) / 255) ** 2.2
).astype(np.uint8)
CELL_HEIGHTS = np.array([CATEGORY_STYLE[c].height_m for c in CellBelief], dtype=np.float32)

# A unit cube centred on the origin: 8 corners, 12 triangles (outward faces).
CUBE_VERTICES = np.array(
    [[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)], dtype=np.float32
)
CUBE_FACES = np.array(
    [
        [0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5],  # -x, +x
        [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],  # -y, +y
        [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3],  # -z, +z
    ],
    dtype=np.uint32,
)  # fmt: skip


def _swatch(style: str) -> str:
    return f'<span style="width:14px;height:14px;display:inline-block;{style}"></span>'


def legend_html() -> str:
    """The map's legend: a swatch and a name per category, then the markers (drawn with
    CSS, no emoji: a browser without an emoji font shows boxes for those)."""
    rows = "".join(
        f'<div style="display:flex;align-items:center;gap:6px;margin:1px 0">'
        f"{_swatch(f'border-radius:3px;background:rgb{style.color};border:1px solid #888')}"
        f"<span>{html.escape(style.label)}</span></div>"
        for style in CATEGORY_STYLE.values()
    )
    markers = (
        ("background:#2860d0;border-radius:2px", "robot (yellow arrow = heading)"),
        ("height:4px;background:linear-gradient(to right,#c8d8f8,#2860d0)", "trail (newest dark)"),
        ("border:2px solid #ffd700", "cell a prompt is about"),
        ("border:2px solid #00c8c8;border-radius:50%", "your waypoint"),
        ("background:rgba(230,30,30,0.55)", "blocked ahead"),
        ("height:4px;background:#ff8c00", "chosen direction D_E, utilities in %"),
    )
    extra = "".join(
        f'<div style="display:flex;align-items:center;gap:6px;margin:1px 0">{_swatch(css)}'
        f"<span>{html.escape(text)}</span></div>"
        for css, text in markers
    )
    return f'<div id="map-legend" style="font-size:12px">{rows}{extra}</div>'
