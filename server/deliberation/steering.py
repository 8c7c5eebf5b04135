"""Weights that steer (issue 16, point 6): the target choice when one of the operator's
weights stands out.

With equal weights the ``DirectionPicker`` takes the nearest reachable cell of interest
(the most isolated first, D_E breaking the ties that are left), and the weights can only
break ties. When a weight stands above the others (``steering_strengths``), its criterion
enters the choice itself, in robot steps (``SteeringGains``):

- **terrain** w_l, less climbing: every move onto a climbable cell costs
  ``1 + climb·s_l`` steps, so the way goes round rubble where a detour is short, and a
  cell of interest behind rubble waits; the target itself, if climbable, must be entered
  to be explored and is not charged;
- **neighbours** w_p, more compact exploration: a target's score drops by
  ``isolation·s_p`` × the share of its 8 neighbours already explored, so that holes in
  the explored area are closed before the robot moves on, even a few steps farther;
- **travel** w_q, fewer turns: every 90° turn costs ``1 + turn·s_q`` steps, so the way
  and the target that keep the robot's heading win.

The score of a cell of interest is the cheapest such way to resolve it (enter it if open
or climbable, face it if unknown) minus its isolation bonus; the lowest score wins, ties
going to the more isolated cell, then to D_E's region (``prefer``), then north, then
west. The search is Dijkstra's over the states (cell, heading) of ``planning``'s
turn-aware model, the same moves and passable cells. The plan's actions are the real
primitives; ``Plan.cost`` counts them, penalties aside.
"""

from __future__ import annotations

from collections.abc import Collection

import numpy as np
from scipy.sparse import csr_array
from scipy.sparse.csgraph import dijkstra

from robot_bridge.types import Action, Heading, Pose
from server.deliberation.cells import CELLS_OF_INTEREST, PASSABLE, CellBelief, check_grid
from server.deliberation.exploration_settings import SteeringGains
from server.deliberation.frontier import interest_around
from server.deliberation.planning import Cell, Plan, Target, TargetKind

__all__ = ["steered_plan"]

_CLIMBABLE = np.zeros(len(CellBelief), dtype=bool)
_CLIMBABLE[[CellBelief.CLIMBABLE_UNVISITED, CellBelief.CLIMBABLE_VISITED]] = True
_ENTER = np.zeros(len(CellBelief), dtype=bool)
_ENTER[[CellBelief.OPEN_UNVISITED, CellBelief.CLIMBABLE_UNVISITED]] = True
_FACE = np.zeros(len(CellBelief), dtype=bool)
_FACE[[CellBelief.UNKNOWN, CellBelief.UNKNOWN_OBSTACLE]] = True
_VISITED = np.zeros(len(CellBelief), dtype=bool)
_VISITED[[CellBelief.OPEN_VISITED, CellBelief.CLIMBABLE_VISITED]] = True
_TIE = 1e-9


def _graph(
    passable: np.ndarray, climb_cost: np.ndarray, turn_cost: float, allow_backward: bool
) -> csr_array:
    """The state graph ``cell * 4 + heading`` of the padded grid with the steered costs."""
    rows, width = passable.shape
    count = rows * width
    flat = passable.ravel()
    cells = np.flatnonzero(flat)
    step = np.array((-width, 1, width, -1))
    src: list[np.ndarray] = []
    dst: list[np.ndarray] = []
    cost: list[np.ndarray] = []
    move_cost = 1.0 + climb_cost.ravel()
    for heading in Heading:
        here = cells * 4 + heading
        moves = [cells + step[heading]]
        if allow_backward:
            moves.append(cells - step[heading])
        for target in moves:
            # Only inner cells are passable, so a step from one stays in the array.
            ok = flat[target]
            src.append(here[ok])
            dst.append(target[ok] * 4 + heading)
            cost.append(move_cost[target[ok]])
        for turned in ((heading + 3) % 4, (heading + 1) % 4):
            src.append(here)
            dst.append(cells * 4 + turned)
            cost.append(np.full(cells.size, 1.0 + turn_cost))
    size = count * 4
    return csr_array(
        (np.concatenate(cost), (np.concatenate(src), np.concatenate(dst))), shape=(size, size)
    )


def _actions(predecessors: np.ndarray, start: int, goal: int, width: int) -> tuple[Action, ...]:
    step = (-width, 1, width, -1)
    path: list[Action] = []
    state = goal
    while state != start:
        up = int(predecessors[state])
        if up >> 2 == state >> 2:
            path.append(Action.ROTATE_RIGHT if (state - up) & 3 == 1 else Action.ROTATE_LEFT)
        elif (state >> 2) - (up >> 2) == step[up & 3]:
            path.append(Action.FORWARD)
        else:
            path.append(Action.BACKWARD)
        state = up
    path.reverse()
    return tuple(path)


def steered_plan(
    grid: np.ndarray,
    pose: Pose,
    strengths: tuple[float, float, float],
    gains: SteeringGains,
    *,
    exclude: Collection[Cell] = (),
    prefer: np.ndarray | None = None,
    allow_backward: bool = True,
) -> Plan | None:
    """The plan to the cell of interest with the lowest steered score (module docstring):
    ``strengths`` = (s_l, s_p, s_q) of ``steering_strengths``. ``None`` when no cell of
    interest can be resolved; ``exclude`` as in ``frontier.nearest_frontier_plan``."""
    check_grid(grid)
    rows, cols = int(grid.shape[0]), int(grid.shape[1])
    if not (0 <= pose.x < cols and 0 <= pose.y < rows):
        raise ValueError(f"the robot's pose {pose} is outside the {cols}×{rows} grid")
    s_l, s_p, s_q = strengths
    width = cols + 2
    passable = np.zeros((rows + 2, width), dtype=bool)
    passable[1:-1, 1:-1] = PASSABLE[grid]
    passable[pose.y + 1, pose.x + 1] = True
    climb = np.zeros((rows + 2, width))
    climb[1:-1, 1:-1] = np.where(_CLIMBABLE[grid], gains.climb * s_l, 0.0)
    graph = _graph(passable, climb, gains.turn * s_q, allow_backward)
    start = ((pose.y + 1) * width + pose.x + 1) * 4 + int(pose.heading)
    dist, pred = dijkstra(graph, directed=True, indices=start, return_predecessors=True)
    dist = dist.reshape(rows + 2, width, 4)

    # The cheapest state resolving each cell: standing on it, or facing it.
    best = np.full((rows, cols), np.inf)
    goal = np.full((rows, cols), -1, dtype=np.int64)
    enter = _ENTER[grid]
    inner = dist[1:-1, 1:-1, :]
    heading_of = inner.argmin(axis=2)
    enter_cost = inner.min(axis=2) - climb[1:-1, 1:-1]
    ys, xs = np.nonzero(enter & np.isfinite(enter_cost))
    best[ys, xs] = enter_cost[ys, xs]
    goal[ys, xs] = (((ys + 1) * width + xs + 1) * 4) + heading_of[ys, xs]
    face = _FACE[grid]
    for heading in Heading:
        # Facing (x, y) with `heading` is standing in (x - dx, y - dy).
        stand = dist[1 - heading.dy : rows + 1 - heading.dy, 1 - heading.dx : cols + 1 - heading.dx]
        cost = np.where(face, stand[:, :, heading], np.inf)
        better = cost < best
        ys, xs = np.nonzero(better)
        best[ys, xs] = cost[ys, xs]
        goal[ys, xs] = (((ys + 1 - heading.dy) * width + xs + 1 - heading.dx) * 4) + heading
    best[pose.y, pose.x] = np.inf
    for x, y in exclude:
        if 0 <= x < cols and 0 <= y < rows:
            best[y, x] = np.inf
    best = np.where(CELLS_OF_INTEREST[grid], best, np.inf)
    if not np.isfinite(best).any():
        return None
    around = interest_around(grid)
    score = best - gains.isolation * s_p * (8 - around) / 8.0
    if s_p > 0:
        vy, vx = np.nonzero(_VISITED[grid])
        cy, cx = (vy.mean(), vx.mean()) if vy.size else (pose.y, pose.x)
        yy, xx = np.mgrid[0:rows, 0:cols]
        score = score + gains.spread * s_p * np.hypot(yy - cy, xx - cx)
    low = score[np.isfinite(score)].min()
    tied = np.isfinite(score) & (score <= low + _TIE * max(1.0, abs(low)))
    tied &= around == around[tied].min()
    if prefer is not None and (tied & prefer).any():
        tied &= prefer
    y, x = (int(v) for v in np.argwhere(tied)[0])  # north, then west
    state = int(goal[y, x])
    kind = TargetKind.ENTER if enter[y, x] else TargetKind.FACE
    cell, facing = divmod(state, 4)
    end = Pose(cell % width - 1, cell // width - 1, Heading(facing))
    return Plan(Target((x, y), kind), _actions(pred, start, state, width), end)
