"""Simulated participants: an operator that sees only what the console shows
(docs/studies.md, "Simulated participants").

``SimulatedOperator`` is a client of the console. It is fed the console's messages
(``see``), builds its own ``ConsoleView`` of them and, asked ``next_action``, says what it
does next and how long that takes it. It is never given the scene: victim prompts are
judged from the thermal crop (or ``p``) the prompt shows, direction prompts and driving from
its own map of the cells it has seen, tags in teleoperation from the thermal view. Each
judgement can be wrong (``OperatorModel.answer_error``), each teleop step can be the wrong
command (``drive_error``), and every action takes a reaction time.

Decision code only: no I/O, no clock. ``server.study.simulate_trial`` carries the actions
out on the runtime, waiting each ``after_s`` on the runtime's clock first.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from robot_bridge.types import Action
from server.deliberation.decisions import PromptResponse
from server.deliberation.operator_model import (
    OperatorModel,
    answer_direction,
    answer_takeover,
    answer_victim,
    reaction_time,
    wrong,
)
from server.study.operators_drive import Driver
from server.study.operators_view import ConsoleView

__all__ = [
    "Answer",
    "Drive",
    "Finish",
    "OperatorAction",
    "OperatorModel",
    "SimulatedOperator",
    "TagAhead",
]


@dataclass(frozen=True, slots=True)
class Answer:
    """Answer prompt ``prompt_id`` with ``response``, ``after_s`` from now."""

    prompt_id: int
    response: PromptResponse
    after_s: float


@dataclass(frozen=True, slots=True)
class Drive:
    """Send teleop ``action`` with ``command_id``, ``after_s`` from now."""

    action: Action
    command_id: int
    after_s: float


@dataclass(frozen=True, slots=True)
class TagAhead:
    """Tag the cell the robot faces (teleop), ``after_s`` from now."""

    after_s: float


@dataclass(frozen=True, slots=True)
class Finish:
    """The operator is done with the trial (the experimenter ends it)."""

    reason: str


OperatorAction = Answer | Drive | TagAhead | Finish


class SimulatedOperator:
    """One simulated participant in one trial (module docstring); ``seed`` makes every
    draw (times, errors, readings) of this operator, in the order it decides."""

    def __init__(self, model: OperatorModel | None = None, *, seed: int) -> None:
        self.model = model or OperatorModel()
        self.view = ConsoleView(view_cells=self.model.view_cells)
        self.rng = np.random.default_rng(seed)
        self.driver = Driver(self.view, self.model, self.rng)
        self.answered: set[int] = set()
        self.judged: set[tuple[int, int]] = set()
        self._waiting_for: int | None = None
        """The command id of our step the console has not yet reported."""
        self._next_command = 1
        self.decisions: list[OperatorAction] = []
        """Everything this operator decided, in order (what the tests compare)."""

    # -- the console's side -----------------------------------------------------------------
    def see(self, message: Mapping[str, Any]) -> None:
        """Take in one console message."""
        self.view.see(message)
        view = self.view
        if self._waiting_for is not None:
            move = view.last_move
            if (move is not None and move.command_id == self._waiting_for) or (
                self._waiting_for in view.dropped
            ):
                if move is not None and move.command_id == self._waiting_for:
                    self.driver.moved(move.action, move.result, move.start)
                self._waiting_for = None

    def refused(self, action: OperatorAction) -> None:
        """The console refused ``action`` (control went back, nothing to tag): forget it."""
        if isinstance(action, Drive) and self._waiting_for == action.command_id:
            self._waiting_for = None

    # -- deciding ---------------------------------------------------------------------------
    def next_action(self) -> OperatorAction | None:
        """What the operator does now, from what it has seen; ``None``: wait and watch."""
        action = self._decide()
        if action is not None:
            self.decisions.append(action)
        return action

    def _decide(self) -> OperatorAction | None:
        view = self.view
        if view.session_over or view.pose is None:
            return None
        prompt = view.prompt
        if prompt is not None and int(prompt["prompt_id"]) not in self.answered:
            self.answered.add(int(prompt["prompt_id"]))
            return Answer(int(prompt["prompt_id"]), self._answer(prompt), self._time("reaction"))
        if self._waiting_for is not None or not view.looked_since_move():
            return None
        if view.fell:
            return Finish("the robot went over a drop and cannot move")
        drives = view.mode == "teleop" or view.operator_driving
        if not drives:
            return None
        if view.mode == "teleop" and self._judge_ahead():
            return TagAhead(self._time("command"))
        action = self.driver.next_move(takeover=view.mode != "teleop")
        if action is None:
            return Finish("its map shows nothing left to explore")
        command = Drive(action, self._next_command, self._time("command"))
        self._next_command += 1
        self._waiting_for = command.command_id
        return command

    def _time(self, kind: str) -> float:
        median = self.model.reaction_s if kind == "reaction" else self.model.command_s
        return reaction_time(median, self.model, self.rng)

    def _wrong(self) -> bool:
        return wrong(self.model, self.rng)

    def _answer(self, prompt: Mapping[str, Any]) -> PromptResponse:
        kind = prompt["kind"]
        if kind == "victim":
            crop = prompt.get("thermal_crop")
            kelvin = None if crop is None else crop.get("kelvin")
            return answer_victim(kelvin, prompt.get("p"), self.model, self.rng)
        if kind == "takeover":
            return answer_takeover(self.model, self.rng)
        return answer_direction(self.driver.direction(), self.model, self.rng)

    def _reading_offset(self) -> float:
        return float(self.model.heat_noise_k * self.rng.standard_normal())

    def _judge_ahead(self) -> bool:
        """Teleop: whether to tag the cell ahead now. The operator looks closer when the
        thermal view shows warm pixels while the robot faces something other than open
        ground, once per cell: a victim when ``tag_pixels`` or more read in the band."""
        view = self.view
        cell = view.ahead
        if cell is None or cell in self.judged or cell in view.tagged or view.thermal_k is None:
            return False
        if view.seen_as(cell).passable:
            return False  # open ground ahead: any heat in view lies farther away
        perceived = view.thermal_k + self._reading_offset()
        warm = int(
            np.count_nonzero(
                (perceived >= self.model.human_low_k) & (perceived <= self.model.human_high_k)
            )
        )
        if warm == 0:
            return False
        self.judged.add(cell)
        victim = warm >= self.model.tag_pixels
        return (not victim) if self._wrong() else victim
