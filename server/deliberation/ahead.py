"""Is the way ahead blocked? What the depth profile and the front IR rangers say of the cell
the robot faces, before a forward move would collide.

``look_ahead`` reads the belief map's category of the cell ahead (the depth profile ``D_xy``
classifies it at every look, and a move that collided proved it) and the two front IR
rangers. ``BLOCKED``: the cell ahead is a known obstacle (rubble or a wall the robot cannot
climb, a drop, a victim, or the edge of the map); a forward move would collide or fall.
``CAUTION``: the depth profile has not classified the cell ahead but an IR ranger reads
something near. ``CLEAR``: otherwise. Reasons are plain words for the operator.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from robot_bridge.types import Pose
from server.deliberation.cells import CellBelief

__all__ = ["IR_CAUTION_MM", "AheadCheck", "AheadLevel", "look_ahead"]

IR_CAUTION_MM = 450.0
"""A front IR ranger reading below this, with the cell ahead not classified, is a caution:
the front rangers look out at 45° from the robot's front corners, so a wall at the near edge
of the cell ahead reads about 300 mm and one a cell further on about 700 mm."""

_FRONT_IR = ((0, "front-left"), (4, "front-right"))
"""Indices of the front rangers in ``SensorFrame.ir_mm`` and their names."""


class AheadLevel(enum.Enum):
    """How the way ahead looks."""

    CLEAR = "clear"
    CAUTION = "caution"
    BLOCKED = "blocked"


@dataclass(frozen=True, slots=True)
class AheadCheck:
    """The way ahead: its ``level``, a plain-words ``reason`` and the cell ahead (``None``
    beyond the map)."""

    level: AheadLevel
    reason: str
    cell: tuple[int, int] | None

    @property
    def blocked(self) -> bool:
        """A forward move would run into a known obstacle."""
        return self.level is AheadLevel.BLOCKED


_BLOCKED_BY = {
    CellBelief.NON_CLIMBABLE: "rubble or a wall the robot cannot climb",
    CellBelief.DROP: "a drop (the robot would fall)",
    CellBelief.VICTIM: "a victim",
}

CLEAR_AHEAD = AheadCheck(AheadLevel.CLEAR, "nothing known in the way", None)


def look_ahead(grid: np.ndarray, pose: Pose | None, ir_mm: np.ndarray | None) -> AheadCheck:
    """The way ahead of ``pose`` on the belief ``grid`` (``[y, x]`` categories), with the
    newest IR readings ``ir_mm`` (five values, ``inf``: nothing in range)."""
    if pose is None:
        return AheadCheck(AheadLevel.CLEAR, "the robot's position is not known yet", None)
    ax, ay = pose.ahead()
    rows, cols = grid.shape
    if not (0 <= ax < cols and 0 <= ay < rows):
        return AheadCheck(AheadLevel.BLOCKED, "the edge of the map (a wall) is right ahead", None)
    category = CellBelief(int(grid[ay, ax]))
    if category in _BLOCKED_BY:
        return AheadCheck(
            AheadLevel.BLOCKED, f"the cell ahead is {_BLOCKED_BY[category]}", (ax, ay)
        )
    near = _nearest_front_ir(ir_mm)
    if category in (CellBelief.UNKNOWN, CellBelief.UNKNOWN_OBSTACLE) and near is not None:
        name, mm = near
        return AheadCheck(
            AheadLevel.CAUTION,
            f"something is {mm:.0f} mm away ({name} IR); the cell ahead is not classified yet",
            (ax, ay),
        )
    return AheadCheck(AheadLevel.CLEAR, "nothing known in the way", (ax, ay))


def _nearest_front_ir(ir_mm: np.ndarray | None) -> tuple[str, float] | None:
    """The nearer front ranger's name and reading if it is below ``IR_CAUTION_MM``."""
    if ir_mm is None or len(ir_mm) < 5:
        return None
    found: tuple[str, float] | None = None
    for index, name in _FRONT_IR:
        mm = float(ir_mm[index])
        if math.isfinite(mm) and mm < IR_CAUTION_MM and (found is None or mm < found[1]):
            found = (name, mm)
    return found
