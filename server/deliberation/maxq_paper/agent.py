"""``maxq-paper``: the paper's MAXQ hierarchy over the paper's state, as a controller brain.

MAXQ-Q as in ``maxq.agent`` (Dietterich 2000): from Root each composite task picks a child
among those the rules allow (``reading.allowed_children``), epsilon-greedily on
``Q = V + C``, down to a leaf. What differs from the product's MAXQ:

- Navigate's state is the paper's S(C_1..C_8, D_E, D_xy, L_V/R) read off the belief map
  (``state``), and its moves are its own choice: no planner step is in its state, and no
  plan's next step decides what a move earns.
- Navigate runs several steps: it ends when the robot enters a cell it had never stood in,
  when D_E changes (NUR's direction-based exploration re-chosen at every step), or, serving
  VI, when the robot faces the candidate (the paper: "as soon as the victim location is
  reached, the NG subtask terminates").
- Root chooses NUR or VI by learning; NUR ends when a new candidate appears (and, chosen
  beside one, after one Navigate), VI when none is left.
- Navigate's rewards are Table I's, computed here from what each move did
  (``reading.move_reward``); the controller's own move rewards (which score the planner's
  step) are not learned from. Tag, Exit and the operator's rewards are the controller's
  (Table I's and the product's cost of asking).

The agent reads the map through the controller it serves: call ``attach(controller)``
once the ``Controller`` is built (``bind``). Operators' moves are not learned from
(``demonstrate`` does nothing): their before-state would need the map as it was.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Unpack

import numpy as np

from robot_bridge.types import Heading
from server.deliberation.cells import CELLS_OF_INTEREST, PASSABLE
from server.deliberation.exploration import ExplorationCoefficients
from server.deliberation.maxq.hierarchy import Node, Primitive, Task
from server.deliberation.maxq.learner import AgentSetup, DecaySchedule, LearningAgent
from server.deliberation.maxq_paper.reading import (
    MoveRecord,
    PaperView,
    Reading,
    allowed_children,
    move_record,
    move_reward,
    read,
)
from server.deliberation.maxq_paper.tables import PaperTables
from server.deliberation.moves import ACTION_OF
from server.deliberation.rewards import Rewards
from server.deliberation.situation import NavState, Situation

__all__ = ["PaperMaxQAgent", "bind", "evaluation_agent", "paper_schedule"]

FACED_LIMIT = 3
"""A cell of interest the robot faced at this many decisions and still cannot classify is
given up (as the product's pickers give up cells resolved where the robot stands)."""


@dataclass(slots=True)
class _Frame:
    task: Task
    identifying: bool
    state: int = 0
    child: Node | None = None
    child_steps: int = 0
    candidate: tuple[int, int] | None = None
    """NUR, VI, Navigate: the candidate's cell when the task started."""
    direction: Heading | None = None
    """Navigate for NUR: D_E when it started."""
    entered: bool = False
    """Navigate: the robot entered a new cell since it started."""


class PaperMaxQAgent(LearningAgent):
    """One robot's paper-faithful MAXQ-Q over shared ``PaperTables``; ``setup`` as
    ``LearningAgent``'s (the paper's decay schedule by default)."""

    def __init__(self, tables: PaperTables, **setup: Unpack[AgentSetup]) -> None:
        super().__init__(**setup)
        self.tables = tables
        self.rewards = Rewards()
        self.coefficients = ExplorationCoefficients()
        self.view: PaperView | None = None
        self.stack: list[_Frame] = []
        self.last_path: tuple[Node, ...] = ()
        self.direction: Heading | None = None
        """D_E at the last decision (world heading), for display."""
        self._leaf: Node | None = None
        self._leaf_states: dict[Task, int] = {}
        self._leaf_reward = 0.0
        self._move: MoveRecord | None = None
        self._operator_direction: Heading | None = None
        self._avoided: set[tuple[int, int, Heading]] = set()
        self._faced: dict[tuple[int, int], int] = {}
        self._excluded: np.ndarray | None = None
        self._exit_refused = False
        self.run_reward = 0.0
        """What the run earned by this agent's rewards (Table I's for Navigate's moves),
        since ``attach``: the learning curve's figure."""

    def attach(
        self, view: PaperView, *, coefficients: ExplorationCoefficients | None = None
    ) -> None:
        """Read the map, pose and candidate of ``view`` (the controller this agent serves);
        a new run starts."""
        self.view = view
        if coefficients is not None:
            self.coefficients = coefficients
        self._avoided.clear()
        self._faced.clear()
        self._excluded = None
        self._operator_direction = None
        self._exit_refused = False
        self.run_reward = 0.0

    # -- the controller's calls ------------------------------------------------------------
    @property
    def identifying(self) -> bool:
        """Whether the running leaf serves victim identification."""
        return bool(self.stack) and self.stack[-1].identifying

    def reward(self, value: float, steps: int = 1) -> None:
        """Credit the running leaf; a Navigate move's reward is computed here instead."""
        if self._leaf not in ACTION_OF:
            self._leaf_reward += value
        for frame in self.stack:
            frame.child_steps += steps
        self._count(steps)

    def demonstrate(
        self, primitive: Primitive, before: NavState, reward: float, after: NavState
    ) -> None:
        """Not learned from (module docstring)."""
        del primitive, before, reward, after

    def choose(self, s: Situation, *, shield: bool = False) -> Node:
        """Close the last leaf, end finished subtasks, descend to the next leaf."""
        r = self._read(s)
        self._close(r)
        # NUR chosen beside a candidate runs one Navigate, then Root chooses again: Root's
        # choice to explore on or to identify stays a choice, and no candidate is ignored
        # for ever.
        top_frame = self.stack[-1] if self.stack else None
        if (
            top_frame is not None
            and top_frame.task is Task.EXPLORE
            and top_frame.child is not None
            and r.candidate is not None
        ):
            self._end_frames(len(self.stack) - 1, r)
        if not self.stack:
            self.stack.append(_Frame(Task.ROOT, False))
        top = self.stack[-1]
        for _ in range(16):
            allowed = allowed_children(top.task, r, top.identifying, shield=shield)
            if not allowed:
                if len(self.stack) == 1:
                    raise RuntimeError(f"maxq-paper: no child of Root allowed in {s}")
                self._end_frames(len(self.stack) - 1, r)
                top = self.stack[-1]
                continue
            states = r.states(top.identifying)
            child = self._pick(top.task, states, allowed, self._allowed(r, shield))
            top.state = states[top.task]
            top.child = child
            top.child_steps = 0
            if isinstance(child, Task) and not child.is_human:
                identifying = top.identifying or child is Task.IDENTIFY
                self.stack.append(_Frame(child, identifying, candidate=r.candidate))
                top = self.stack[-1]
                if child is Task.NAVIGATE and not identifying:
                    top.direction = r.direction
                continue
            self._start_leaf(child, r)
            return child
        raise RuntimeError("maxq-paper: the hierarchy found no leaf in 16 descents")

    def end_episode(self) -> None:
        """The run is over: close the leaf and every task (completion 0)."""
        if self._leaf is not None:
            reward = self._last_move_reward()
            self.run_reward += reward
            if self.learning:
                self._learn_leaf(reward)
        self._leaf = None
        if self.learning:
            for frame in self.stack:
                if frame.child is not None:
                    self.tables.learn_completion(
                        frame.task, frame.state, frame.child, None, frame.child_steps, self.alpha
                    )
        self.stack.clear()

    # -- reading ------------------------------------------------------------------------------
    def _read(self, s: Situation) -> Reading:
        view = self.view
        if view is None:
            raise RuntimeError(
                "maxq-paper reads the controller's map: call agent.attach(controller) "
                "(server.deliberation.maxq_paper.bind) once the Controller is built"
            )
        fresh = view.exploration.operator_direction
        if fresh is not None:
            self._operator_direction = fresh
            view.exploration.operator_direction = None
        self._note_faced(view)
        r = read(
            view,
            s,
            coefficients=self.coefficients,
            operator_direction=self._operator_direction,
            excluded=self._excluded,
        )
        self.direction = r.direction
        if self._leaf is Primitive.EXIT:
            self._exit_refused = True  # asked again after an exit: training refused it
        elif self._leaf in ACTION_OF or self._leaf is Task.HUMAN_NAVIGATE:
            self._exit_refused = False
        return dataclasses.replace(r, exit_refused=self._exit_refused)

    def _note_faced(self, view: PaperView) -> None:
        pose = view.pose
        assert pose is not None
        belief = view.belief
        cell = pose.ahead()
        if not belief.in_bounds(*cell):
            return
        category = belief.category(*cell)
        if not CELLS_OF_INTEREST[category] or PASSABLE[category]:
            return
        self._faced[cell] = self._faced.get(cell, 0) + 1
        if self._faced[cell] >= FACED_LIMIT:
            if self._excluded is None:
                self._excluded = np.zeros_like(belief.grid, dtype=bool)
            self._excluded[cell[1], cell[0]] = True
            view.exploration.excluded.add(cell)  # the exit check gives it up too

    # -- internals ----------------------------------------------------------------------------
    def _allowed(self, r: Reading, shield: bool) -> Callable[[Task], tuple[Node, ...]]:
        identifying = self.identifying

        def allowed(task: Task) -> tuple[Node, ...]:
            return allowed_children(task, r, identifying or task is Task.IDENTIFY, shield=shield)

        return allowed

    def _pick(
        self, task: Task, states: dict[Task, int], choices: tuple[Node, ...], allowed: Any
    ) -> Node:
        if len(choices) > 1 and self.rng.random() < self.epsilon:
            return choices[int(self.rng.integers(len(choices)))]
        return self.tables.greedy(task, states, choices, allowed, self.rng)

    def _start_leaf(self, leaf: Node, r: Reading) -> None:
        self._leaf = leaf
        self._leaf_states = r.states(self.identifying)
        self._leaf_reward = 0.0
        self._move = None
        self.last_path = (*tuple(f.task for f in self.stack), leaf)
        if leaf in ACTION_OF:
            assert self.view is not None
            action = ACTION_OF[leaf]
            pose = r.pose
            desired = r.direction
            if self.identifying and r.identify_nav is not None:
                rel = int(r.identify_nav.direction)
                desired = Heading((int(pose.heading) + rel) % 4)
            key = (pose.x, pose.y, pose.heading)
            novel = key not in self._avoided
            self._move = move_record(action, self.view.belief, pose, desired, novel)
            if self._move.ahead_blocked and leaf in (Primitive.ROTATE_LEFT, Primitive.ROTATE_RIGHT):
                self._avoided.add(key)

    def _last_move_reward(self) -> float:
        """The running leaf's reward: a move's by Table I, else what the controller gave."""
        if self._move is None or self.view is None or self.view.pose is None:
            return self._leaf_reward
        return move_reward(self.rewards, self._move, self.view.belief, self.view.pose)

    def _learn_leaf(self, reward: float) -> None:
        assert self._leaf is not None
        self.tables.learn_leaf(self._leaf, self._leaf_states, reward, self.alpha)

    def _terminated(self, frame: _Frame, r: Reading) -> bool:
        s = r.s
        if frame.task is Task.EXPLORE:
            return r.candidate is not None and r.candidate != frame.candidate
        if frame.task is Task.IDENTIFY:
            return not s.candidate
        if frame.task is Task.NAVIGATE:
            if frame.identifying:
                return not s.candidate or s.adjacent or r.candidate != frame.candidate
            return frame.entered or r.direction is None or r.direction != frame.direction
        return False

    def _close(self, r: Reading) -> None:
        if self._leaf is None:
            return
        reward = self._last_move_reward()
        self.run_reward += reward
        if self.learning:
            self._learn_leaf(reward)
        leaf, move, self._leaf = self._leaf, self._move, None
        if move is not None and self.stack[-1].task is Task.NAVIGATE:
            moved = (r.pose.x, r.pose.y) == move.target and move.target_visits == 0
            self.stack[-1].entered = moved and move.action in (
                ACTION_OF[Primitive.FORWARD],
                ACTION_OF[Primitive.BACKWARD],
            )
            if self.stack[-1].entered and not self.identifying:
                self._operator_direction = None  # the operator's direction was followed
        if leaf is Primitive.EXIT:
            depth = next(i for i, f in enumerate(self.stack) if f.task is Task.EXPLORE)
            self._end_frames(depth, r)
            return
        for depth, frame in enumerate(self.stack):
            if self._terminated(frame, r):
                self._end_frames(depth, r)
                return
        top = self.stack[-1]
        if self.learning and top.child is not None:
            self.tables.learn_completion(
                top.task,
                top.state,
                top.child,
                r.states(top.identifying),
                top.child_steps,
                self.alpha,
                self._allowed(r, False),
            )

    def _end_frames(self, depth: int, r: Reading) -> None:
        """End the tasks at ``depth`` and below; the parent learns their completion."""
        if self.learning:
            for frame in self.stack[depth:]:
                if frame.child is not None:
                    self.tables.learn_completion(
                        frame.task, frame.state, frame.child, None, frame.child_steps, self.alpha
                    )
            if depth > 0:
                parent = self.stack[depth - 1]
                if parent.child is not None:
                    self.tables.learn_completion(
                        parent.task,
                        parent.state,
                        parent.child,
                        r.states(parent.identifying),
                        parent.child_steps,
                        self.alpha,
                        self._allowed(r, False),
                    )
        del self.stack[depth:]


def bind(brain: object, controller: Any) -> None:
    """Attach a ``PaperMaxQAgent`` to the controller it serves (other brains: nothing)."""
    if isinstance(brain, PaperMaxQAgent):
        coefficients = getattr(getattr(controller, "picker", None), "coefficients", None)
        brain.attach(controller, coefficients=coefficients)


EVALUATION_EPSILON = 0.05
"""The exploration rate ``maxq-paper`` is evaluated with (``evaluation_agent``)."""


def paper_schedule(trials: int, max_steps: int) -> DecaySchedule:
    """The paper's decay — epsilon and the learning rate from 1 down by 0.01 — stretched
    over a training run of ``trials`` × up to ``max_steps`` steps: a decrement every
    ``0.4 · trials · max_steps / 95`` steps (at least the paper's 100), so that both reach
    their floor of 0.05 about half-way. The paper's own pace (every 100 steps: epsilon 0
    after 10,000 steps, some 7 trials) left 10,368 Navigate states all but unlearned here
    (greedy coverage 1–3 % after 40 trials)."""
    every = max(100, round(0.4 * trials * max_steps / 95))
    return DecaySchedule(every=every, epsilon_min=EVALUATION_EPSILON, alpha_min=0.05)


def evaluation_agent(tables: PaperTables, seed: int) -> PaperMaxQAgent:
    """``maxq-paper`` as evaluated: the paper's robot "continuously learns" — it goes on
    learning during a run, from a copy of ``tables`` (runs stay independent and the policy
    untouched), epsilon-greedy at ``EVALUATION_EPSILON`` with the learning rate at 0.05.
    A frozen greedy one has no memory in its state and turns on the spot for ever where its
    values loop (measured: coverage 1–2 % in 3,000 steps after 40 trials)."""
    schedule = DecaySchedule(epsilon_min=EVALUATION_EPSILON, alpha_min=0.05)
    return PaperMaxQAgent(
        copy.deepcopy(tables),
        schedule=schedule,
        rng=np.random.default_rng(seed),
        learning=True,
        steps_done=10**9,
    )
