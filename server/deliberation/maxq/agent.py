"""MAXQ-Q execution: the task stack, epsilon-greedy choice per subtask, and the updates.

Hierarchical execution (Dietterich 2000, MAXQ-Q): from Root, each composite task picks a
child among those its rules allow, down to a leaf (a primitive or an HC node). A leaf's
value ``V(a, s)`` learns its reward; when a child ends after ``N`` primitive steps, its
parent's completion ``C(i, s, a)`` learns ``γ^N V(i, s')`` — or 0 when the parent ended too.
All rewards are earned by leaves (Table I's rewards sit on the moves, Tag and Exit), so the
decomposition ``Q(i, s, a) = V(a, s) + C(i, s, a)`` holds at every level.

The agent is driven by the controller: ``choose(situation)`` closes the last leaf (its
reward came through ``reward``), ends the subtasks whose termination holds, and descends to
the next leaf. ``demonstrate`` learns from an operator's primitive inside Navigate.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Unpack

from server.deliberation.decisions import PromptKind
from server.deliberation.maxq.hierarchy import (
    TASK_STATES,
    Node,
    Primitive,
    Task,
)
from server.deliberation.maxq.learner import AgentSetup, LearningAgent, MaxQTables
from server.deliberation.situation import NavState, Situation

__all__ = ["MaxQAgent", "allowed_children", "shielded_moves", "task_states"]

_MOVES = (Primitive.FORWARD, Primitive.BACKWARD, Primitive.ROTATE_LEFT, Primitive.ROTATE_RIGHT)


def task_states(s: Situation, identifying: bool) -> dict[Task, int]:
    """Every task's abstract state index in ``s``; Navigate's for the given parent."""
    nav = s.nav_for(identifying)
    root = TASK_STATES[Task.ROOT].index((int(s.candidate), int(s.interest_left)))
    explore = TASK_STATES[Task.EXPLORE].index((int(s.interest_left), int(s.ambiguous)))
    identify = TASK_STATES[Task.IDENTIFY].index((s.certainty, int(s.adjacent)))
    navigate = TASK_STATES[Task.NAVIGATE].index(nav.values())
    return {
        Task.ROOT: root,
        Task.EXPLORE: explore,
        Task.IDENTIFY: identify,
        Task.NAVIGATE: navigate,
        Task.HUMAN_ROOT: root,
        Task.HUMAN_EXPLORE: explore,
        Task.HUMAN_IDENTIFY: identify,
        Task.HUMAN_NAVIGATE: navigate,
    }


def terminated(task: Task, s: Situation, identifying: bool) -> bool:
    """The termination predicate of each composite task."""
    if task is Task.EXPLORE:
        return s.candidate
    if task is Task.IDENTIFY:
        return not s.candidate
    if task is Task.NAVIGATE:
        if identifying:
            return not s.candidate or s.adjacent or not s.identify_moves
        return s.candidate or s.explore_new_target or not s.explore_moves
    return False


def allowed_children(
    task: Task, s: Situation, identifying: bool, *, shield: bool
) -> tuple[Node, ...]:
    """The children the rules allow ``task`` to pick now, in ``CHILDREN`` order.

    Rules, not learned: Tag only next to a candidate whose best-view ``p`` is above the tag
    threshold; asking about a victim only next to one in the uncertain band; asking for a
    direction only when the two best regions are a toss-up; asking only where an operator
    is (semi_auto); when stuck in semi_auto, Navigate hands over (the
    issue's stuck detection). ``shield`` (deployment) keeps forward and backward to cells
    the map knows to be passable; training leaves them open so collisions teach.
    """
    out: list[Node] = []
    if task is Task.ROOT:
        # A subtask cannot start in one of its terminal states (Dietterich 2000): Explore
        # ends when a candidate appears, Identify when none is left.
        out.append(Task.IDENTIFY if s.candidate else Task.EXPLORE)
        toss_up = s.ambiguous and not s.direction_open and not s.ask_direction
        if s.may_ask(s.root_kind) and (
            toss_up or (s.candidate and s.adjacent and s.certainty == 1)
        ):
            out.append(Task.HUMAN_ROOT)
    elif task is Task.EXPLORE:
        out.append(Primitive.EXIT)
        if s.explore_moves and not s.candidate:
            out.append(Task.NAVIGATE)
        # The robot asks for a direction only when its own choice is a toss-up (the two
        # best regions within `ambiguity` of each other); whether it pays to ask is learned,
        # unless the rules hand a toss-up to the operator (`ask_direction`).
        asking = (
            s.may_ask(PromptKind.DIRECTION)
            and s.interest_left
            and not s.candidate
            and not s.direction_open
        )
        if asking and s.ask_direction:
            return (Task.HUMAN_EXPLORE,)
        if asking and s.ambiguous:
            out.append(Task.HUMAN_EXPLORE)
    elif task is Task.IDENTIFY:
        if s.adjacent and s.certainty == 2:
            out.append(Primitive.TAG)
        if s.identify_moves and not s.adjacent:
            out.append(Task.NAVIGATE)
        if s.may_ask(PromptKind.VICTIM) and s.adjacent and s.certainty == 1:
            out.append(Task.HUMAN_IDENTIFY)
    elif task is Task.NAVIGATE:
        nav: NavState = s.nav_for(identifying)
        if s.may_ask(PromptKind.TAKEOVER) and s.stuck:
            return (Task.HUMAN_NAVIGATE,)
        out.extend(shielded_moves(nav, shield=shield))
        if s.may_ask(PromptKind.TAKEOVER):
            out.append(Task.HUMAN_NAVIGATE)
    return tuple(out)


def shielded_moves(nav: NavState, *, shield: bool) -> list[Primitive]:
    """The four moves in ``CHILDREN`` order; with the ``shield`` on, not forward into a cell
    ahead that is blocked nor backward into one behind that is not free."""
    out: list[Primitive] = []
    for move in _MOVES:
        if shield and move is Primitive.FORWARD and nav.ahead == 2:
            continue
        if shield and move is Primitive.BACKWARD and not nav.behind_free:
            continue
        out.append(move)
    return out


@dataclass(slots=True)
class _Frame:
    task: Task
    identifying: bool
    state: int = 0
    """The task's abstract state when its current child started."""
    child: Node | None = None
    child_steps: int = 0


class MaxQAgent(LearningAgent):
    """One robot's MAXQ-Q learner and executor over shared ``MaxQTables``; ``setup`` as
    ``LearningAgent``'s."""

    def __init__(self, tables: MaxQTables, **setup: Unpack[AgentSetup]) -> None:
        super().__init__(**setup)
        self.tables = tables
        self.stack: list[_Frame] = []
        self._leaf: Node | None = None
        self._leaf_state = 0
        self._leaf_reward = 0.0
        self._leaf_steps = 0
        self.last_path: tuple[Node, ...] = ()
        """The tasks and leaf of the last choice, root first (for display)."""

    # -- the controller's calls -------------------------------------------------------------
    def reward(self, value: float, steps: int = 1) -> None:
        """Credit the running leaf with ``value`` over ``steps`` primitive steps."""
        self._leaf_reward += value
        self._leaf_steps += steps
        for frame in self.stack:
            frame.child_steps += steps
        self._count(steps)

    def choose(self, s: Situation, *, shield: bool = False) -> Node:
        """Close the last leaf, end finished subtasks, and descend to the next leaf."""
        self._close(s)
        if not self.stack:
            self.stack.append(_Frame(Task.ROOT, False))
        top = self.stack[-1]
        while True:
            states = task_states(s, top.identifying)
            allowed = allowed_children(top.task, s, top.identifying, shield=shield)
            if not allowed:
                # Nothing the rules allow: the task is over (e.g. Identify with a candidate
                # that cannot be approached). Let the parent choose again.
                if len(self.stack) == 1:
                    raise RuntimeError(f"no child of {top.task.value} allowed in {s}")
                self._end_frames(len(self.stack) - 1, s)
                top = self.stack[-1]
                continue
            child = self._pick(top.task, states, allowed, self._allowed(s, shield))
            top.state = states[top.task]
            top.child = child
            top.child_steps = 0
            if isinstance(child, Task) and not child.is_human:
                identifying = top.identifying or child is Task.IDENTIFY
                self.stack.append(_Frame(child, identifying))
                top = self.stack[-1]
                continue
            self._leaf = child
            self._leaf_state = states[child] if isinstance(child, Task) else states[top.task]
            self._leaf_reward = 0.0
            self._leaf_steps = 0
            self.last_path = (*tuple(f.task for f in self.stack), child)
            return child

    @property
    def identifying(self) -> bool:
        """Whether the running leaf serves victim identification."""
        return bool(self.stack) and self.stack[-1].identifying

    def demonstrate(
        self, primitive: Primitive, before: NavState, reward: float, after: NavState
    ) -> None:
        """Learn from an operator's move inside Navigate, as if Navigate had chosen it."""
        if not self.learning:
            return
        space = TASK_STATES[Task.NAVIGATE]
        s, s2 = space.index(before.values()), space.index(after.values())
        alpha = self.alpha
        self.tables.learn_leaf(primitive, s, reward, alpha)
        after_states = {Task.NAVIGATE: s2, Task.HUMAN_NAVIGATE: s2}
        self.tables.learn_completion(Task.NAVIGATE, s, primitive, after_states, 1, alpha)

    def end_episode(self) -> None:
        """The episode is over: close the leaf and every task with completion 0."""
        if self.learning and self._leaf is not None:
            self._learn_leaf()
        self._leaf = None
        if self.learning:
            for frame in self.stack:
                if frame.child is not None:
                    self.tables.learn_completion(
                        frame.task, frame.state, frame.child, None, frame.child_steps, self.alpha
                    )
        self.stack.clear()

    # -- internals --------------------------------------------------------------------------
    def _allowed(self, s: Situation, shield: bool) -> Callable[[Task], tuple[Node, ...]]:
        identifying = self.identifying

        def allowed(task: Task) -> tuple[Node, ...]:
            return allowed_children(task, s, identifying or task is Task.IDENTIFY, shield=shield)

        return allowed

    def _pick(
        self,
        task: Task,
        states: dict[Task, int],
        choices: tuple[Node, ...],
        allowed: Callable[[Task], tuple[Node, ...]],
    ) -> Node:
        if len(choices) > 1 and self.rng.random() < self.epsilon:
            return choices[int(self.rng.integers(len(choices)))]
        return self.tables.greedy(task, states, choices, allowed)

    def _learn_leaf(self) -> None:
        assert self._leaf is not None
        self.tables.learn_leaf(self._leaf, self._leaf_state, self._leaf_reward, self.alpha)

    def _close(self, s: Situation) -> None:
        if self._leaf is None:
            return
        if self.learning:
            self._learn_leaf()
        leaf, self._leaf = self._leaf, None
        if leaf is Primitive.EXIT:
            # Exit ends Explore (its completion is 0); when a trainer refused the exit the
            # run goes on from Root.
            depth = next(i for i, f in enumerate(self.stack) if f.task is Task.EXPLORE)
            self._end_frames(depth, s)
            return
        # The first (outermost) task whose termination holds ends, with all below it.
        for depth, frame in enumerate(self.stack):
            if terminated(frame.task, s, frame.identifying):
                self._end_frames(depth, s)
                return
        # Navigate is one step of local navigation: it ends with its leaf (the paper's
        # "move to the next cell in direction D_E"; the parent decides again).
        if self.stack[-1].task is Task.NAVIGATE:
            self._end_frames(len(self.stack) - 1, s)
            return
        # Nothing ended: the top task's leaf completed; learn its completion.
        top = self.stack[-1]
        if self.learning and top.child is not None:
            states = task_states(s, top.identifying)
            self.tables.learn_completion(
                top.task,
                top.state,
                top.child,
                states,
                top.child_steps,
                self.alpha,
                self._allowed(s, False),
            )

    def _end_frames(self, depth: int, s: Situation) -> None:
        """End the tasks at ``depth`` and below; the parent above learns their completion."""
        if self.learning:
            for frame in self.stack[depth:]:
                if frame.child is not None:
                    self.tables.learn_completion(
                        frame.task, frame.state, frame.child, None, frame.child_steps, self.alpha
                    )
            if depth > 0:
                parent = self.stack[depth - 1]
                if parent.child is not None:
                    states = task_states(s, parent.identifying)
                    self.tables.learn_completion(
                        parent.task,
                        parent.state,
                        parent.child,
                        states,
                        parent.child_steps,
                        self.alpha,
                        self._allowed(s, False),
                    )
        del self.stack[depth:]
