"""Turn-aware planning over the belief grid: hand grids with known shortest plans, the
nearest-frontier baseline, following the exploration direction, and equivalence with a
plain queue-based search (the original pure-Python planner) on random grids."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robot_bridge.types import Action
from server.deliberation import frontier
from server.deliberation.cells import PASSABLE, CellBelief
from server.deliberation.exploration import region_utilities
from server.deliberation.frontier import (
    Plan,
    Target,
    TargetKind,
    interest_around,
    isolated_nearest_plan,
    nearest_frontier_plan,
    plan_to,
    plan_toward_region,
)
from sim.geometry import Heading, Pose

B = CellBelief
F, L, R, BK = Action.FORWARD, Action.ROTATE_LEFT, Action.ROTATE_RIGHT, Action.BACKWARD
N, E, S, W = Heading.N, Heading.E, Heading.S, Heading.W
IMPASSABLE = [b for b in CellBelief if not b.passable]


def explored(rows: int, cols: int) -> np.ndarray:
    return np.full((rows, cols), B.OPEN_VISITED, dtype=np.uint8)


def drive(pose: Pose, actions: tuple[Action, ...]) -> list[Pose]:
    """The poses a plan passes through, the start included."""
    poses = [pose]
    for action in actions:
        if action is F:
            pose = pose.moved(*pose.ahead())
        elif action is BK:
            pose = pose.moved(*pose.behind())
        elif action is L:
            pose = pose.turned(pose.heading.left())
        else:
            pose = pose.turned(pose.heading.right())
        poses.append(pose)
    return poses


def assert_safe_and_resolving(grid: np.ndarray, start: Pose, plan: Plan) -> None:
    """The plan enters only passable cells, ends where it says and resolves its target."""
    poses = drive(start, plan.actions)
    rows, cols = grid.shape
    for pose in poses[1:]:
        if (pose.x, pose.y) != (start.x, start.y):
            assert 0 <= pose.x < cols and 0 <= pose.y < rows, pose
            assert PASSABLE[grid[pose.y, pose.x]], (pose, B(int(grid[pose.y, pose.x])))
    assert poses[-1] == plan.end
    if plan.target.kind is TargetKind.ENTER:
        assert (plan.end.x, plan.end.y) == plan.target.cell
    else:
        assert plan.end.ahead() == plan.target.cell


# -- plan_to ----------------------------------------------------------------------------------


def test_straight_corridor_forward():
    grid = explored(1, 5)
    plan = plan_to(grid, Pose(0, 0, E), enter=[(4, 0)])
    assert plan == Plan(Target((4, 0), TargetKind.ENTER), (F, F, F, F), Pose(4, 0, E))
    assert plan.cost == 4 and plan.action is F


def test_corridor_facing_away_backs_up_or_turns_when_backward_is_not_allowed():
    grid = explored(1, 5)
    back = plan_to(grid, Pose(0, 0, W), enter=[(4, 0)])
    assert back is not None and back.actions == (BK, BK, BK, BK) and back.end == Pose(4, 0, W)
    turn = plan_to(grid, Pose(0, 0, W), enter=[(4, 0)], allow_backward=False)
    # Two turns either way; left comes first among equals.
    assert turn is not None and turn.actions == (L, L, F, F, F, F)
    assert turn.end == Pose(4, 0, E)


def test_face_a_cell_from_a_neighbour():
    grid = explored(3, 3)
    grid[0, 1] = B.UNKNOWN
    plan = plan_to(grid, Pose(1, 2, S), face=[(1, 0)])
    # Three steps are needed; of L L F, R R F and B L L, the first is L L F.
    assert plan == Plan(Target((1, 0), TargetKind.FACE), (L, L, F), Pose(1, 1, N))


def test_nothing_to_do_when_already_facing_or_standing_on_the_target():
    grid = explored(2, 2)
    facing = plan_to(grid, Pose(0, 1, N), face=[(0, 0)])
    assert facing is not None and facing.actions == () and facing.action is None
    assert facing.cost == 0 and facing.end == Pose(0, 1, N)
    standing = plan_to(grid, Pose(0, 1, N), enter=[(0, 1)])
    assert standing is not None and standing.actions == ()
    assert standing.target == Target((0, 1), TargetKind.ENTER)


def test_enter_is_reported_when_a_pose_meets_both_goals():
    grid = explored(3, 3)
    plan = plan_to(grid, Pose(1, 2, N), enter=[(1, 1)], face=[(1, 0)])
    assert plan is not None and plan.actions == (F,)
    assert plan.target == Target((1, 1), TargetKind.ENTER)


@pytest.mark.parametrize("blocker", IMPASSABLE)
def test_plans_go_around_cells_that_are_not_known_passable(blocker: CellBelief):
    grid = explored(3, 5)
    grid[1, 1] = blocker
    start = Pose(0, 1, E)
    # Out of row 1, four cells east, back into row 1: six moves and three turns, or two
    # turns when the robot backs east facing west, which comes first (L before R).
    plan = plan_to(grid, start, enter=[(4, 1)])
    assert plan is not None and plan.actions == (L, F, L, BK, BK, BK, BK, L, F)
    no_back = plan_to(grid, start, enter=[(4, 1)], allow_backward=False)
    assert no_back is not None and no_back.actions == (L, F, R, F, F, F, F, R, F)
    for p in (plan, no_back):
        assert all((pose.x, pose.y) != (1, 1) for pose in drive(start, p.actions))
        assert_safe_and_resolving(grid, start, p)


@pytest.mark.parametrize("blocker", IMPASSABLE)
def test_an_enter_cell_that_is_not_passable_cannot_be_reached(blocker: CellBelief):
    grid = explored(3, 3)
    grid[0, 0] = blocker
    assert plan_to(grid, Pose(1, 1, N), enter=[(0, 0)]) is None


def test_none_when_the_goal_is_walled_off():
    grid = explored(3, 5)
    grid[:, 2] = B.NON_CLIMBABLE
    assert plan_to(grid, Pose(0, 1, E), enter=[(4, 1)]) is None
    assert plan_to(grid, Pose(0, 1, E), face=[(4, 1)]) is None
    # The wall itself can be faced.
    wall = plan_to(grid, Pose(0, 1, E), face=[(2, 1)])
    assert wall is not None and wall.actions == (F,)


def test_cells_outside_the_grid_and_poses_outside_are_refused():
    grid = explored(2, 3)
    with pytest.raises(ValueError, match=r"an enter cell \(3, 0\) is outside the 3×2 grid"):
        plan_to(grid, Pose(0, 0, N), enter=[(3, 0)])
    with pytest.raises(ValueError, match=r"a face cell \(0, -1\) is outside"):
        plan_to(grid, Pose(0, 0, N), face=[(0, -1)])
    with pytest.raises(ValueError, match="the robot's pose 5 0 N is outside the 3×2 grid"):
        plan_to(grid, Pose(5, 0, N), enter=[(0, 0)])
    with pytest.raises(ValueError, match="integer CellBelief"):
        plan_to(grid.astype(float), Pose(0, 0, N), enter=[(1, 0)])


# -- nearest frontier ---------------------------------------------------------------------------


def test_nearest_frontier_enters_open_unvisited_and_faces_unknown():
    grid = explored(1, 6)
    grid[0, 4] = B.OPEN_UNVISITED
    plan = nearest_frontier_plan(grid, Pose(1, 0, E))
    assert plan == Plan(Target((4, 0), TargetKind.ENTER), (F, F, F), Pose(4, 0, E))
    grid[0, 3] = B.UNKNOWN  # now nearer, and it blocks the corridor
    plan = nearest_frontier_plan(grid, Pose(1, 0, E))
    assert plan == Plan(Target((3, 0), TargetKind.FACE), (F,), Pose(2, 0, E))


@pytest.mark.parametrize(
    ("belief", "kind"),
    [
        (B.OPEN_UNVISITED, TargetKind.ENTER),
        (B.CLIMBABLE_UNVISITED, TargetKind.ENTER),
        (B.UNKNOWN, TargetKind.FACE),
        (B.UNKNOWN_OBSTACLE, TargetKind.FACE),
    ],
)
def test_nearest_frontier_resolves_each_cell_of_interest(belief: CellBelief, kind: TargetKind):
    grid = explored(3, 3)
    grid[1, 2] = belief
    plan = nearest_frontier_plan(grid, Pose(1, 1, N))
    assert plan is not None and plan.target == Target((2, 1), kind)
    # Entering takes two steps: L B comes before R F (left before right).
    assert plan.actions == ((L, BK) if kind is TargetKind.ENTER else (R,))


def test_nearest_frontier_counts_turns():
    """Behind the robot one step away (B) beats ahead-left two moves and a turn away."""
    grid = explored(3, 3)
    grid[2, 1] = B.OPEN_UNVISITED  # behind (1, 1) facing N
    grid[0, 0] = B.OPEN_UNVISITED
    plan = nearest_frontier_plan(grid, Pose(1, 1, N))
    assert plan is not None and plan.actions == (BK,) and plan.target.cell == (1, 2)
    no_back = nearest_frontier_plan(grid, Pose(1, 1, N), allow_backward=False)
    # Without backward: (0, 0) via F L F, or (1, 2) via L L F, both 3; F comes first.
    assert no_back is not None and no_back.actions == (F, L, F)
    assert no_back.target.cell == (0, 0)


def test_nearest_frontier_none_when_explored_or_walled_in():
    assert nearest_frontier_plan(explored(4, 4), Pose(1, 1, N)) is None
    grid = np.full((5, 5), B.UNKNOWN, dtype=np.uint8)
    grid[1:4, 1:4] = B.NON_CLIMBABLE
    grid[2, 2] = B.OPEN_VISITED
    assert nearest_frontier_plan(grid, Pose(2, 2, N)) is None


def test_nearest_frontier_skips_excluded_cells_and_the_robots_own_cell():
    grid = explored(1, 5)
    grid[0, 3] = B.UNKNOWN
    grid[0, 4] = B.OPEN_UNVISITED
    assert nearest_frontier_plan(grid, Pose(0, 0, E), exclude=[(3, 0)]) is None  # (4,0) behind
    grid[0, 3] = B.OPEN_VISITED
    plan = nearest_frontier_plan(grid, Pose(0, 0, E), exclude=[(3, 0)])
    assert plan is not None and plan.target.cell == (4, 0)  # driven through (3, 0)
    own = explored(1, 3)
    own[0, 1] = B.UNKNOWN  # the robot stands on it: nothing to face
    assert nearest_frontier_plan(own, Pose(1, 0, E)) is None


# -- isolated_nearest_plan ----------------------------------------------------------------------


def test_interest_around_counts_the_eight_neighbours_of_interest():
    grid = explored(3, 4)
    grid[0, 0] = B.UNKNOWN
    grid[1, 1] = B.OPEN_UNVISITED
    grid[2, 3] = B.UNKNOWN_OBSTACLE
    grid[0, 3] = B.NON_CLIMBABLE  # explored: not of interest
    expected = np.array(
        [
            [1, 2, 1, 0],
            [2, 1, 2, 1],
            [1, 1, 2, 0],
        ]
    )
    assert interest_around(grid).tolist() == expected.tolist()


def isolated_corridor() -> np.ndarray:
    """A robot at (2, 2) facing east. Ahead (F, one step) an open unvisited cell with two
    more above and below it; behind (B, one step) one whose neighbours are all explored."""
    grid = explored(5, 5)
    grid[:, 4] = B.NON_CLIMBABLE
    grid[(1, 2, 3), 3] = B.OPEN_UNVISITED
    grid[2, 1] = B.OPEN_UNVISITED
    return grid


def test_the_most_isolated_of_the_nearest_cells_goes_first():
    grid = isolated_corridor()
    pose = Pose(2, 2, E)
    # Nearest-frontier: both are one step away; forward comes first in the search order.
    assert nearest_frontier_plan(grid, pose) == Plan(
        Target((3, 2), TargetKind.ENTER), (F,), Pose(3, 2, E)
    )
    # (1, 2) has nothing of interest around it, (3, 2) has two cells: back up first.
    assert interest_around(grid)[2, 1] == 0 and interest_around(grid)[2, 3] == 2
    plan = isolated_nearest_plan(grid, pose)
    assert plan == Plan(Target((1, 2), TargetKind.ENTER), (BK,), Pose(1, 2, E))
    # Isolation only breaks ties of travel: a nearer cell still goes first.
    grid[2, 1] = B.OPEN_VISITED
    grid[0, 0] = B.OPEN_UNVISITED  # isolated, but four steps away
    plan = isolated_nearest_plan(grid, pose)
    assert plan is not None and plan.target.cell == (3, 2) and plan.cost == 1


def test_the_preferred_cells_break_the_ties_that_are_left():
    grid = explored(3, 5)
    grid[1, (0, 4)] = B.OPEN_UNVISITED  # two steps each from (2, 1) facing north, isolated
    pose = Pose(2, 1, N)
    plan = isolated_nearest_plan(grid, pose)
    assert plan is not None and plan.target.cell == (0, 1)  # left before right
    assert plan.actions == (L, F, F)
    prefer = np.zeros(grid.shape, dtype=bool)
    prefer[:, 3:] = True
    plan = isolated_nearest_plan(grid, pose, prefer=prefer)
    # L B B and R F F are both three steps; left comes first.
    assert plan is not None and plan.target.cell == (4, 1) and plan.actions == (L, BK, BK)
    prefer[:] = False  # no nearest cell in it: the mask says nothing
    assert isolated_nearest_plan(grid, pose, prefer=prefer) == isolated_nearest_plan(grid, pose)
    with pytest.raises(ValueError, match="one flag per cell"):
        isolated_nearest_plan(grid, pose, prefer=np.zeros((2, 2), dtype=bool))


def test_isolated_nearest_plan_none_when_explored_and_skips_excluded_cells():
    assert isolated_nearest_plan(explored(4, 4), Pose(1, 1, N)) is None
    grid = isolated_corridor()
    plan = isolated_nearest_plan(grid, Pose(2, 2, E), exclude=[(1, 2)])
    assert plan is not None and plan.target.cell == (3, 2)


@pytest.mark.parametrize("seed", range(2))
def test_isolated_plans_are_nearest_safe_and_most_isolated_on_random_grids(seed: int):
    rng = np.random.default_rng(1000 + seed)
    for _ in range(150):
        grid, pose = random_belief(rng)
        backward = bool(rng.random() < 0.7)
        nearest = nearest_frontier_plan(grid, pose, allow_backward=backward)
        plan = isolated_nearest_plan(grid, pose, allow_backward=backward)
        assert (plan is None) == (nearest is None)
        if plan is None or nearest is None:
            continue
        assert plan.cost == nearest.cost
        assert_safe_and_resolving(grid, pose, plan)
        around = interest_around(grid)
        (px, py), (nx, ny) = plan.target.cell, nearest.target.cell
        assert around[py, px] <= around[ny, nx]
        if around[py, px] == around[ny, nx]:
            assert plan == nearest  # same isolation: the search order decides, as there


# -- plan_toward_region -------------------------------------------------------------------------


def region_grid() -> np.ndarray:
    """7×7, robot at (3, 3) facing N. Region N holds (1,0) open unvisited next to the
    unknown (0,0): ω·λ·δ = 4·p1·q2 = 80; (3,1) open unvisited, 4·1·q1 = 20; (0,0) itself,
    1·p2·q2 = 16."""
    grid = explored(7, 7)
    grid[0, 1] = B.OPEN_UNVISITED
    grid[0, 0] = B.UNKNOWN
    grid[1, 3] = B.OPEN_UNVISITED
    return grid


def test_region_plan_goes_to_the_most_valuable_cell():
    grid = region_grid()
    utility = region_utilities(grid, 3, 3)
    assert utility.direction is N
    assert utility.cell_values[0, 1] == 80 and utility.cell_values[1, 3] == 20
    assert utility.cell_values[0, 0] == 16
    plan = plan_toward_region(grid, Pose(3, 3, N), utility)
    assert plan == Plan(
        Target((1, 0), TargetKind.ENTER), (F, F, F, L, F, F), Pose(1, 0, W), region=N
    )


def test_region_plan_nearest_pick_goes_to_the_cheapest_cell():
    grid = region_grid()
    utility = region_utilities(grid, 3, 3)
    plan = plan_toward_region(grid, Pose(3, 3, N), utility, pick="nearest")
    assert plan == Plan(Target((3, 1), TargetKind.ENTER), (F, F), Pose(3, 1, N), region=N)


def test_region_plan_value_ties_go_to_the_cheaper_then_the_north_west_cell():
    grid = explored(7, 7)
    grid[1, 2] = grid[1, 4] = B.OPEN_UNVISITED  # mirror images: equal value, equal cost 4
    utility = region_utilities(grid, 3, 3)
    assert utility.cell_values[1, 2] == utility.cell_values[1, 4] > 0
    plan = plan_toward_region(grid, Pose(3, 3, N), utility)
    assert plan == Plan(Target((2, 1), TargetKind.ENTER), (F, F, L, F), Pose(2, 1, W), region=N)
    # Walls that leave both values alone (λ counts cells of interest only) but make the way
    # to (2, 1) dearer: (4, 1) is now the cheaper of the two, 5 steps by backing east and
    # north (L B comes before R F).
    grid[1, 3] = B.NON_CLIMBABLE
    grid[2, 2] = B.DROP
    utility = region_utilities(grid, 3, 3)
    assert utility.cell_values[1, 2] == utility.cell_values[1, 4]
    plan = plan_toward_region(grid, Pose(3, 3, N), utility)
    assert plan == Plan(
        Target((4, 1), TargetKind.ENTER), (F, L, BK, L, BK), Pose(4, 1, S), region=N
    )


def test_region_plan_nearest_ties_go_to_the_higher_value_then_north_then_west():
    grid = explored(7, 7)
    grid[1, 2] = grid[1, 4] = B.OPEN_UNVISITED  # both 4 steps away
    grid[0, 5] = B.UNKNOWN  # raises the value of (4, 1) only (and is 5 steps away)
    utility = region_utilities(grid, 3, 3)
    assert utility.cell_values[1, 4] > utility.cell_values[1, 2]
    plan = plan_toward_region(grid, Pose(3, 3, N), utility, pick="nearest")
    assert plan == Plan(Target((4, 1), TargetKind.ENTER), (F, F, L, BK), Pose(4, 1, W), region=N)
    # West region: (1, 2) and (1, 4), equal value and cost: the northern one.
    grid = explored(7, 7)
    grid[2, 1] = grid[4, 1] = B.OPEN_UNVISITED
    utility = region_utilities(grid, 3, 3)
    assert utility.direction is W
    plan = plan_toward_region(grid, Pose(3, 3, W), utility, pick="nearest")
    assert plan == Plan(Target((1, 2), TargetKind.ENTER), (F, F, L, BK), Pose(1, 2, S), region=W)


def test_region_plan_faces_unknown_cells():
    grid = explored(5, 5)
    grid[0, 2] = B.UNKNOWN_OBSTACLE
    utility = region_utilities(grid, 2, 2)
    for pick in ("value", "nearest"):
        plan = plan_toward_region(grid, Pose(2, 2, N), utility, pick=pick)
        assert plan == Plan(Target((2, 0), TargetKind.FACE), (F,), Pose(2, 1, N), region=N)


def test_region_plan_falls_back_to_the_next_region():
    grid = explored(7, 7)
    grid[0, :6] = B.UNKNOWN  # region N, behind a wall
    grid[0, 6] = grid[1, :] = B.NON_CLIMBABLE
    grid[3, 0] = B.OPEN_UNVISITED  # region W, reachable
    utility = region_utilities(grid, 3, 3)
    assert utility.direction is N
    assert utility.ranked()[:2] == (N, W)
    plan = plan_toward_region(grid, Pose(3, 3, N), utility)
    assert plan == Plan(Target((0, 3), TargetKind.ENTER), (L, F, F, F), Pose(0, 3, W), region=W)
    assert plan_toward_region(grid, Pose(3, 3, N), utility, fallback=False) is None
    direct = plan_toward_region(grid, Pose(3, 3, N), utility, direction=W, fallback=False)
    assert direct == plan


def test_region_plan_excludes_cells():
    grid = region_grid()
    utility = region_utilities(grid, 3, 3)
    plan = plan_toward_region(grid, Pose(3, 3, N), utility, exclude=[(1, 0)])
    assert plan is not None and plan.target.cell == (3, 1)  # 20 beats 16


def test_region_plan_none_when_nothing_is_of_interest():
    grid = explored(4, 4)
    utility = region_utilities(grid, 1, 1)
    assert utility.direction is None
    assert plan_toward_region(grid, Pose(1, 1, N), utility) is None
    assert plan_toward_region(grid, Pose(1, 1, N), utility, pick="nearest") is None


def test_region_plan_refuses_a_stale_utility_or_an_unknown_pick():
    grid = region_grid()
    utility = region_utilities(grid, 3, 3)
    with pytest.raises(ValueError, match=r"computed for the cell \(3, 3\).*recompute it"):
        plan_toward_region(grid, Pose(3, 4, N), utility)
    with pytest.raises(ValueError, match="pick = 'closest' is not one of 'value', 'nearest'"):
        plan_toward_region(grid, Pose(3, 3, N), utility, pick="closest")  # type: ignore[arg-type]


# -- the original planner, as a reference ---------------------------------------------------------

State = tuple[int, int, int]
ENTER_KINDS = (B.OPEN_UNVISITED, B.CLIMBABLE_UNVISITED)
FACE_KINDS = (B.UNKNOWN, B.UNKNOWN_OBSTACLE)


def reference_search(
    grid: np.ndarray, pose: Pose, allow_backward: bool, goals: set[State] | None
) -> tuple[State | None, dict[State, State | None], dict[State, Action]]:
    """A queue-based breadth-first search over (x, y, heading) trying F, L, R, B in that
    order, stopping at the first goal discovered: the planner as first written."""
    rows, cols = grid.shape

    def passable(x: int, y: int) -> bool:
        if (x, y) == (pose.x, pose.y):
            return True
        return 0 <= x < cols and 0 <= y < rows and bool(PASSABLE[grid[y, x]])

    start = (pose.x, pose.y, int(pose.heading))
    parent: dict[State, State | None] = {start: None}
    how: dict[State, Action] = {}
    if goals is not None and start in goals:
        return start, parent, how
    queue = deque([start])
    while queue:
        x, y, h = queue.popleft()
        d = Heading(h)
        moves: list[tuple[State, Action]] = []
        if passable(x + d.dx, y + d.dy):
            moves.append(((x + d.dx, y + d.dy, h), F))
        moves += [((x, y, (h + 3) % 4), L), ((x, y, (h + 1) % 4), R)]
        if allow_backward and passable(x - d.dx, y - d.dy):
            moves.append(((x - d.dx, y - d.dy, h), BK))
        for nxt, action in moves:
            if nxt not in parent:
                parent[nxt] = (x, y, h)
                how[nxt] = action
                if goals is not None and nxt in goals:
                    return nxt, parent, how
                queue.append(nxt)
    return None, parent, how


def reference_path(
    goal: State, parent: dict[State, State | None], how: dict[State, Action]
) -> tuple[Action, ...]:
    path = []
    state: State | None = goal
    while parent[state] is not None:  # type: ignore[index]
        path.append(how[state])  # type: ignore[index]
        state = parent[state]  # type: ignore[index]
    return tuple(reversed(path))


def face_states(grid: np.ndarray, pose: Pose, cell: tuple[int, int]) -> list[State]:
    rows, cols = grid.shape
    states = []
    for h in Heading:
        sx, sy = cell[0] - h.dx, cell[1] - h.dy
        if (sx, sy) == (pose.x, pose.y) or (
            0 <= sx < cols and 0 <= sy < rows and PASSABLE[grid[sy, sx]]
        ):
            states.append((sx, sy, int(h)))
    return states


def enter_states(grid: np.ndarray, pose: Pose, cell: tuple[int, int]) -> list[State]:
    x, y = cell
    if (x, y) == (pose.x, pose.y) or PASSABLE[grid[y, x]]:
        return [(x, y, h) for h in range(4)]
    return []


def reference_nearest(grid: np.ndarray, pose: Pose, allow_backward: bool) -> Plan | None:
    rows, cols = grid.shape
    enter: set[State] = set()
    face: set[State] = set()
    for y in range(rows):
        for x in range(cols):
            if (x, y) == (pose.x, pose.y):
                continue
            if grid[y, x] in ENTER_KINDS:
                enter |= set(enter_states(grid, pose, (x, y)))
            elif grid[y, x] in FACE_KINDS:
                face |= set(face_states(grid, pose, (x, y)))
    goal, parent, how = reference_search(grid, pose, allow_backward, enter | face)
    if goal is None:
        return None
    end = Pose(goal[0], goal[1], Heading(goal[2]))
    if goal in enter:
        target = Target((end.x, end.y), TargetKind.ENTER)
    else:
        target = Target(end.ahead(), TargetKind.FACE)
    return Plan(target, reference_path(goal, parent, how), end)


def reference_region(grid: np.ndarray, pose: Pose, allow_backward: bool, pick: str) -> Plan | None:
    """plan_toward_region's documented choice, cell by cell."""
    utility = region_utilities(grid, pose.x, pose.y)
    if utility.direction is None:
        return None
    _, parent, how = reference_search(grid, pose, allow_backward, None)
    discovery = {state: index for index, state in enumerate(parent)}
    depth: dict[State, int] = {}

    def cost(state: State) -> float:
        if state not in parent:
            return float("inf")
        if state not in depth:
            up = parent[state]
            depth[state] = 0 if up is None else int(cost(up)) + 1
        return depth[state]

    rows, cols = grid.shape
    for region in utility.ranked(prefer=utility.direction):
        options = []
        for y in range(rows):
            for x in range(cols):
                value = float(utility.cell_values[y, x])
                if utility.regions[y, x] != region or value <= 0 or (x, y) == (pose.x, pose.y):
                    continue
                states = (
                    enter_states(grid, pose, (x, y))
                    if grid[y, x] in ENTER_KINDS
                    else face_states(grid, pose, (x, y))
                )
                # The cheapest, and among those the first found: the first plan in F L R B.
                best = min(states, key=lambda s: (cost(s), discovery.get(s, 0)), default=None)
                if best is not None and np.isfinite(cost(best)):
                    options.append((value, cost(best), y, x, best))
        if not options:
            continue
        if pick == "value":
            top = max(o[0] for o in options)
            tied = [o for o in options if o[0] >= top * (1 - 1e-9)]
            value, _, y, x, goal = min(tied, key=lambda o: (o[1], o[2], o[3]))
        else:
            low = min(o[1] for o in options)
            tied = [o for o in options if o[1] == low]
            top = max(o[0] for o in tied)
            tied = [o for o in tied if o[0] >= top * (1 - 1e-9)]
            value, _, y, x, goal = min(tied, key=lambda o: (o[2], o[3]))
        kind = TargetKind.ENTER if grid[y, x] in ENTER_KINDS else TargetKind.FACE
        end = Pose(goal[0], goal[1], Heading(goal[2]))
        return Plan(Target((x, y), kind), reference_path(goal, parent, how), end, region)
    return None


def random_belief(rng: np.random.Generator) -> tuple[np.ndarray, Pose]:
    rows, cols = (int(v) for v in rng.integers(1, 13, size=2))
    # Mostly explored, open floor, with cells of every kind sprinkled in.
    weights = np.ones(len(CellBelief))
    weights[B.OPEN_VISITED] = rng.uniform(0, 20)
    grid = rng.choice(len(CellBelief), size=(rows, cols), p=weights / weights.sum())
    grid = grid.astype(np.uint8)
    x, y = int(rng.integers(cols)), int(rng.integers(rows))
    grid[y, x] = B.OPEN_VISITED
    return grid, Pose(x, y, Heading(int(rng.integers(4))))


@pytest.mark.parametrize("seed", range(4))
def test_same_plans_as_the_reference_search_on_random_grids(seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(150):
        grid, pose = random_belief(rng)
        backward = bool(rng.random() < 0.7)
        rows, cols = grid.shape
        assert nearest_frontier_plan(grid, pose, allow_backward=backward) == reference_nearest(
            grid, pose, backward
        )
        utility = region_utilities(grid, pose.x, pose.y)
        for pick in ("value", "nearest"):
            assert plan_toward_region(
                grid,
                pose,
                utility,
                allow_backward=backward,
                pick=pick,
            ) == reference_region(grid, pose, backward, pick)
        cells = [(int(rng.integers(cols)), int(rng.integers(rows))) for _ in range(3)]
        goals = {s for c in cells[:2] for s in enter_states(grid, pose, c)}
        goals |= {s for s in face_states(grid, pose, cells[2])}
        goal, parent, how = reference_search(grid, pose, backward, goals)
        plan = plan_to(grid, pose, enter=cells[:2], face=cells[2:], allow_backward=backward)
        if goal is None:
            assert plan is None
        else:
            assert plan is not None
            assert plan.actions == reference_path(goal, parent, how)
            assert plan.end == Pose(goal[0], goal[1], Heading(goal[2]))


@pytest.mark.parametrize("budget", [0, 10**9])
def test_the_python_and_the_c_search_find_the_same_plans(
    monkeypatch: pytest.MonkeyPatch, budget: int
):
    """A goal close by is searched in Python, a far one in C: force either everywhere."""
    monkeypatch.setattr(frontier, "_nearby_budget", lambda size: budget)
    rng = np.random.default_rng(99)
    for _ in range(200):
        grid, pose = random_belief(rng)
        backward = bool(rng.random() < 0.7)
        plan = nearest_frontier_plan(grid, pose, allow_backward=backward)
        assert plan == reference_nearest(grid, pose, backward)
        rows, cols = grid.shape
        cell = (int(rng.integers(cols)), int(rng.integers(rows)))
        goal, parent, how = reference_search(
            grid, pose, backward, set(face_states(grid, pose, cell))
        )
        faced = plan_to(grid, pose, face=[cell], allow_backward=backward)
        assert (faced is None) == (goal is None)
        if faced is not None and goal is not None:
            assert faced.actions == reference_path(goal, parent, how)


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), backward=st.booleans())
def test_plans_only_enter_passable_cells_and_resolve_their_target(seed: int, backward: bool):
    grid, pose = random_belief(np.random.default_rng(seed))
    plan = nearest_frontier_plan(grid, pose, allow_backward=backward)
    if plan is not None:
        assert_safe_and_resolving(grid, pose, plan)
        assert grid[plan.target.cell[1], plan.target.cell[0]] in ENTER_KINDS + FACE_KINDS
        if not backward:
            assert BK not in plan.actions
    utility = region_utilities(grid, pose.x, pose.y)
    region = plan_toward_region(grid, pose, utility, allow_backward=backward)
    assert (region is None) == (plan is None)  # both resolve any reachable cell of interest
    if region is not None and plan is not None:
        assert_safe_and_resolving(grid, pose, region)
        assert region.cost >= plan.cost
        assert utility.regions[region.target.cell[1], region.target.cell[0]] == region.region
