"""Flat Q-learning over the same state variables and rewards as MAXQ (the paper's baseline).

One table ``Q(s, a)`` over the joint state of every subtask's variables — Root's, NUR's, VI's
and Navigate's — and every leaf action: the four moves, Tag, Exit and "ask the operator".
No hierarchy means no state abstraction: each combination of, say, the victim's certainty
and the cell ahead is learned apart, which is why the table is large and learning slow.
"""

from __future__ import annotations

from typing import Unpack

import numpy as np

from server.deliberation.maxq.agent import shielded_moves, task_states
from server.deliberation.maxq.hierarchy import TASK_STATES, Node, Primitive, StateSpace, Task
from server.deliberation.maxq.learner import AgentSetup, LearningAgent
from server.deliberation.situation import NavState, Situation

__all__ = ["FLAT_ACTIONS", "FLAT_STATE", "FlatQAgent", "FlatQTable"]

FLAT_ACTIONS: tuple[Node, ...] = (
    Primitive.FORWARD,
    Primitive.BACKWARD,
    Primitive.ROTATE_LEFT,
    Primitive.ROTATE_RIGHT,
    Primitive.TAG,
    Primitive.EXIT,
    Task.HUMAN_ROOT,
)
"""The flat learner's actions; ``HUMAN_ROOT`` stands for "ask the operator"."""

FLAT_STATE = StateSpace(
    TASK_STATES[Task.ROOT].names
    + TASK_STATES[Task.EXPLORE].names
    + TASK_STATES[Task.IDENTIFY].names
    + TASK_STATES[Task.NAVIGATE].names,
    TASK_STATES[Task.ROOT].sizes
    + TASK_STATES[Task.EXPLORE].sizes
    + TASK_STATES[Task.IDENTIFY].sizes
    + TASK_STATES[Task.NAVIGATE].sizes,
)
"""The joint state: every variable of every subtask."""


class FlatQTable:
    """``Q(s, a)`` over ``FLAT_STATE`` × ``FLAT_ACTIONS``."""

    def __init__(self, *, gamma: float = 0.95) -> None:
        if not 0.0 < gamma <= 1.0:
            raise ValueError(f"gamma {gamma!r} must lie in (0, 1]")
        self.gamma = gamma
        self.Q = np.zeros((FLAT_STATE.size, len(FLAT_ACTIONS)))

    @property
    def stored_values(self) -> int:
        """How many values the table holds."""
        return int(self.Q.size)

    def arrays(self) -> dict[str, np.ndarray]:
        """The table for a policy file."""
        return {"Q": self.Q}

    def load_arrays(self, arrays: dict[str, np.ndarray], *, source: str) -> None:
        """Fill the table from ``arrays()``-style data; errors name the file."""
        if "Q" not in arrays:
            raise ValueError(f"{source}: the flat policy has no table 'Q'")
        data = np.asarray(arrays["Q"], dtype=float)
        if data.shape != self.Q.shape:
            raise ValueError(f"{source}: table 'Q' has shape {data.shape}, expected {self.Q.shape}")
        if not np.isfinite(data).all():
            raise ValueError(f"{source}: table 'Q' holds values that are not finite")
        self.Q[...] = data


def flat_index(s: Situation) -> int:
    """The joint state index of a situation (Navigate's part for the current purpose)."""
    states = task_states(s, s.candidate)
    i = states[Task.ROOT]
    i = i * TASK_STATES[Task.EXPLORE].size + states[Task.EXPLORE]
    i = i * TASK_STATES[Task.IDENTIFY].size + states[Task.IDENTIFY]
    return i * TASK_STATES[Task.NAVIGATE].size + states[Task.NAVIGATE]


def flat_allowed(s: Situation, *, shield: bool) -> tuple[Node, ...]:
    """The same rules as MAXQ's, on one level."""
    if s.may_ask(s.root_kind) and s.stuck:
        return (Task.HUMAN_ROOT,)
    out: list[Node] = []
    nav = s.nav_for(s.candidate)
    moves = (s.candidate and s.identify_moves and not s.adjacent) or (
        not s.candidate and s.explore_moves
    )
    if moves:
        out.extend(shielded_moves(nav, shield=shield))
    if s.candidate and s.adjacent and s.certainty == 2:
        out.append(Primitive.TAG)
    out.append(Primitive.EXIT)
    if s.may_ask(s.root_kind) and (
        (not s.candidate and s.ambiguous) or (s.candidate and s.adjacent and s.certainty == 1)
    ):
        out.append(Task.HUMAN_ROOT)
    return tuple(out)


class FlatQAgent(LearningAgent):
    """Epsilon-greedy Q-learning on ``FlatQTable``, driven like ``MaxQAgent``; ``setup`` as
    ``LearningAgent``'s."""

    def __init__(self, table: FlatQTable, **setup: Unpack[AgentSetup]) -> None:
        super().__init__(**setup)
        self.table = table
        self._last: tuple[int, int] | None = None
        self._reward = 0.0
        self._steps = 0
        self.identifying = False
        self.last_path: tuple[Node, ...] = ()

    def reward(self, value: float, steps: int = 1) -> None:
        """Credit the last action."""
        self._reward += value
        self._steps += steps
        self._count(steps)

    def _update(self, target: float) -> None:
        assert self._last is not None
        state, action = self._last
        q = self.table.Q
        q[state, action] += self.alpha * (target - q[state, action])

    def choose(self, s: Situation, *, shield: bool = False) -> Node:
        """Learn from the last action and pick the next, epsilon-greedily."""
        state = flat_index(s)
        allowed = flat_allowed(s, shield=shield)
        indices = [FLAT_ACTIONS.index(a) for a in allowed]
        row = self.table.Q[state]
        if self.learning and self._last is not None:
            best_next = max(float(row[i]) for i in indices)
            self._update(self._reward + self.table.gamma ** max(self._steps, 1) * best_next)
        if len(indices) > 1 and self.rng.random() < self.epsilon:
            pick = indices[int(self.rng.integers(len(indices)))]
        else:
            pick = max(indices, key=lambda i: (float(row[i]), -i))
        self._last = (state, pick)
        self._reward, self._steps = 0.0, 0
        self.identifying = s.candidate
        node = FLAT_ACTIONS[pick]
        if node is Task.HUMAN_ROOT:
            if s.candidate and s.adjacent:
                node = Task.HUMAN_IDENTIFY
            elif s.stuck:
                node = Task.HUMAN_NAVIGATE
            else:
                node = Task.HUMAN_EXPLORE
        self.last_path = (node,)
        return node

    def demonstrate(
        self, primitive: Primitive, before: NavState, reward: float, after: NavState
    ) -> None:
        """Operators' moves teach the flat learner nothing it can index: its state needs
        every variable, which a take-over's moves alone do not give. Kept for the API."""
        del primitive, before, reward, after

    def end_episode(self) -> None:
        """Terminal update: nothing follows the last action."""
        if self.learning and self._last is not None:
            self._update(self._reward)
        self._last = None
        self._reward, self._steps = 0.0, 0
