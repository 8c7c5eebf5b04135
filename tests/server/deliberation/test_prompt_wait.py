"""What the robot does while a prompt waits (``ControllerConfig.prompt_wait``) and when it asks
for a direction (``ask_direction_on_tie``), on the shipped scenes with the shipped policy.

``wait`` is the paper's hand-over: nothing is decided until the answer. ``park`` sets a
victim (or direction) prompt aside: the robot goes on exploring and applies the answer when
it comes; a take-over still waits (the robot is stuck). A toss-up between the two best
regions is handed to the operator as a direction prompt, once per toss-up.
"""

from __future__ import annotations

import dataclasses

import pytest

import sim
from robot_bridge.sim_robot import SimRobot
from robot_bridge.types import Heading, MoveResult
from server.deliberation.cells import CellBelief
from server.deliberation.config import ControllerConfig
from server.deliberation.controller import Controller
from server.deliberation.decisions import (
    ActionDecision,
    Mode,
    Prompt,
    PromptKind,
    PromptResponse,
)
from server.deliberation.errors import ConfigError
from server.deliberation.targeting import DirectionPicker, ExplorationState
from server.lab.operators import OracleOperator
from server.policy_files import shipped_policy

_POLICY = shipped_policy()


class Run:
    """The shipped policy in semi_auto on a shipped scene, stepped by hand."""

    def __init__(self, scene_name: str, **config: object) -> None:
        self.scene = sim.resolve_scene(scene_name)
        self.controller = Controller(
            self.scene.width,
            self.scene.height,
            cell_m=self.scene.cell_m,
            brain=_POLICY.brain("maxq", seed=0),
            mode=Mode.SEMI_AUTO,
            config=ControllerConfig(**config),  # type: ignore[arg-type]
        )
        self.robot = SimRobot.in_scene(self.scene, 0, seed=0, sensor_seed=0)
        self.operator = OracleOperator(self.scene)
        self.clock = 0.0
        self.controller.observe(self.robot.sense(self.clock))

    def step(self) -> object:
        """One decision, carried out (a move) or returned as it is (a prompt, ``None``);
        a take-over is driven by the simulated operator until it is over."""
        c = self.controller
        self.clock += 1.0
        while c.operator_driving:
            assert c.pose is not None
            action = self.operator.drive(c.belief, c.pose, c.goal())
            c.learn_from_operator(action, self.robot.execute(action))
            c.observe(self.robot.sense(self.clock))
        decision = c.decide()
        if isinstance(decision, ActionDecision):
            result = self.robot.execute(decision.action)
            c.feedback(decision.action, result)
            if result is not MoveResult.FELL:
                c.observe(self.robot.sense(self.clock))
        return decision

    def answer(self, prompt: Prompt) -> PromptResponse:
        """The simulated operator's answer (from the scene's truth), given."""
        c = self.controller
        assert c.pose is not None
        response = self.operator.answer(prompt, c.belief, c.pose)
        c.answer(prompt.id, response)
        return response

    def until_prompt(self, kind: PromptKind, *, steps: int, answer_others: bool = True) -> Prompt:
        """Step until a prompt of ``kind`` opens (others answered at once); fail after
        ``steps`` robot steps."""
        while self.robot.steps < steps:
            decision = self.step()
            if decision is None and self.controller.pending_prompt is not None:
                decision = self.controller.pending_prompt
            if isinstance(decision, Prompt):
                if decision.kind is kind:
                    return decision
                if answer_others:
                    self.answer(decision)
            assert not self.controller.done, "the run ended before the prompt came"
        raise AssertionError(f"no {kind.value} prompt within {steps} robot steps")


@pytest.mark.parametrize("scene_name", ["A", "B"])
def test_a_direction_prompt_opens_in_semi_auto_on_a_shipped_scene_within_40_steps(
    scene_name: str,
) -> None:
    run = Run(scene_name, ask_direction_on_tie=True)
    prompt = run.until_prompt(PromptKind.DIRECTION, steps=40)
    assert prompt.options == (
        PromptResponse.N,
        PromptResponse.E,
        PromptResponse.S,
        PromptResponse.W,
    )
    assert "region utilities" in prompt.reason
    # The two best regions were a toss-up: that is why the robot asked.
    utility = run.controller.utility
    assert utility is not None
    best, second = sorted(utility.utilities.values(), reverse=True)[:2]
    assert second >= best * (1 - DirectionPicker().ambiguity)
    # The robot waits for the answer (prompt_wait "wait"), then follows it.
    assert run.step() is None and run.controller.pending_prompt is prompt
    run.controller.answer(prompt.id, PromptResponse.N)
    assert run.controller.exploration.operator_direction is Heading.N


def test_a_toss_up_is_asked_once_until_the_robot_entered_a_new_cell() -> None:
    run = Run("A", ask_direction_on_tie=True)
    asked: list[tuple[int, int]] = []
    while run.robot.steps < 300:
        decision = run.step()
        if decision is None and run.controller.pending_prompt is not None:
            decision = run.controller.pending_prompt
        if isinstance(decision, Prompt):
            if decision.kind is PromptKind.DIRECTION:
                asked.append(int(run.controller.belief.visited.sum()))
            run.answer(decision)
    assert len(asked) >= 2
    assert len(set(asked)) == len(asked), f"asked twice with nothing new visited: {asked}"


def test_without_the_rule_the_direction_is_left_to_the_brain() -> None:
    run = Run("A", ask_direction_on_tie=False)
    with pytest.raises(AssertionError, match="no direction prompt within 40"):
        run.until_prompt(PromptKind.DIRECTION, steps=40)


def test_an_operators_north_is_followed() -> None:
    run = Run("A")
    state: ExplorationState = run.controller.exploration
    state.operator_direction, state.target = Heading.N, None
    run.step()
    pose, target = run.robot.pose, run.controller.target
    assert target is not None and target[1] < pose.y, (pose, target)


def test_wait_stands_until_the_victim_prompt_is_answered() -> None:
    run = Run("A", prompt_wait="wait")
    prompt = run.until_prompt(PromptKind.VICTIM, steps=700)
    assert not prompt.parked
    steps = run.robot.steps
    for _ in range(5):
        assert run.step() is None
    assert run.robot.steps == steps and run.controller.pending_prompt is prompt
    run.controller.answer(prompt.id, PromptResponse.TAG)
    assert isinstance(run.step(), ActionDecision | Prompt)


def test_park_goes_on_exploring_and_applies_the_answer_when_it_comes() -> None:
    run = Run("A", prompt_wait="park")
    prompt = run.until_prompt(PromptKind.VICTIM, steps=700)
    assert prompt.parked and prompt.cell is not None
    steps = run.robot.steps
    moved = 0
    for _ in range(20):
        decision = run.step()
        if isinstance(decision, Prompt) and decision.kind is PromptKind.TAKEOVER:
            run.answer(decision)
        moved += isinstance(decision, ActionDecision)
    assert moved >= 10 and run.robot.steps > steps, "the robot stood still for a parked prompt"
    assert prompt in run.controller.open_prompts
    cand = run.controller.victims.candidate
    assert cand is None or cand.cell != prompt.cell, "the parked cell came back as a candidate"
    run.controller.answer(prompt.id, PromptResponse.TAG)
    assert prompt.cell in [t.cell for t in run.controller.tagged]
    x, y = prompt.cell
    assert run.controller.belief.grid[y, x] == CellBelief.VICTIM
    assert prompt not in run.controller.open_prompts


def test_park_still_waits_for_a_takeover() -> None:
    run = Run("A", prompt_wait="park")
    prompt = run.until_prompt(PromptKind.TAKEOVER, steps=300)
    assert not prompt.parked
    assert run.step() is None and run.controller.pending_prompt is prompt


def test_a_parked_prompt_may_wait_beside_one_the_robot_waits_for() -> None:
    run = Run("A", prompt_wait="park", ask_direction_on_tie=True)
    parked = run.until_prompt(PromptKind.DIRECTION, steps=40)
    assert parked.parked
    takeover = run.until_prompt(PromptKind.TAKEOVER, steps=300, answer_others=False)
    assert run.controller.open_prompts[0] is parked
    assert takeover in run.controller.open_prompts
    # Answering the parked one does not free the robot from the one it waits for.
    run.controller.answer(parked.id, PromptResponse.E)
    assert run.step() is None and run.controller.pending_prompt is takeover


def test_a_bad_prompt_wait_is_refused_naming_the_field() -> None:
    with pytest.raises(ConfigError, match="prompt_wait = 'later'"):
        ControllerConfig(prompt_wait="later")  # type: ignore[arg-type]
    assert dataclasses.replace(ControllerConfig(), prompt_wait="park").prompt_wait == "park"
