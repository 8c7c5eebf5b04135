"""The operator's waypoint in the controller: refused in plain words where the robot cannot
go, followed before the exploration target where it can, ended when reached."""

from __future__ import annotations

import numpy as np
import pytest

from robot_bridge.sim_robot import SimRobot
from robot_bridge.types import Heading, Pose
from server.deliberation.baselines.nearest_frontier import FrontierBrain
from server.deliberation.cells import CellBelief
from server.deliberation.controller import Controller
from server.deliberation.decisions import ActionDecision
from server.deliberation.targeting import NearestFrontierPicker
from server.deliberation.waypoints import WaypointError, plan_waypoint, waypoint_budget
from sim.scene_io import parse_scene
from sim.sensors.suite import Sensors
from sim.world import World

OPEN, WALL = CellBelief.OPEN_VISITED, CellBelief.NON_CLIMBABLE

ROOM = """\
# scene: room
# start: 1 1 E
#########
#.......#
#.......#
#.......#
#########
"""


def grid_of(rows: list[str]) -> np.ndarray:
    """``.`` open, ``#`` non-climbable, ``?`` unknown, ``d`` drop, ``v`` victim."""
    code = {
        ".": OPEN,
        "#": WALL,
        "?": CellBelief.UNKNOWN,
        "d": CellBelief.DROP,
        "v": CellBelief.VICTIM,
        "o": CellBelief.UNKNOWN_OBSTACLE,
    }
    return np.array([[code[c] for c in row] for row in rows], dtype=np.uint8)


GRID = grid_of(
    [
        "....#..",
        "....#.?",
        "..d.#..",
        "..v.o..",
    ]
)
AT = Pose(0, 0, Heading.E)


def test_a_known_open_cell_is_planned_to() -> None:
    plan = plan_waypoint(GRID, AT, (3, 2))
    assert plan.target.cell == (3, 2) and plan.end.x == 3 and plan.end.y == 2
    assert waypoint_budget(plan) == 2 * plan.cost + 10


@pytest.mark.parametrize(
    ("cell", "words"),
    [
        ((6, 1), "not mapped yet"),
        ((4, 3), "IR sensors touched"),
        ((4, 0), "cannot climb"),
        ((2, 2), "drop"),
        ((2, 3), "victim"),
        ((9, 0), "outside the map"),
        ((0, 0), "already in cell (0, 0)"),
        ((5, 0), "no known way leads to cell (5, 0)"),
    ],
)
def test_a_cell_the_robot_cannot_go_to_is_refused_in_plain_words(
    cell: tuple[int, int], words: str
) -> None:
    with pytest.raises(WaypointError, match=words.replace("(", r"\(").replace(")", r"\)")):
        plan_waypoint(GRID, AT, cell)


def test_no_waypoint_before_the_robot_has_a_position() -> None:
    with pytest.raises(WaypointError, match="position is not known"):
        plan_waypoint(GRID, None, (1, 1))
    with pytest.raises(WaypointError, match="is a cell"):
        plan_waypoint(GRID, AT, "here")  # type: ignore[arg-type]


def room_controller() -> tuple[Controller, SimRobot]:
    scene = parse_scene(ROOM, path="test")
    controller = Controller(
        scene.width,
        scene.height,
        cell_m=scene.cell_m,
        brain=FrontierBrain(),
        picker=NearestFrontierPicker(),
    )
    robot = SimRobot(World(scene, 0, seed=0), Sensors(scene, seed=0, noise=False))
    controller.observe(robot.sense(0.0))
    return controller, robot


def step(controller: Controller, robot: SimRobot, clock: float) -> ActionDecision:
    decision = controller.decide()
    assert isinstance(decision, ActionDecision), decision
    result = robot.execute(decision.action)
    controller.feedback(decision.action, result)
    controller.observe(robot.sense(clock))
    return decision


def test_the_controller_drives_to_the_waypoint_before_exploring_and_ends_it_there() -> None:
    controller, robot = room_controller()
    for clock in range(1, 6):  # look around a little: the room's west end gets known
        step(controller, robot, float(clock))
    exploration = controller.exploration
    open_cells = [
        (x, y)
        for y in range(controller.belief.height)
        for x in range(controller.belief.width)
        if controller.belief.grid[y, x] == CellBelief.OPEN_UNVISITED
    ]
    assert open_cells, "the robot saw no open cell to send it to"
    pose = controller.pose
    assert pose is not None
    # The known open cell farthest from the robot: not what nearest-frontier picks next.
    goal = max(open_cells, key=lambda c: abs(c[0] - pose.x) + abs(c[1] - pose.y))
    plan = plan_waypoint(controller.belief.grid, pose, goal)
    exploration.start_waypoint(plan)
    decision = step(controller, robot, 10.0)
    assert decision.action is plan.actions[0]
    assert "waypoint" in decision.reason
    for clock in range(11, 11 + waypoint_budget(plan)):
        if robot.world.pose.x == goal[0] and robot.world.pose.y == goal[1]:
            break
        step(controller, robot, float(clock))
    assert (robot.world.pose.x, robot.world.pose.y) == goal
    step(controller, robot, 99.0)  # the next decision sees it reached and explores again
    assert exploration.waypoint is None and exploration.waypoint_ended == "reached"


def test_a_waypoint_that_turns_out_unreachable_ends_and_exploration_goes_on() -> None:
    controller, robot = room_controller()
    exploration = controller.exploration
    exploration.start_waypoint(plan_waypoint(controller.belief.grid, controller.pose, (2, 1)))
    controller.belief.grid[1, 2] = WALL  # the robot learns it is rubble after all
    decision = controller.decide()
    assert isinstance(decision, ActionDecision)
    assert exploration.waypoint is None
    assert exploration.waypoint_ended is not None and "unreachable" in exploration.waypoint_ended
    controller.feedback(decision.action, robot.execute(decision.action))


def test_a_waypoint_is_given_up_after_its_budget_of_decisions() -> None:
    controller, robot = room_controller()
    exploration = controller.exploration
    exploration.start_waypoint(plan_waypoint(controller.belief.grid, controller.pose, (2, 1)))
    exploration.waypoint_moves_left = 0
    decision = controller.decide()
    assert isinstance(decision, ActionDecision)
    assert exploration.waypoint is None
    assert exploration.waypoint_ended is not None and "more moves" in exploration.waypoint_ended
    controller.feedback(decision.action, robot.execute(decision.action))
