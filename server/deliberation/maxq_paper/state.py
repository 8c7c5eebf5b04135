"""The paper's state variables for ``maxq-paper``, read off the belief map (no planner step).

Navigate's state is the paper's S(C_1..C_8, D_E, D_xy, L_V/R) (Sec. IV-A.4):

- ``C_1 … C_8``: the eight cells around the robot, clockwise from the one ahead
  (``BeliefMap.neighbours``, the paper's Fig. 3). The four the robot can enter after at
  most one turn (ahead, right, behind, left) are each in one of three classes of the
  paper's cell categories (Sec. V), the four diagonal ones only blocked or not: ``NEW``
  — a cell of interest the robot may enter or learn about (unknown, open unvisited,
  unvisited climbable); ``VISITED`` — explored and passable (open visited, visited
  climbable); ``BLOCKED`` — not to be entered (unknown
  obstacle, non-climbable, drop, victim, beyond the map). The paper names the variables
  but not how finely a cell is coded; three classes are the fewest that still tell apart
  what its Navigate rewards pay for (+15 a new cell, −1 a visited one, −20 a collision).
  All eight in three classes (52,488 states) learned too slowly to be measured here: in
  16 trials the greedy robot's coverage fell to 1–4 % as epsilon reached 0.
- ``D_xy``: the depth profile of the cell ahead, as its classification tells it: whether
  that cell is climbable rubble (the only thing D_xy adds beyond ``C_1``'s class).
- the direction: D_E, the desired exploration direction, when Navigate serves NUR; the
  victim's relative location L_V/R when it serves VI (the paper shares Navigate between
  the two). Either is coded relative to the robot's heading — ahead, right, behind, left —
  as ``C_1 … C_8`` are, so that no heading is needed in the state.

D_E is the paper's eq. (7): the region with the largest utility u_j (``region_utilities``),
over the cells of interest the robot can still resolve: those it can drive to or face over
cells known to be passable (a connectivity mask, not a plan). Cells of interest sealed off
behind non-climbable rubble are left out, as the paper's robot left them unknown; our
addition, without which D_E can point at a wall for ever.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from robot_bridge.types import Heading, Pose
from server.deliberation.belief import BeliefMap
from server.deliberation.cells import CELLS_OF_INTEREST, PASSABLE, CellBelief
from server.deliberation.exploration import (
    ExplorationCoefficients,
    ExplorationUtility,
    ExplorationWeights,
    region_utilities,
)
from server.deliberation.maxq.hierarchy import StateSpace

__all__ = [
    "CELL_CLASSES",
    "IDENTIFY_SPACE",
    "NAVIGATE_SPACE",
    "NUR_SPACE",
    "ROOT_SPACE",
    "CellClass",
    "Direction",
    "NavigateState",
    "cell_class",
    "exploration_direction",
    "navigate_state",
    "relative",
    "resolvable",
    "victim_direction",
]


class CellClass(enum.IntEnum):
    """How Navigate sees one of ``C_1 … C_8``."""

    NEW = 0
    VISITED = 1
    BLOCKED = 2


CELL_CLASSES = np.full(len(CellBelief), CellClass.BLOCKED, dtype=np.int64)
CELL_CLASSES[[CellBelief.UNKNOWN, CellBelief.OPEN_UNVISITED, CellBelief.CLIMBABLE_UNVISITED]] = (
    CellClass.NEW
)
CELL_CLASSES[[CellBelief.OPEN_VISITED, CellBelief.CLIMBABLE_VISITED]] = CellClass.VISITED
"""Lookup by ``CellBelief`` value: the cell's class in Navigate's state."""


class Direction(enum.IntEnum):
    """D_E or L_V/R relative to the robot's heading."""

    AHEAD = 0
    RIGHT = 1
    BEHIND = 2
    LEFT = 3


ROOT_SPACE = StateSpace(("victim", "interest_left"), (2, 2))
"""Root's S(V, L_R, M_xyz): a possible victim is being dealt with; the map still holds a
cell of interest the robot can resolve (what L_R and M_xyz tell Root)."""
NUR_SPACE = StateSpace(("interest_left", "ambiguous"), (2, 2))
"""NUR's S(L_R, M_xyz): a cell of interest is left; the two best regions are a toss-up
(when the operator may be asked for a direction, level-2 HC)."""
IDENTIFY_SPACE = StateSpace(("certainty", "adjacent"), (3, 2))
"""VI's S(L_V/R, M_xyz): the candidate's p below / within / above the thresholds, and
whether the robot faces it from the next cell."""
NAVIGATE_SPACE = StateSpace(
    (*(f"C{i}" for i in range(1, 9)), "D_xy_climbable", "direction"),
    (3, 2) * 4 + (2, 4),
)
"""Navigate's S(C_1..C_8, D_E, D_xy, L_V/R): 3^4 · 2^4 · 2 · 4 = 10,368 states (the four
cells the robot can enter after at most one turn in three classes, the diagonal ones as
blocked or not)."""


def cell_class(belief: CellBelief) -> CellClass:
    """The class of one cell in Navigate's state."""
    return CellClass(int(CELL_CLASSES[belief]))


def relative(heading: Heading, target: Heading) -> Direction:
    """Where the world direction ``target`` lies for a robot facing ``heading``."""
    return Direction((int(target) - int(heading)) % 4)


@dataclass(frozen=True, slots=True)
class NavigateState:
    """Navigate's state: the classes of C_1..C_8, D_xy's climbable flag, the direction."""

    cells: tuple[CellClass, ...]
    climbable_ahead: bool
    direction: Direction

    def values(self) -> tuple[int, ...]:
        """The values in ``NAVIGATE_SPACE`` order: C_1, C_3, C_5, C_7 by class, C_2, C_4,
        C_6, C_8 as 1 when blocked, else 0."""
        coded = (
            int(c) if i % 2 == 0 else int(c is CellClass.BLOCKED) for i, c in enumerate(self.cells)
        )
        return (*coded, int(self.climbable_ahead), int(self.direction))

    @property
    def index(self) -> int:
        """The state's row in Navigate's tables."""
        return NAVIGATE_SPACE.index(self.values())


def navigate_state(belief: BeliefMap, pose: Pose, direction: Direction) -> NavigateState:
    """Navigate's state at ``pose`` towards ``direction`` (D_E or L_V/R)."""
    around = belief.neighbours(pose)
    ahead = around[0]
    climbable = ahead in (CellBelief.CLIMBABLE_UNVISITED, CellBelief.CLIMBABLE_VISITED)
    return NavigateState(tuple(cell_class(c) for c in around), climbable, direction)


_FOUR = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


def resolvable(grid: np.ndarray, x: int, y: int, excluded: np.ndarray | None = None) -> np.ndarray:
    """Mask of the cells of interest the robot at ``(x, y)`` can still resolve: passable
    ones connected to its cell over passable cells (4-neighbourhood), and the others that
    touch such a cell (they can be faced from it). ``excluded`` cells never count."""
    passable = PASSABLE[grid].copy()
    passable[y, x] = True
    labels, _ = ndimage.label(passable, structure=_FOUR)
    reach = labels == labels[y, x]
    touch = ndimage.binary_dilation(reach, structure=_FOUR)
    interest = CELLS_OF_INTEREST[grid]
    out = interest & np.where(passable, reach, touch)
    out[y, x] = False
    if excluded is not None:
        out &= ~excluded
    return out


def exploration_direction(
    grid: np.ndarray,
    pose: Pose,
    *,
    weights: ExplorationWeights,
    coefficients: ExplorationCoefficients,
    excluded: np.ndarray | None = None,
) -> tuple[ExplorationUtility, bool]:
    """Eq. (7) over the resolvable cells of interest: the utilities with D_E (``None`` when
    nothing is left), and whether anything is left. Unresolvable cells of interest are
    counted as non-climbable, so they add to no region (nor to their neighbours' λ)."""
    keep = resolvable(grid, pose.x, pose.y, excluded)
    sealed = CELLS_OF_INTEREST[grid] & ~keep
    sealed[pose.y, pose.x] = False
    view = np.where(sealed, int(CellBelief.NON_CLIMBABLE), grid).astype(grid.dtype)
    utility = region_utilities(
        view, pose.x, pose.y, weights=weights, coefficients=coefficients, prefer=pose.heading
    )
    return utility, bool(keep.any())


def victim_direction(pose: Pose, cell: tuple[int, int]) -> Direction:
    """L_V/R: where the candidate's cell lies for the robot, by the larger of its offsets
    (east-west or north-south; a tie goes to the heading's axis, so the robot turns less)."""
    dx, dy = cell[0] - pose.x, cell[1] - pose.y
    east_west = Heading.E if dx > 0 else Heading.W
    north_south = Heading.S if dy > 0 else Heading.N
    if abs(dx) > abs(dy):
        world = east_west
    elif abs(dy) > abs(dx):
        world = north_south
    else:
        facing_ew = pose.heading in (Heading.E, Heading.W)
        world = east_west if facing_ew else north_south
    return relative(pose.heading, world)
