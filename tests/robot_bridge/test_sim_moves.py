"""The one mapping between the robot's actions and results and the simulator's moves and
outcomes (``robot_bridge.sim_moves``), which the driver, the emulator and the lab share."""

from __future__ import annotations

import sim
from robot_bridge.sim_moves import MOVE_OF, RESULT_OF, step
from robot_bridge.types import Action, MoveResult
from sim.world import Outcome
from tests.robot_bridge.conftest import COURSE


def test_every_move_and_every_outcome_is_mapped_to_its_namesake() -> None:
    assert set(MOVE_OF) == set(Action) - {Action.STOP}
    assert all(move.name == action.name for action, move in MOVE_OF.items())
    assert set(RESULT_OF) == set(Outcome)
    assert all(result.name == outcome.name for outcome, result in RESULT_OF.items())


def test_step_moves_the_world_and_answers_in_the_robots_language() -> None:
    world = sim.World(sim.parse_scene(COURSE), 0, seed=1, stuck_probability=1.0)
    heading = world.pose.heading
    assert step(world, Action.ROTATE_LEFT) is MoveResult.DONE
    assert world.pose.heading is not heading
