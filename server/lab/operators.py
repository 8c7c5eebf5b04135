"""Simulated operators for HC requests in training and evaluation, and the training judge.

``ConsoleOperator``, the lab's default, decides only from what the console shows: a victim
prompt from the evidence the prompt carries (its thermal crop, else its ``p``), a direction
and its driving from the robot's belief map as far as it has watched it (the cells within
``view_cells`` of the robot, as the study's simulated participants), a take-over accepted.
Its judgements are wrong with chance ``answer_error`` and every answer takes a reaction
time: the same rules and parameters as a study's participant (``OperatorModel``, shared in
``server.deliberation.operator_model``). It is never given the scene.

``OracleOperator`` answers from the scene's truth (a victim prompt is a victim exactly when
a person lies there; it never drives into a cell that is truly impassable): kept only for
comparison, chosen by name (``--operator oracle``), never a default.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from robot_bridge.types import Action
from server.deliberation.belief import BeliefMap
from server.deliberation.cells import CellBelief
from server.deliberation.decisions import Prompt, PromptKind, PromptResponse, Tag
from server.deliberation.frontier import nearest_frontier_plan
from server.deliberation.operator_model import (
    OperatorModel,
    answer_direction,
    answer_takeover,
    answer_victim,
    heading_to,
    reaction_time,
)
from server.deliberation.planning import plan_to
from sim.coverage import measure_coverage
from sim.geometry import Pose
from sim.scene import Scene

__all__ = [
    "OPERATORS",
    "ConsoleOperator",
    "LabOperator",
    "OperatorModel",
    "OracleOperator",
    "SceneJudge",
    "make_operator",
]

Cell = tuple[int, int]
_MOVES = (Action.FORWARD, Action.BACKWARD, Action.ROTATE_LEFT, Action.ROTATE_RIGHT)
_STREAM = 0x0E7A
OPERATORS = ("console", "oracle")
"""The lab's simulated operators by name; the first is the default."""


class LabOperator(Protocol):
    """What an episode asks of a simulated operator."""

    answers: int
    moves: int
    last_s: float
    """Seconds the last answer or move took the operator (its reaction)."""

    def watch(self, belief: BeliefMap, pose: Pose) -> None: ...
    def answer(self, prompt: Prompt, belief: BeliefMap, pose: Pose) -> PromptResponse: ...
    def drive(self, belief: BeliefMap, pose: Pose, goal: Cell | None) -> Action: ...


class SceneJudge:
    """The truth of one scene, for the rewards of training and for evaluation."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene

    def is_victim(self, cell: Cell) -> bool:
        """Whether a person lies in ``cell``."""
        return self.scene.kind(*cell).is_victim

    def exit_outcome(self, belief: BeliefMap, tagged: list[Tag]) -> tuple[bool, bool]:
        """(the scene is fully explored by SCENES.md's rule, every victim is tagged)."""
        coverage = measure_coverage(
            self.scene, visited=belief.visited, classified=belief.classified
        )
        found = {t.cell for t in tagged}
        return coverage.fully_explored, set(self.scene.victims) <= found


class ConsoleOperator:
    """An operator who sees only the console (module docstring); ``seed`` makes every draw
    (reaction times, slips, heat readings) in the order it decides.

    Of ``OperatorModel`` it uses ``reaction_s`` (answers), ``command_s`` (each move it drives
    in a take-over), ``time_spread``, ``answer_error``, ``heat_noise_k``, the human band,
    ``view_cells`` and ``drive_error``; ``tag_pixels`` and ``gives_up_after`` are teleop-only
    (the study's), and the lab runs semi-autonomously.
    """

    def __init__(self, model: OperatorModel | None = None, *, seed: int) -> None:
        self.model = model or OperatorModel()
        # Its own stream: a run's seed also seeds the robot's slips and sensor noise.
        self.rng = np.random.default_rng([seed, _STREAM])
        self.answers = 0
        self.moves = 0
        self.last_s = 0.0
        self.times_s: list[float] = []
        """Every answer's and move's time, in order."""
        self.seen: np.ndarray | None = None
        """The operator's own map: the belief cells it watched (``UNKNOWN`` elsewhere)."""
        self._reached: Cell | None = None

    def watch(self, belief: BeliefMap, pose: Pose) -> None:
        """Look at the console's map around the robot (after each of its moves)."""
        grid = belief.grid
        if self.seen is None or self.seen.shape != grid.shape:
            self.seen = np.full(grid.shape, int(CellBelief.UNKNOWN), dtype=grid.dtype)
        r = self.model.view_cells
        h, w = grid.shape
        x0, x1 = max(pose.x - r, 0), min(pose.x + r + 1, w)
        y0, y1 = max(pose.y - r, 0), min(pose.y + r + 1, h)
        if x0 < x1 and y0 < y1:
            self.seen[y0:y1, x0:x1] = grid[y0:y1, x0:x1]

    def _map(self, belief: BeliefMap, pose: Pose) -> np.ndarray:
        self.watch(belief, pose)
        assert self.seen is not None
        return self.seen

    def _took(self, median_s: float) -> None:
        self.last_s = reaction_time(median_s, self.model, self.rng)
        self.times_s.append(self.last_s)

    def answer(self, prompt: Prompt, belief: BeliefMap, pose: Pose) -> PromptResponse:
        """The answer, from the prompt's evidence and the operator's map."""
        self.answers += 1
        self._took(self.model.reaction_s)
        if prompt.kind is PromptKind.VICTIM:
            return answer_victim(prompt.thermal_crop, prompt.p, self.model, self.rng)
        if prompt.kind is PromptKind.TAKEOVER:
            return answer_takeover(self.model, self.rng)
        plan = nearest_frontier_plan(self._map(belief, pose), pose)
        meant = heading_to(pose, None if plan is None else plan.target.cell)
        return answer_direction(meant, self.model, self.rng)

    def drive(self, belief: BeliefMap, pose: Pose, goal: Cell | None) -> Action:
        """The next move of a take-over: towards ``goal`` over the operator's map, never into
        a cell the map does not show passable; forward, backward or a right turn when the
        map offers no way. A slip (``drive_error``) sends another primitive."""
        self.moves += 1
        self._took(self.model.command_s)
        seen = self._map(belief, pose)
        meant = self._meant(seen, pose, goal)
        if self.rng.random() < self.model.drive_error:
            others = [a for a in _MOVES if a is not meant]
            return others[int(self.rng.integers(len(others)))]
        return meant

    def _meant(self, seen: np.ndarray, pose: Pose, goal: Cell | None) -> Action:
        h, w = seen.shape

        def passable(cell: Cell) -> bool:
            x, y = cell
            return 0 <= x < w and 0 <= y < h and CellBelief(int(seen[y, x])).passable

        if goal is not None and goal != self._reached and 0 <= goal[0] < w and 0 <= goal[1] < h:
            plan = plan_to(seen, pose, enter=[goal], face=[goal])
            planned = None if plan is None else plan.action
            if planned is None:
                self._reached = goal
            elif planned in (Action.FORWARD, Action.BACKWARD):
                if passable(pose.ahead(1 if planned is Action.FORWARD else -1)):
                    return planned
            else:
                return planned
        if passable(pose.ahead()):
            return Action.FORWARD
        if passable(pose.ahead(-1)):
            return Action.BACKWARD
        return Action.ROTATE_RIGHT


class OracleOperator:
    """Answers prompts and drives take-overs from the truth of ``scene``: for comparison
    only (module docstring). Takes no time."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.answers = 0
        self.moves = 0
        self.last_s = 0.0
        self._reached: Cell | None = None

    def watch(self, belief: BeliefMap, pose: Pose) -> None:
        """The oracle needs no map."""

    def answer(self, prompt: Prompt, belief: BeliefMap, pose: Pose) -> PromptResponse:
        """The answer from the truth."""
        self.answers += 1
        if prompt.kind is PromptKind.VICTIM:
            assert prompt.cell is not None
            return (
                PromptResponse.TAG
                if self.scene.kind(*prompt.cell).is_victim
                else PromptResponse.REJECT
            )
        if prompt.kind is PromptKind.TAKEOVER:
            return PromptResponse.TAKE_CONTROL
        plan = nearest_frontier_plan(belief.grid, pose)
        return heading_to(pose, None if plan is None else plan.target.cell)

    def drive(self, belief: BeliefMap, pose: Pose, goal: Cell | None) -> Action:
        """Towards ``goal`` over the map, never into a truly impassable cell."""
        self.moves += 1
        planned: Action | None = None
        if goal is not None and goal != self._reached and belief.in_bounds(*goal):
            plan = plan_to(belief.grid, pose, enter=[goal], face=[goal])
            planned = None if plan is None else plan.action
            if planned is None:
                self._reached = goal  # there (or no way there): now just get moving
        if planned in (Action.FORWARD, Action.BACKWARD):
            x, y = pose.ahead(1 if planned is Action.FORWARD else -1)
            if self.scene.kind(x, y).passable:
                return planned
        elif planned is not None:
            return planned
        ax, ay = pose.ahead()
        if self.scene.kind(ax, ay).passable:
            return Action.FORWARD
        bx, by = pose.ahead(-1)
        if self.scene.kind(bx, by).passable:
            return Action.BACKWARD
        return Action.ROTATE_RIGHT


def make_operator(
    name: str, scene: Scene, *, seed: int, model: OperatorModel | None = None
) -> LabOperator:
    """The operator called ``name`` for one run: ``console`` (seeded by ``seed``; never
    shown ``scene``) or ``oracle`` (reads ``scene``). ``ValueError`` names another."""
    if name == "console":
        return ConsoleOperator(model, seed=seed)
    if name == "oracle":
        if model is not None:
            raise ValueError("the oracle operator has no OperatorModel: it answers from truth")
        return OracleOperator(scene)
    raise ValueError(f"operator {name!r}: expected one of {', '.join(OPERATORS)}")
