"""The way ahead (depth profile and front IR) and the rule for driving into a known
obstacle (``--into-obstacle confirm|refuse|allow``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_bridge.types import Action, Heading, Pose
from server.control import Client, Role
from server.deliberation.ahead import AheadLevel, look_ahead
from server.deliberation.cells import CellBelief
from server.errors import CommandError
from server.runtime.obstacles import ForwardGuard, IntoObstacle

INF = math.inf


def grid(ahead: CellBelief) -> np.ndarray:
    cells = np.full((3, 3), CellBelief.OPEN_VISITED, dtype=np.uint8)
    cells[1, 2] = ahead  # east of the robot at (1, 1)
    return cells


EAST = Pose(1, 1, Heading.E)
FAR = np.array([INF] * 5)


@pytest.mark.parametrize(
    ("ahead", "words"),
    [
        (CellBelief.NON_CLIMBABLE, "cannot climb"),
        (CellBelief.DROP, "drop"),
        (CellBelief.VICTIM, "victim"),
    ],
)
def test_a_known_obstacle_ahead_is_blocked(ahead: CellBelief, words: str) -> None:
    check = look_ahead(grid(ahead), EAST, FAR)
    assert check.level is AheadLevel.BLOCKED and check.blocked
    assert words in check.reason and check.cell == (2, 1)


def test_the_edge_of_the_map_is_blocked() -> None:
    check = look_ahead(grid(CellBelief.OPEN_VISITED), Pose(2, 1, Heading.E), FAR)
    assert check.blocked and "edge of the map" in check.reason


def test_near_ir_before_the_cell_is_classified_is_a_caution_with_millimetres() -> None:
    ir = np.array([293.0, INF, INF, INF, 302.0])
    check = look_ahead(grid(CellBelief.UNKNOWN_OBSTACLE), EAST, ir)
    assert check.level is AheadLevel.CAUTION
    assert "293 mm" in check.reason and "front-left" in check.reason
    # Far readings, or an open cell ahead (climbable rubble returns IR too): clear.
    assert look_ahead(grid(CellBelief.UNKNOWN), EAST, FAR).level is AheadLevel.CLEAR
    assert look_ahead(grid(CellBelief.CLIMBABLE_UNVISITED), EAST, ir).level is AheadLevel.CLEAR


def test_no_pose_is_clear() -> None:
    assert look_ahead(grid(CellBelief.NON_CLIMBABLE), None, FAR).level is AheadLevel.CLEAR


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


BLOCKED = look_ahead(grid(CellBelief.NON_CLIMBABLE), EAST, FAR)
CLEAR = look_ahead(grid(CellBelief.OPEN_UNVISITED), EAST, FAR)


def operator() -> Client:
    return Client(name="op", role=Role.OPERATOR)


def test_refuse_says_why_and_never_holds_anything_but_forward() -> None:
    guard = ForwardGuard(IntoObstacle.REFUSE, 3.0, Clock())
    who = operator()
    with pytest.raises(CommandError, match=r"cannot climb.*would collide") as refused:
        guard.check(who, Action.FORWARD, BLOCKED, EAST)
    assert refused.value.code == "obstacle_ahead"
    with pytest.raises(CommandError):
        guard.check(who, Action.FORWARD, BLOCKED, EAST)  # every time
    for action in (Action.STOP, Action.BACKWARD, Action.ROTATE_LEFT, Action.ROTATE_RIGHT):
        guard.check(who, action, BLOCKED, EAST)
    guard.check(who, Action.FORWARD, CLEAR, EAST)


def test_confirm_takes_a_second_press_from_the_same_operator_and_pose_in_time() -> None:
    clock = Clock()
    guard = ForwardGuard(IntoObstacle.CONFIRM, 3.0, clock)
    who, other = operator(), operator()
    with pytest.raises(CommandError, match="again within 3 s") as asked:
        guard.check(who, Action.FORWARD, BLOCKED, EAST)
    assert asked.value.code == "confirm_obstacle"
    clock.now += 2.5
    guard.check(who, Action.FORWARD, BLOCKED, EAST)  # confirmed: it goes
    assert guard.confirmed == 1
    # The confirmation is used up; a late second press, another client or another pose asks
    # again.
    with pytest.raises(CommandError):
        guard.check(who, Action.FORWARD, BLOCKED, EAST)
    clock.now += 3.5
    with pytest.raises(CommandError):
        guard.check(who, Action.FORWARD, BLOCKED, EAST)
    with pytest.raises(CommandError):
        guard.check(other, Action.FORWARD, BLOCKED, EAST)
    with pytest.raises(CommandError):
        guard.check(other, Action.FORWARD, BLOCKED, Pose(1, 1, Heading.N))
    assert guard.confirmed == 1


def test_allow_drives() -> None:
    ForwardGuard(IntoObstacle.ALLOW, 3.0, Clock()).check(operator(), Action.FORWARD, BLOCKED, EAST)
