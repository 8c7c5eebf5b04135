"""The controller on the simulator: exploration, victims, prompts, modes, take-overs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robot_bridge.sim_robot import SimRobot
from robot_bridge.types import Action, MoveResult
from server.deliberation.baselines.nearest_frontier import FrontierBrain
from server.deliberation.config import ControllerConfig
from server.deliberation.controller import Controller
from server.deliberation.decisions import (
    ActionDecision,
    ExitScene,
    Mode,
    Prompt,
    PromptKind,
    PromptResponse,
)
from server.deliberation.errors import (
    ConfigError,
    InvalidAnswerError,
    PhaseError,
    PromptClosedError,
    UnknownPromptError,
)
from server.deliberation.exploration import ExplorationWeights
from server.deliberation.phase import Phase
from server.deliberation.rewards import NavigateOutcome, Rewards
from server.deliberation.targeting import DirectionPicker, NearestFrontierPicker, TargetPicker
from server.deliberation.tracker import Candidate, VictimTracker
from server.deliberation.training_rules import TrainingRules
from server.deliberation.victims import estimate_victim
from server.lab.episode import run_episode
from server.lab.operators import SceneJudge
from sim.geometry import Heading, Pose
from sim.scene import Scene
from sim.scene_io import load_scene, parse_scene
from sim.sensors.suite import Sensors
from sim.world import World


def frontier_controller(
    scene: Scene, picker: TargetPicker | None = None, mode: Mode = Mode.SEMI_AUTO
) -> Controller:
    """The nearest-frontier brain, judged by the scene (its rewards only)."""
    return Controller(
        scene.width,
        scene.height,
        cell_m=scene.cell_m,
        brain=FrontierBrain(),
        mode=mode,
        picker=picker or NearestFrontierPicker(),
        rules=TrainingRules(SceneJudge(scene)),
    )


@pytest.mark.parametrize("picker", [NearestFrontierPicker(), DirectionPicker()])
def test_scene_a_fully_explored_every_victim_no_false_tags(
    shipped_scenes: Path, picker: TargetPicker
) -> None:
    scene = load_scene(shipped_scenes / "A.txt")
    controller = frontier_controller(scene, picker)
    result = run_episode(scene, 0, controller, seed=0)
    assert result.exited and result.fully_explored
    assert result.collision_total == 0
    assert result.victims_found == result.victims_total == 8
    assert result.false_tags == 0
    assert result.steps < 900


def test_buried_victims_are_asked_about_and_confirmed(shipped_scenes: Path) -> None:
    scene = load_scene(shipped_scenes / "A.txt")
    controller = frontier_controller(scene)
    asked: list[tuple[int, int]] = []
    controller.on_event = lambda kind, d: asked.append(d["id"]) if kind == "prompt" else None
    result = run_episode(scene, 0, controller, seed=0)
    by_operator = [t.cell for t in controller.tagged if t.by_operator]
    assert by_operator, "the buried victims go to the operator"
    assert all(scene.kind(*c).name == "BURIED_VICTIM" for c in by_operator)
    assert result.hc_requests == len(asked) > 0


def test_autonomous_mode_never_prompts(shipped_scenes: Path) -> None:
    scene = load_scene(shipped_scenes / "B.txt")
    controller = frontier_controller(scene, mode=Mode.AUTONOMOUS)
    result = run_episode(scene, 1, controller, seed=3)
    assert result.hc_requests == 0
    assert result.fully_explored and result.collision_total == 0


def small_scene(text: str) -> Scene:
    return parse_scene(text, path="test")


CORRIDOR = """\
# scene: corridor
# start: 1 1 E
########
#......#
########
"""


def start(controller: Controller, scene: Scene) -> tuple[World, Sensors]:
    world = World(scene, 0, seed=0)
    sensors = Sensors(scene, seed=0, noise=True)
    controller.observe(SimRobot(world, sensors).sense(0.0))
    return world, sensors


def test_teleop_mode_decides_nothing_but_maps() -> None:
    scene = small_scene(CORRIDOR)
    controller = frontier_controller(scene, mode=Mode.TELEOP)
    world, sensors = start(controller, scene)
    assert controller.decide() is None
    controller.learn_from_operator(Action.FORWARD, MoveResult.DONE)
    world.step(1)
    controller.observe(SimRobot(world, sensors).sense(1.0))
    assert controller.belief.visits[1, 2] == 1
    assert controller.operator_moves == 1


def test_feedback_must_match_the_decision() -> None:
    scene = small_scene(CORRIDOR)
    controller = frontier_controller(scene)
    start(controller, scene)
    decision = controller.decide()
    assert isinstance(decision, ActionDecision) and decision.action is Action.FORWARD
    assert controller.phase is Phase.MOVING
    with pytest.raises(PhaseError, match="decided"):
        controller.feedback(Action.BACKWARD, MoveResult.DONE)
    assert controller.decide() is None  # still waiting for that move's result
    controller.feedback(Action.FORWARD, MoveResult.DONE)
    assert controller.phase is Phase.READY
    with pytest.raises(PhaseError, match=r"without a move decided.*ready"):
        controller.feedback(Action.FORWARD, MoveResult.DONE)


def test_corridor_run_exits_when_nothing_is_left() -> None:
    scene = small_scene(CORRIDOR)
    controller = frontier_controller(scene)
    result = run_episode(scene, 0, controller, seed=0)
    assert result.exited and result.fully_explored and result.steps <= 40


STUCK = """\
# scene: rubble
# start: 1 1 E
#######
#.ccc.#
#######
"""


def test_stuck_robot_asks_for_takeover_and_gets_control_back() -> None:
    scene = small_scene(STUCK)
    controller = frontier_controller(scene)
    world, sensors = start(controller, scene)
    prompt = None
    for _ in range(10):
        decision = controller.decide()
        if isinstance(decision, Prompt):
            prompt = decision
            break
        assert isinstance(decision, ActionDecision)
        # The rubble never lets go: every move forward slips.
        result = MoveResult.STUCK if decision.action is Action.FORWARD else MoveResult.DONE
        controller.feedback(decision.action, result)
        controller.observe(SimRobot(world, sensors).sense(1.0))
    assert prompt is not None and prompt.kind is PromptKind.TAKEOVER
    assert "stuck" in prompt.reason
    controller.answer(prompt.id, PromptResponse.TAKE_CONTROL)
    assert controller.operator_driving and controller.decide() is None
    controller.learn_from_operator(Action.FORWARD, MoveResult.STUCK)
    assert controller.operator_driving
    controller.learn_from_operator(Action.FORWARD, MoveResult.DONE)
    assert not controller.operator_driving


def asking(scene: Scene, mode: Mode = Mode.SEMI_AUTO) -> tuple[Controller, Prompt]:
    """A controller on ``scene`` whose every forward move slips, until it asks for help."""
    controller = frontier_controller(scene, mode=mode)
    start(controller, scene)
    for _ in range(20):
        decision = controller.decide()
        if isinstance(decision, Prompt):
            return controller, decision
        assert isinstance(decision, ActionDecision)
        controller.feedback(decision.action, MoveResult.STUCK)
    raise AssertionError("the robot never asked")


def test_prompt_answers_are_checked_and_accepted_once() -> None:
    controller, prompt = asking(small_scene(STUCK))
    assert controller.phase is Phase.ASKING and controller.pending_prompt is prompt
    with pytest.raises(UnknownPromptError, match=rf"no prompt {prompt.id + 1}: prompt 1 is open"):
        controller.answer(prompt.id + 1, PromptResponse.TAKE_CONTROL)
    with pytest.raises(InvalidAnswerError, match="does not take 'N'; it takes one of: take_cont"):
        controller.answer(prompt.id, PromptResponse.N)
    with pytest.raises(InvalidAnswerError, match="'maybe' is no answer"):
        controller.answer(prompt.id, "maybe")
    assert controller.pending_prompt is prompt  # a refused answer changes nothing
    controller.answer(prompt.id, "reject")
    assert controller.phase is Phase.READY and controller.pending_prompt is None
    with pytest.raises(PromptClosedError, match=r"already closed.*answered once"):
        controller.answer(prompt.id, PromptResponse.REJECT)
    with pytest.raises(UnknownPromptError, match="no prompt 7: no prompt is open"):
        controller.answer(7, PromptResponse.REJECT)


def test_the_answer_errors_carry_the_consoles_codes() -> None:
    """The runtime replies with the error's code as it is."""
    assert UnknownPromptError.code == "unknown_prompt"
    assert PromptClosedError.code == "prompt_closed"
    assert InvalidAnswerError.code == "bad_answer"
    for error in (UnknownPromptError, PromptClosedError, InvalidAnswerError):
        assert issubclass(error, ValueError)  # what the runtime caught before


def test_a_withdrawn_prompt_is_closed() -> None:
    controller, prompt = asking(small_scene(STUCK))
    controller.set_mode(Mode.AUTONOMOUS)
    assert controller.pending_prompt is None and controller.phase is Phase.READY
    with pytest.raises(PromptClosedError, match=f"prompt {prompt.id} is already closed"):
        controller.answer(prompt.id, PromptResponse.TAKE_CONTROL)


def test_an_answer_to_a_victim_prompt_must_be_tag_or_reject() -> None:
    scene = small_scene(STUCK)
    controller = frontier_controller(scene)
    start(controller, scene)
    # A possible victim ahead, seen from next to it, in the uncertain band.
    controller.victims.tracker.candidates[(2, 1)] = Candidate((2, 1), 0.5, adjacent_p=0.5)
    decision = controller.decide()
    assert isinstance(decision, Prompt) and decision.kind is PromptKind.VICTIM
    with pytest.raises(InvalidAnswerError, match=r"\(victim\) does not take 'take_control'"):
        controller.answer(decision.id, PromptResponse.TAKE_CONTROL)
    controller.answer(decision.id, PromptResponse.TAG)
    assert [t.cell for t in controller.tagged] == [(2, 1)]


def test_a_takeover_hands_the_robot_to_the_operator_until_a_move_succeeds() -> None:
    controller, prompt = asking(small_scene(STUCK))
    controller.answer(prompt.id, PromptResponse.TAKE_CONTROL)
    assert controller.phase is Phase.OPERATOR_DRIVING and controller.operator_driving
    controller.set_mode(Mode.AUTONOMOUS)  # no operator to drive: the robot goes on alone
    assert controller.phase is Phase.READY and not controller.operator_driving


def test_a_fall_while_the_operator_drives_leaves_the_robot_to_them() -> None:
    controller, prompt = asking(small_scene(STUCK))
    controller.answer(prompt.id, PromptResponse.TAKE_CONTROL)
    controller.learn_from_operator(Action.FORWARD, MoveResult.FELL)
    assert controller.done and controller.phase is Phase.DONE
    assert controller.operator_driving and controller.decide() is None
    controller.learn_from_operator(Action.FORWARD, MoveResult.DONE)
    assert not controller.operator_driving


def test_the_run_is_over_after_end() -> None:
    controller, prompt = asking(small_scene(STUCK))
    controller.end()
    assert controller.done and controller.decide() is None
    with pytest.raises(PhaseError, match="the run is over"):
        controller.answer(prompt.id, PromptResponse.REJECT)
    controller.end()  # once is enough: nothing more happens


def test_bad_settings_are_refused() -> None:
    with pytest.raises(ConfigError, match=r"Controller.mode = 'semi_auto': must be a Mode"):
        Controller(8, 8, cell_m=0.9, mode="semi_auto")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"Controller.config = .*must be a ControllerConfig"):
        Controller(8, 8, cell_m=0.9, config={"stuck_after": 3})  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="weights"):
        Controller(8, 8, cell_m=0.9).set_weights((1, 1, 1))  # type: ignore[arg-type]


def test_the_settings_default_to_the_consoles() -> None:
    controller = Controller(8, 8, cell_m=0.9)
    assert controller.config == ControllerConfig()
    assert controller.picker == DirectionPicker() and controller.rules is None
    assert controller.weights == ExplorationWeights()
    assert controller.mode is Mode.SEMI_AUTO and controller.phase is Phase.READY


def test_no_loop_of_moves_pays() -> None:
    """Only new cells and first avoidances earn: any loop back to a known state costs."""
    r = Rewards()
    away = NavigateOutcome(Action.ROTATE_LEFT, MoveResult.DONE, False, False, False)
    back = NavigateOutcome(Action.ROTATE_RIGHT, MoveResult.DONE, True, True, False, novel=False)
    assert r.navigate(away) + r.navigate(back) < 0
    revisit = NavigateOutcome(Action.FORWARD, MoveResult.DONE, True, False, False)
    assert r.navigate(revisit) < 0
    new = NavigateOutcome(Action.FORWARD, MoveResult.DONE, True, False, True)
    assert r.navigate(new) == 20.0
    first_avoid = NavigateOutcome(Action.ROTATE_LEFT, MoveResult.DONE, True, True, False)
    assert r.navigate(first_avoid) == 10.0
    hit = NavigateOutcome(Action.FORWARD, MoveResult.COLLIDED, True, True, False)
    assert r.navigate(hit) == -20.0
    with pytest.raises(ValueError, match="collision"):
        Rewards(collision=float("nan"))


VICTIMS = """\
# scene: victims
# start: 1 2 N
#######
#.V.V.#
#.....#
#######
"""


def test_heat_range_places_the_candidate_at_the_right_distance() -> None:
    scene = small_scene(VICTIMS)
    sensors = Sensors(scene, seed=0, noise=True)
    tracker = VictimTracker(cell_m=scene.cell_m)
    near = sensors.read(Pose(2, 2, Heading.N)).thermal_k
    far = sensors.read(Pose(4, 3, Heading.N)).thermal_k if scene.height > 3 else near
    heat = estimate_victim(near)
    assert heat.human
    assert tracker.range_cells(near, heat) == 1.0
    del far


def test_every_victim_tagged_once_at_its_cell() -> None:
    scene = small_scene(VICTIMS)
    controller = frontier_controller(scene)
    result = run_episode(scene, 0, controller, seed=0)
    cells = [t.cell for t in controller.tagged]
    assert sorted(cells) == sorted(scene.victims)
    assert len(cells) == len(set(cells))
    assert result.false_tags == 0


def test_exit_decision_ends_the_run() -> None:
    scene = small_scene(CORRIDOR)
    controller = frontier_controller(scene)
    world, sensors = start(controller, scene)
    moves = {Action.FORWARD: 1, Action.BACKWARD: 2, Action.ROTATE_LEFT: 3, Action.ROTATE_RIGHT: 4}
    for _ in range(60):
        decision = controller.decide()
        if isinstance(decision, ExitScene):
            break
        assert isinstance(decision, ActionDecision)
        outcome = world.step(moves[decision.action])
        controller.feedback(decision.action, MoveResult(outcome.outcome.value))
        controller.observe(SimRobot(world, sensors).sense(1.0))
    assert controller.done and controller.decide() is None
    assert np.all(controller.belief.visits[1, 1:7] > 0)


POCKET = """\
# scene: pocket
# start: 1 1 E
#####
#..##
##.##
#####
"""


def test_the_simulated_operator_gets_moving_once_its_goal_is_faced() -> None:
    """Facing a rubble goal with rubble behind, the operator must turn to open floor and go
    (it used to turn back and forth between facing the goal and the next heading)."""
    from server.lab.operators import OracleOperator

    scene = small_scene(POCKET)
    controller = frontier_controller(scene)
    start(controller, scene)
    operator = OracleOperator(scene)
    pose = Pose(1, 1, Heading.N)  # rubble ahead (the goal) and behind; open floor east
    actions = []
    for _ in range(4):
        action = operator.drive(controller.belief, pose, (1, 0))
        actions.append(action)
        if action in (Action.FORWARD, Action.BACKWARD):
            break
        pose = pose.turned(
            pose.heading.right() if action is Action.ROTATE_RIGHT else pose.heading.left()
        )
    assert actions[-1] in (Action.FORWARD, Action.BACKWARD), actions
