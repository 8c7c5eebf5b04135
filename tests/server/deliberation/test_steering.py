"""Weights that steer (issue 16, point 6): on hand-built belief maps, each weight that stands
above the others moves the target choice towards its criterion, and equal weights keep the
choice of the rule as it was measured."""

from __future__ import annotations

import math

import numpy as np
import pytest

from server.deliberation.errors import ConfigError
from server.deliberation.exploration import ExplorationWeights
from server.deliberation.exploration_settings import SteeringGains, steering_strengths
from server.deliberation.planning import Plan
from server.deliberation.steering import steered_plan
from server.deliberation.targeting import DirectionPicker, ExplorationState
from sim.geometry import Pose
from tests.server.deliberation.plans import BK, B, F, L, N, R, assert_safe_and_resolving

EQUAL = (
    ExplorationWeights(1, 1, 1),
    ExplorationWeights(5, 5, 5),
    ExplorationWeights(0.3, 0.3, 0.3),
)
TERRAIN = ExplorationWeights(20, 1, 1)
NEIGHBOURS = ExplorationWeights(1, 20, 1)
TRAVEL = ExplorationWeights(1, 1, 20)


def choose(grid: np.ndarray, pose: Pose, weights: ExplorationWeights) -> Plan:
    state = ExplorationState(weights)
    plan = DirectionPicker().plan(grid, pose, state)
    assert plan is not None and state.target == plan.target.cell
    assert_safe_and_resolving(grid, pose, plan)
    return plan


def walls(rows: int, cols: int) -> np.ndarray:
    return np.full((rows, cols), B.NON_CLIMBABLE, dtype=np.uint8)


def test_strengths_count_only_a_weight_that_stands_above_the_others() -> None:
    for weights in EQUAL:
        assert steering_strengths(weights) == (0.0, 0.0, 0.0)
    high = 2 / 3 * math.log(20)
    assert steering_strengths(TERRAIN) == pytest.approx((high, 0, 0))
    assert steering_strengths(NEIGHBOURS) == pytest.approx((0, high, 0))
    assert steering_strengths(TRAVEL) == pytest.approx((0, 0, high))
    # Two high weights both steer; a low one lets the other two steer.
    s_l, s_p, s_q = steering_strengths(ExplorationWeights(20, 1, 20))
    assert s_l == pytest.approx(s_q) and s_l > 0 and s_p == 0
    s_l, s_p, s_q = steering_strengths(ExplorationWeights(1, 0.1, 1))
    assert s_l == pytest.approx(s_q) and s_l > 0 and s_p == 0


def corridor(ahead: int) -> tuple[np.ndarray, Pose]:
    """A north–south corridor, the robot in the middle facing north: the open unvisited
    cell two cells ahead and the one two cells behind are both two steps away (F F, or
    BK BK); the cell between the robot and the northern one is ``ahead``."""
    grid = walls(5, 3)
    grid[:, 1] = B.OPEN_VISITED
    grid[0, 1] = grid[4, 1] = B.OPEN_UNVISITED
    grid[1, 1] = ahead
    return grid, Pose(1, 2, N)


def test_a_high_terrain_weight_goes_round_the_climb_equal_weights_do_not() -> None:
    """Both targets are two steps away; the northern one lies over climbable rubble. The
    rule (equal weights) goes forward over it; a high w_l takes the flat way back."""
    grid, pose = corridor(B.CLIMBABLE_VISITED)
    for weights in EQUAL:
        plan = choose(grid, pose, weights)
        assert plan.target.cell == (1, 0) and plan.actions == (F, F)
    plan = choose(grid, pose, TERRAIN)
    assert plan.target.cell == (1, 4) and plan.actions == (BK, BK)
    # Without the rubble the terrain weight has nothing to avoid: forward, as the rule.
    flat, pose = corridor(B.OPEN_VISITED)
    assert choose(flat, pose, TERRAIN).target.cell == (1, 0)
    # The other weights do not care about the rubble.
    assert choose(grid, pose, NEIGHBOURS).target.cell == (1, 0)


def test_a_high_terrain_weight_routes_round_rubble_to_the_same_target() -> None:
    """One target, (2, 1), behind a ring round a wall: six steps over the top, past a
    climbable cell, or six round the bottom. The rule goes forward, over the top; a high w_l
    takes the bottom."""
    grid = np.full((3, 3), B.OPEN_VISITED, dtype=np.uint8)
    grid[1, 1] = B.NON_CLIMBABLE
    grid[0, 1] = B.CLIMBABLE_VISITED
    grid[1, 2] = B.OPEN_UNVISITED
    pose = Pose(0, 1, N)
    for weights in EQUAL:
        plan = choose(grid, pose, weights)
        assert plan.target.cell == (2, 1) and plan.cost == 6
        assert (1, 0) in _cells(pose, plan)
    plan = choose(grid, pose, TERRAIN)
    assert plan.target.cell == (2, 1) and plan.cost == 6
    assert (1, 0) not in _cells(pose, plan)


def _cells(pose: Pose, plan: Plan) -> set[tuple[int, int]]:
    from tests.server.deliberation.plans import drive

    return {(p.x, p.y) for p in drive(pose, plan.actions)}


def fork_of_turns() -> tuple[np.ndarray, Pose]:
    """Two targets two steps away: (2, 1) straight ahead (F F) and (3, 3) to the right
    (R F). The right one is enclosed by explored cells; unknown cells lie round the one
    ahead, so the rule (isolated first) takes the right one."""
    grid = walls(5, 5)
    grid[3, 2] = grid[2, 2] = B.OPEN_VISITED
    grid[1, 2] = B.OPEN_UNVISITED
    grid[0, 1:4] = B.UNKNOWN
    grid[3, 3] = B.OPEN_UNVISITED
    return grid, Pose(2, 3, N)


def test_a_high_travel_weight_keeps_the_heading_equal_weights_do_not() -> None:
    grid, pose = fork_of_turns()
    for weights in EQUAL:
        plan = choose(grid, pose, weights)
        assert plan.target.cell == (3, 3) and plan.cost == 2
        assert set(plan.actions) & {L, R}
    plan = choose(grid, pose, TRAVEL)
    # Straight on: the open cell ahead, or the unknown one beyond it (faced from there).
    assert plan.target.cell in {(2, 1), (2, 0)} and plan.actions == (F, F)


def test_a_high_neighbours_weight_closes_a_hole_a_step_farther() -> None:
    """The nearest targets (one step: the open cell ahead, or the unknown one beyond it)
    have unknown cells round them; a hole enclosed by explored cells is two steps behind
    (BK BK). The rule takes a nearest one; a high w_p closes the hole first; the travel
    weight does not."""
    grid = walls(7, 7)
    grid[4, 3] = grid[5, 3] = B.OPEN_VISITED
    grid[3, 3] = B.OPEN_UNVISITED
    grid[2, 2:5] = B.UNKNOWN
    grid[6, 3] = B.OPEN_UNVISITED  # the hole: every neighbour explored
    pose = Pose(3, 4, N)
    for weights in EQUAL:
        plan = choose(grid, pose, weights)
        assert plan.cost == 1 and plan.target.cell != (3, 6)
    plan = choose(grid, pose, NEIGHBOURS)
    assert plan.target.cell == (3, 6) and plan.actions == (BK, BK)
    assert choose(grid, pose, TRAVEL).target.cell != (3, 6)


def test_the_steered_plan_is_a_real_plan_and_none_when_nothing_is_left() -> None:
    grid, pose = fork_of_turns()
    strengths = steering_strengths(TRAVEL)
    plan = steered_plan(grid, pose, strengths, SteeringGains())
    assert plan is not None and plan.cost == len(plan.actions)
    assert_safe_and_resolving(grid, pose, plan)
    # Excluded cells are not chosen; nothing left: None.
    other = steered_plan(grid, pose, strengths, SteeringGains(), exclude={(2, 1)})
    assert other is not None and other.target.cell != (2, 1)
    done = np.full((3, 3), B.OPEN_VISITED, dtype=np.uint8)
    assert steered_plan(done, Pose(1, 1, N), strengths, SteeringGains()) is None


def test_bad_gains_are_refused() -> None:
    for bad in (0, -1, float("inf"), float("nan"), "2", True):
        with pytest.raises(ValueError, match="steering gain climb"):
            SteeringGains(climb=bad)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="steering"):
        DirectionPicker(steering="strong")  # type: ignore[arg-type]
