"""Pure helpers of the 3-D map: how numbers are written, where labels go so that none
overlaps another, the top-down camera, and which cell a click's ray lands on.

No viser here: these are plain functions over numbers, tested on their own
(``tests/hri_web/test_map_layout.py``) and used by ``hri_web.panels.map``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

__all__ = [
    "CHAR_WIDTH",
    "LabelBox",
    "LabelRequest",
    "TopDownView",
    "cell_of_ray",
    "layout_labels",
    "screen_of",
    "short_number",
    "top_down_view",
    "utility_text",
]

CHAR_WIDTH = 0.62
"""The width of one character of a label, as a share of its font height (sans-serif)."""
PAD = 0.25
"""Space kept around a label's text, as a share of its font height."""
TOP_DOWN_FOV = math.radians(50.0)
TILT = 0.01
"""The top-down camera sits this share of its height south of the point it looks at: a
straight-down view with ``+z`` up has no defined "up" on the screen; this one has north."""


def short_number(value: float) -> str:
    """``value`` in at most 4 significant characters, never scientific notation:
    ``0.042``, ``3.1``, ``42``, ``812``, ``3.2k``, ``32k``, ``1.5M``."""
    if not math.isfinite(value):
        return "—" if math.isnan(value) else ("∞" if value > 0 else "−∞")
    sign = "−" if value < 0 else ""
    size = abs(value)
    for limit, divisor, unit in ((1e9, 1e9, "G"), (1e6, 1e6, "M"), (1e3, 1e3, "k")):
        if size >= limit:
            scaled = size / divisor
            text = f"{scaled:.1f}" if scaled < 10 else f"{scaled:.0f}"
            return f"{sign}{text.removesuffix('.0')}{unit}"
    if size == 0:
        return "0"
    if size >= 100:
        return f"{sign}{size:.0f}"
    if size >= 10:
        return f"{sign}{size:.1f}".removesuffix(".0")
    if size >= 0.01:
        return f"{sign}{size:.2f}".rstrip("0").rstrip(".")
    return f"{sign}<0.01"


def utility_text(utilities: Iterable[tuple[str, float]]) -> dict[str, str]:
    """Each region's utility as its share of the four, in whole percent (``N 41%``): the
    region utilities of eq. (7) are only compared with one another, so shares say what
    matters; all zero (or any negative) shows the numbers themselves."""
    pairs = list(utilities)
    total = sum(u for _, u in pairs)
    if total <= 0 or any(u < 0 or not math.isfinite(u) for _, u in pairs):
        return {name: f"{name} {short_number(u)}" for name, u in pairs}
    return {name: f"{name} {round(100 * u / total)}%" for name, u in pairs}


@dataclass(frozen=True, slots=True)
class LabelRequest:
    """A label to place: its ``key``, ``text``, the world point ``anchor`` it belongs to,
    its font height (m) and its ``priority`` (higher is placed first)."""

    key: str
    text: str
    anchor: tuple[float, float]
    height: float
    priority: int = 0


@dataclass(frozen=True, slots=True)
class LabelBox:
    """Where a label went: its centre and the rectangle it covers (world metres)."""

    key: str
    centre: tuple[float, float]
    half_width: float
    half_height: float

    def overlaps(self, other: LabelBox) -> bool:
        """Whether the two rectangles share any area."""
        return (
            abs(self.centre[0] - other.centre[0]) < self.half_width + other.half_width
            and abs(self.centre[1] - other.centre[1]) < self.half_height + other.half_height
        )


_OFFSETS = ((0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (-1, 1), (1, -1), (-1, -1), (0, 2), (0, -2))
"""Where a label may go around its anchor, in steps of its own size: above first."""


def layout_labels(
    requests: Sequence[LabelRequest], keep_clear: Sequence[LabelBox] = ()
) -> dict[str, LabelBox | None]:
    """A place for each label (``None``: no free place, hidden) such that no two placed
    labels overlap and none covers a ``keep_clear`` box (the robot). Higher priority is
    placed first, each at the first free spot around its anchor (``_OFFSETS``)."""
    placed: list[LabelBox] = list(keep_clear)
    result: dict[str, LabelBox | None] = {}
    for request in sorted(requests, key=lambda r: -r.priority):
        half_w = (len(request.text) * CHAR_WIDTH + 2 * PAD) * request.height / 2
        half_h = (1 + 2 * PAD) * request.height / 2
        result[request.key] = None
        for dx, dy in _OFFSETS:
            box = LabelBox(
                request.key,
                (
                    request.anchor[0] + dx * (half_w + 0.05),
                    request.anchor[1] + dy * (half_h + 0.05),
                ),
                half_w,
                half_h,
            )
            if not any(box.overlaps(other) for other in placed):
                placed.append(box)
                result[request.key] = box
                break
    return result


@dataclass(frozen=True, slots=True)
class TopDownView:
    """A camera: where it is, where it looks, its vertical field of view (radians)."""

    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    fov: float


def top_down_view(
    width_m: float, height_m: float, aspect: float, *, share: float = 0.92
) -> TopDownView:
    """Straight down on a map of ``width_m`` × ``height_m`` (origin at its south-west
    corner), north up, high enough that the map fills at most ``share`` of a view
    ``aspect`` times as wide as it is high (viser's canvas lies between its docked side
    panels), both ways."""
    aspect = aspect if math.isfinite(aspect) and aspect > 0.1 else 1.6
    tan = math.tan(TOP_DOWN_FOV / 2)
    need_tall = height_m / (share * 2 * tan)
    need_wide = width_m / (share * 2 * tan * aspect)
    up = max(need_tall, need_wide)
    cx, cy = width_m / 2, height_m / 2
    return TopDownView((cx, cy - TILT * up, up), (cx, cy, 0.0), TOP_DOWN_FOV)


def _sub(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float]:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _cross(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a: Sequence[float], b: Sequence[float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _unit(a: Sequence[float]) -> tuple[float, float, float]:
    n = math.sqrt(_dot(a, a))
    return (a[0] / n, a[1] / n, a[2] / n)


def screen_of(
    view: TopDownView, point: tuple[float, float, float], aspect: float
) -> tuple[float, float]:
    """Where ``point`` shows in a ``view`` of ``aspect``: ``(u, v)`` from the top-left
    corner, 0…1 across and down (a perspective camera with ``+z`` up, as three.js has it)."""
    forward = _unit(_sub(view.look_at, view.position))
    right = _unit(_cross(forward, (0.0, 0.0, 1.0)))
    up = _cross(right, forward)
    d = _sub(point, view.position)
    depth = _dot(d, forward)
    tan = math.tan(view.fov / 2)
    x = _dot(d, right) / (depth * tan * aspect)
    y = _dot(d, up) / (depth * tan)
    return ((x + 1) / 2, (1 - y) / 2)


def cell_of_ray(
    origin: Sequence[float],
    direction: Sequence[float],
    width: int,
    height: int,
    cell_m: float,
    *,
    floor_z: float = 0.05,
) -> tuple[int, int] | None:
    """The grid cell ``(x, y)`` (``y`` 0 at the north edge) where a click's ray meets the
    floor, or ``None`` when it misses the map or points away from it."""
    if direction[2] >= -1e-9:
        return None
    t = (floor_z - origin[2]) / direction[2]
    if t <= 0:
        return None
    wx, wy = origin[0] + t * direction[0], origin[1] + t * direction[1]
    x, row = math.floor(wx / cell_m), math.floor(wy / cell_m)
    y = height - 1 - row
    if 0 <= x < width and 0 <= y < height:
        return (x, y)
    return None
