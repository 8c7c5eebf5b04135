"""``maxq-paper``'s state is the paper's, read off hand-built belief maps; its tables are as
large as the formula says; its Navigate rewards are Table I's."""

from __future__ import annotations

import numpy as np
import pytest

from robot_bridge.types import Action, Heading, Pose
from server.deliberation.belief import BeliefMap
from server.deliberation.cells import CellBelief
from server.deliberation.exploration import ExplorationCoefficients, ExplorationWeights
from server.deliberation.maxq_paper import PaperTables
from server.deliberation.maxq_paper.reading import move_record, move_reward
from server.deliberation.maxq_paper.state import (
    NAVIGATE_SPACE,
    CellClass,
    Direction,
    exploration_direction,
    navigate_state,
    resolvable,
    victim_direction,
)
from server.deliberation.rewards import Rewards

B = CellBelief
N, V, X = CellClass.NEW, CellClass.VISITED, CellClass.BLOCKED


def belief_of(rows: list[str]) -> BeliefMap:
    """A belief map from letters: ``.`` open unvisited, ``o`` open visited, ``c`` climbable
    unvisited, ``#`` non-climbable, ``?`` unknown, ``u`` unknown obstacle, ``v`` victim."""
    code = {
        ".": B.OPEN_UNVISITED,
        "o": B.OPEN_VISITED,
        "c": B.CLIMBABLE_UNVISITED,
        "#": B.NON_CLIMBABLE,
        "?": B.UNKNOWN,
        "u": B.UNKNOWN_OBSTACLE,
        "v": B.VICTIM,
    }
    belief = BeliefMap(len(rows[0]), len(rows), cell_m=0.9)
    for y, row in enumerate(rows):
        for x, ch in enumerate(row):
            belief.grid[y, x] = code[ch]
            if ch == "o":
                belief.visits[y, x] = 1
    return belief


MAP = belief_of(
    [
        "?????",
        "?#c.?",
        "?uo#?",
        "?.vo?",
        "?????",
    ]
)
"""The robot stands at (2, 2) on an open visited cell."""


def test_the_eight_cells_are_read_clockwise_from_the_one_ahead_in_the_robots_frame():
    north = navigate_state(MAP, Pose(2, 2, Heading.N), Direction.AHEAD)
    # ahead (2,1) climbable unvisited, ahead-right (3,1) open unvisited, right (3,2) wall,
    # behind-right (3,3) visited, behind (2,3) victim, behind-left (1,3) open, left (1,2)
    # unknown obstacle, ahead-left (1,1) wall.
    assert north.cells == (N, N, X, V, X, N, X, X)
    assert north.climbable_ahead
    east = navigate_state(MAP, Pose(2, 2, Heading.E), Direction.LEFT)
    assert east.cells == (X, V, X, N, X, X, N, N)  # the same cells, turned a quarter
    assert not east.climbable_ahead


def test_the_diagonal_cells_count_only_as_blocked_or_not_and_the_index_is_row_major():
    state = navigate_state(MAP, Pose(2, 2, Heading.N), Direction.RIGHT)
    assert state.values() == (0, 0, 2, 0, 2, 0, 2, 1, 1, 1)
    sizes = NAVIGATE_SPACE.sizes
    assert sizes == (3, 2, 3, 2, 3, 2, 3, 2, 2, 4)
    expected = 0
    for value, size in zip(state.values(), sizes, strict=True):
        expected = expected * size + value
    assert state.index == expected
    other = navigate_state(MAP, Pose(2, 2, Heading.N), Direction.LEFT)
    assert other.index == state.index + 2  # only the direction differs


def test_beyond_the_map_is_blocked():
    corner = navigate_state(MAP, Pose(0, 0, Heading.N), Direction.AHEAD)
    assert corner.cells[0] is X and corner.cells[7] is X and corner.cells[6] is X


def test_sealed_cells_of_interest_are_not_resolvable_and_do_not_steer_d_e():
    belief = belief_of(
        [
            "#####..",
            "#???#..",
            "#???#..",
            "#####..",
            "oooo...",
        ]
    )
    mask = resolvable(belief.grid, 0, 4)
    assert not mask[1:3, 1:4].any()  # behind non-climbable walls all round
    assert mask[4, 4] and mask[0, 5]
    utility, left = exploration_direction(
        belief.grid,
        Pose(0, 4, Heading.N),
        weights=ExplorationWeights(),
        coefficients=ExplorationCoefficients(),
    )
    assert left
    assert utility.direction is Heading.E  # the open cells, not the sealed ones north


def test_nothing_resolvable_left_means_no_direction():
    belief = belief_of(["###", "#o#", "###"])
    utility, left = exploration_direction(
        belief.grid,
        Pose(1, 1, Heading.N),
        weights=ExplorationWeights(),
        coefficients=ExplorationCoefficients(),
    )
    assert not left and utility.direction is None


@pytest.mark.parametrize(
    ("pose", "cell", "expected"),
    [
        (Pose(2, 2, Heading.N), (2, 0), Direction.AHEAD),
        (Pose(2, 2, Heading.N), (4, 1), Direction.RIGHT),
        (Pose(2, 2, Heading.E), (2, 4), Direction.RIGHT),
        (Pose(2, 2, Heading.E), (0, 2), Direction.BEHIND),
        (Pose(2, 2, Heading.N), (3, 1), Direction.AHEAD),  # a tie: the heading's axis
        (Pose(2, 2, Heading.E), (3, 1), Direction.AHEAD),
        (Pose(2, 2, Heading.S), (1, 2), Direction.RIGHT),
    ],
)
def test_the_victims_relative_location(pose: Pose, cell: tuple[int, int], expected: Direction):
    assert victim_direction(pose, cell) is expected


def test_the_tables_hold_what_the_formula_says():
    nav = 3**4 * 2**4 * 2 * 4
    assert NAVIGATE_SPACE.size == nav == 10_368
    root, nur, vi = 4, 4, 6
    leaves = 4 * nav + vi + nur + root + nur + vi + 1  # moves, Tag, Exit, the four HC nodes
    completions = root * 3 + nur * 3 + vi * 3 + nav * 5
    tables = PaperTables()
    assert tables.stored_values == leaves + completions == 93_379
    assert sum(a.size for a in tables.arrays().values()) == 93_379


def test_a_policy_table_of_the_wrong_shape_is_refused_by_name():
    arrays = PaperTables().arrays()
    arrays["V.forward"] = np.zeros(3)
    with pytest.raises(ValueError, match=r"src: table 'V.forward' has shape \(3,\)"):
        PaperTables().load_arrays(arrays, source="src")


def _reward(
    belief: BeliefMap, action: Action, before: Pose, after: Pose, desired: Heading
) -> float:
    move = move_record(action, belief, before, desired, novel=True)
    return move_reward(Rewards(), move, belief, after)


def test_table_i_rewards_for_navigate():
    belief = belief_of(["..o", ".o#", "..."])
    start = Pose(1, 1, Heading.W)
    # into an unvisited cell in D_E: +15; elsewhere: 0 (Table I names no reward)
    assert _reward(belief, Action.FORWARD, start, Pose(0, 1, Heading.W), Heading.W) == 15
    assert _reward(belief, Action.FORWARD, start, Pose(0, 1, Heading.W), Heading.N) == 0
    # backward into the wall east: a collision, −20 (the map now shows it blocked)
    assert _reward(belief, Action.BACKWARD, start, start, Heading.E) == -20
    # into a visited cell: −1
    north = Pose(1, 1, Heading.N)
    belief.grid[0, 1] = B.OPEN_VISITED
    belief.visits[0, 1] = 1
    assert _reward(belief, Action.FORWARD, north, Pose(1, 0, Heading.N), Heading.E) == -1
    # ... but nothing when it goes the way D_E points (ours)
    assert _reward(belief, Action.FORWARD, north, Pose(1, 0, Heading.N), Heading.N) == 0
    # a slip: it stayed put on passable ground — 0
    assert _reward(belief, Action.FORWARD, north, north, Heading.N) == 0
    # facing the wall east, a turn to a free cell avoids it: +10; any other turn −1
    east = Pose(1, 1, Heading.E)
    assert _reward(belief, Action.ROTATE_LEFT, east, north, Heading.N) == 10
    assert _reward(belief, Action.ROTATE_RIGHT, north, east, Heading.N) == -1
