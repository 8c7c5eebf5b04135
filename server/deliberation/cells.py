"""The paper's cell categories of the belief map (Doroodgar et al. 2014, Sec. V).

Explored cells: open visited, known non-climbable (drops included), visited climbable,
victim. Unexplored cells, the *cells of interest* of direction-based exploration: unknown,
unknown obstacle (sensed by IR but not yet classified), open unvisited, unvisited climbable.
"""

from __future__ import annotations

import enum

import numpy as np

__all__ = ["CELLS_OF_INTEREST", "PASSABLE", "CellBelief", "check_grid"]


class CellBelief(enum.IntEnum):
    """What the robot believes about one cell; the value is stored in the belief grid."""

    UNKNOWN = 0
    UNKNOWN_OBSTACLE = 1
    OPEN_UNVISITED = 2
    OPEN_VISITED = 3
    CLIMBABLE_UNVISITED = 4
    CLIMBABLE_VISITED = 5
    NON_CLIMBABLE = 6
    DROP = 7
    """A drop (cliff edge): non-climbable, kept apart so that the map can show it."""
    VICTIM = 8

    @property
    def of_interest(self) -> bool:
        """Unexplored: a cell whose exploration can add to the map."""
        return bool(CELLS_OF_INTEREST[self])

    @property
    def passable(self) -> bool:
        """Known to be safe to drive into."""
        return bool(PASSABLE[self])


CELLS_OF_INTEREST = np.zeros(len(CellBelief), dtype=bool)
CELLS_OF_INTEREST[
    [
        CellBelief.UNKNOWN,
        CellBelief.UNKNOWN_OBSTACLE,
        CellBelief.OPEN_UNVISITED,
        CellBelief.CLIMBABLE_UNVISITED,
    ]
] = True
"""Lookup by ``CellBelief`` value: is the category unexplored (a cell of interest)?"""

PASSABLE = np.zeros(len(CellBelief), dtype=bool)
PASSABLE[
    [
        CellBelief.OPEN_UNVISITED,
        CellBelief.OPEN_VISITED,
        CellBelief.CLIMBABLE_UNVISITED,
        CellBelief.CLIMBABLE_VISITED,
    ]
] = True
"""Lookup by ``CellBelief`` value: may the robot drive into a cell of this category?"""


def check_grid(grid: np.ndarray) -> None:
    """Refuse anything but a non-empty 2-D integer grid of ``CellBelief`` values, naming the
    first bad cell."""
    if not isinstance(grid, np.ndarray) or grid.ndim != 2 or grid.size == 0:
        raise ValueError(
            f"the belief grid must be a non-empty 2-D numpy array grid[y, x], got "
            f"{type(grid).__name__} of shape {getattr(grid, 'shape', None)}"
        )
    if grid.dtype.kind not in "iu":
        raise ValueError(
            f"the belief grid must hold integer CellBelief values, got dtype {grid.dtype}"
        )
    low, high = int(grid.min()), int(grid.max())
    if low < 0 or high >= len(CellBelief):
        bad = low if low < 0 else high
        y, x = np.argwhere(grid == bad)[0]
        raise ValueError(
            f"the belief grid holds {bad} at x={x}, y={y}, which is no CellBelief value "
            f"(0..{len(CellBelief) - 1})"
        )
