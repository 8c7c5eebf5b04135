"""The operator's waypoint: a known cell the robot drives to next (like an RViz "goal pose").

``plan_waypoint`` checks a cell an operator picked on the map and plans the way there over
cells the robot knows to be passable; a cell it cannot go to is refused with a
``WaypointError`` whose message says why in plain words (not mapped yet, an obstacle, no
known way). The controller (``Controller.set_waypoint``) then follows that plan before its
own exploration target; a possible victim seen on the way is still looked at first.
"""

from __future__ import annotations

import numpy as np

from robot_bridge.types import Pose
from server.deliberation.cells import PASSABLE, CellBelief
from server.deliberation.errors import DeliberationError
from server.deliberation.planning import Cell, Plan, plan_to

__all__ = ["WaypointError", "plan_waypoint", "waypoint_budget"]

_WHY_NOT = {
    CellBelief.UNKNOWN: "is not mapped yet: the robot has not seen it, so it cannot plan a way "
    "there. Pick a cell the map shows as open (green) or climbable (brown)",
    CellBelief.UNKNOWN_OBSTACLE: "holds something the IR sensors touched that is not "
    "classified yet; the robot does not drive onto it. Pick an open or climbable cell",
    CellBelief.NON_CLIMBABLE: "is rubble or a wall the robot cannot climb",
    CellBelief.DROP: "is a drop: the robot would fall",
    CellBelief.VICTIM: "is a victim's cell: the robot never drives onto a person",
}


class WaypointError(DeliberationError):
    """A waypoint the robot cannot go to; the message says why in plain words."""

    code = "waypoint_refused"


def plan_waypoint(grid: np.ndarray, pose: Pose | None, cell: Cell) -> Plan:
    """The plan from ``pose`` into ``cell`` over passable cells, or a ``WaypointError``
    saying why the robot cannot go there."""
    try:
        x, y = int(cell[0]), int(cell[1])
    except (TypeError, ValueError, IndexError):
        raise WaypointError(f"a waypoint is a cell (x, y) of the map, got {cell!r}") from None
    rows, cols = grid.shape
    if not (0 <= x < cols and 0 <= y < rows):
        raise WaypointError(
            f"cell ({x}, {y}) is outside the map ({cols} × {rows} cells: x 0–{cols - 1}, "
            f"y 0–{rows - 1})"
        )
    if pose is None:
        raise WaypointError("the robot's position is not known yet: wait for its first look")
    category = CellBelief(int(grid[y, x]))
    if not PASSABLE[category]:
        raise WaypointError(f"cell ({x}, {y}) {_WHY_NOT[category]}")
    if (pose.x, pose.y) == (x, y):
        raise WaypointError(f"the robot is already in cell ({x}, {y})")
    plan = plan_to(grid, pose, enter=[(x, y)])
    if plan is None:
        raise WaypointError(
            f"no known way leads to cell ({x}, {y}): every route to it crosses cells that are "
            "not mapped yet or that the robot cannot drive through"
        )
    return plan


def waypoint_budget(plan: Plan) -> int:
    """How many moves the robot may take to reach a waypoint before it gives up on it: twice
    the plan's length, and 10 more for detours around what it finds on the way."""
    return 2 * plan.cost + 10
