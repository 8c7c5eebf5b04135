"""MAXQ-Q learning (Dietterich 2000): value tables ``V(a, s)`` for the leaves and completion
tables ``C(i, s, a)`` for every composite task, with ``Q(i, s, a) = V(a, s) + C(i, s, a)``
(the paper's value decomposition), epsilon-greedy choice and the paper's decay schedule.

The tables are numpy arrays over each task's abstract state space (``hierarchy``), so the
number of stored values is exact and the policy file small.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypedDict, Unpack

import numpy as np

from server.deliberation.maxq.hierarchy import (
    CHILDREN,
    PRIMITIVE_STATES,
    TASK_STATES,
    Node,
    Primitive,
    Task,
)

__all__ = [
    "AgentSetup",
    "Allowed",
    "CompletionTables",
    "DecaySchedule",
    "LearningAgent",
    "MaxQTables",
    "leaf_key",
]

Allowed = Callable[[Task], tuple[Node, ...]]
"""Which children each composite task may pick in the state at hand."""


@dataclass(frozen=True, slots=True)
class DecaySchedule:
    """Epsilon and the learning rate: the paper starts both at 1 and lowers them by 0.01
    every 100 episodes (an episode is one primitive navigation step).

    The floors are ours: ``alpha_min`` 0.05 keeps a trained policy adapting (to operators'
    actions, say) instead of freezing; ``epsilon_min`` 0 makes it greedy once trained.
    """

    start: float = 1.0
    step: float = 0.01
    every: int = 100
    epsilon_min: float = 0.0
    alpha_min: float = 0.05

    def epsilon(self, steps: int) -> float:
        """Exploration rate after ``steps`` primitive steps."""
        return max(self.epsilon_min, self.start - self.step * (steps // self.every))

    def alpha(self, steps: int) -> float:
        """Learning rate after ``steps`` primitive steps."""
        return max(self.alpha_min, self.start - self.step * (steps // self.every))


class AgentSetup(TypedDict, total=False):
    """How a learning agent is set up (``LearningAgent``'s keywords)."""

    schedule: DecaySchedule | None
    rng: np.random.Generator | None
    learning: bool
    steps_done: int


class LearningAgent:
    """What every learning agent (MAXQ's and flat Q's) is set up with: the ``schedule`` of
    its rates (the paper's by default), its random generator (seed 0 by default), whether it
    is ``learning`` (else greedy and frozen), and ``steps_done``, the primitive steps learned
    from so far — the schedule's clock."""

    def __init__(self, **setup: Unpack[AgentSetup]) -> None:
        self.schedule = setup.get("schedule") or DecaySchedule()
        self.rng = setup.get("rng") or np.random.default_rng(0)
        self.learning = setup.get("learning", True)
        self.steps_done = setup.get("steps_done", 0)

    @property
    def epsilon(self) -> float:
        """The current exploration rate (0 when not learning)."""
        return self.schedule.epsilon(self.steps_done) if self.learning else 0.0

    @property
    def alpha(self) -> float:
        """The current learning rate."""
        return self.schedule.alpha(self.steps_done)

    def _count(self, steps: int) -> None:
        """``steps`` more primitive steps learned from (none while not learning)."""
        if self.learning:
            self.steps_done += steps


def leaf_key(node: Node) -> str:
    """The name of a leaf's value table (primitives and the HC nodes)."""
    return node.value


class CompletionTables(ABC):
    """What every MAXQ-Q table set shares: ``V`` of each leaf and ``C`` of each composite
    task by name, ``Q = V + C``, the completion update and the policy file's arrays. A
    subclass fills ``V`` and ``C`` and says how a node's value is read (``value``)."""

    LEARNER = "maxq"
    """The learner's name in a policy file's errors."""

    def __init__(self, *, gamma: float = 0.95) -> None:
        if not 0.0 < gamma <= 1.0:
            raise ValueError(f"gamma {gamma!r} must lie in (0, 1]")
        self.gamma = gamma
        self.V: dict[str, np.ndarray] = {}
        self.C: dict[str, np.ndarray] = {
            task.value: np.zeros((self.task_size(task), len(children)))
            for task, children in CHILDREN.items()
        }

    @abstractmethod
    def task_size(self, task: Task) -> int:
        """How many abstract states the composite ``task`` sees."""

    @property
    def stored_values(self) -> int:
        """How many values the tables hold in all (the paper's MAXQ figure is 4,288)."""
        return sum(a.size for a in self.V.values()) + sum(a.size for a in self.C.values())

    @abstractmethod
    def value(self, node: Node, states: dict[Task, int], allowed: Allowed | None = None) -> float:
        """``V(node, s)``: a leaf's table value, or a composite's best ``Q``."""

    def q(
        self, task: Task, states: dict[Task, int], child: Node, allowed: Allowed | None = None
    ) -> float:
        """``Q(i, s, a) = V(a, s) + C(i, s, a)``; ``states`` holds every task's state index,
        ``allowed`` (optional) which children each composite may pick in that state."""
        i = CHILDREN[task].index(child)
        return self.value(child, states, allowed) + float(self.C[task.value][states[task], i])

    def best_q(self, node: Task, states: dict[Task, int], allowed: Allowed | None) -> float:
        """A composite's best ``Q`` over its children (those ``allowed(node)`` gives, all
        of them without it); 0 when it has none."""
        children = CHILDREN[node] if allowed is None else allowed(node)
        if not children:
            return 0.0
        return max(self.q(node, states, child, allowed) for child in children)

    def learn_completion(
        self,
        task: Task,
        state: int,
        child: Node,
        after: dict[Task, int] | None,
        steps: int,
        alpha: float,
        allowed: Allowed | None = None,
    ) -> None:
        """``C(i, s, a) ← (1 − α) C(i, s, a) + α γ^N max_a' Q(i, s', a')`` after ``child``
        ran ``steps`` primitive steps; ``after`` is ``None`` when ``task`` ended (C = 0);
        the max runs over the children ``allowed`` in ``s'`` (all without it)."""
        target = 0.0
        if after is not None:
            target = self.gamma ** max(steps, 1) * self.value(task, after, allowed)
        cell = self.C[task.value]
        i = CHILDREN[task].index(child)
        cell[state, i] += alpha * (target - cell[state, i])

    # -- files ----------------------------------------------------------------------------------
    def arrays(self) -> dict[str, np.ndarray]:
        """Every table by a stable name, for a policy file."""
        out = {f"V.{k}": v for k, v in self.V.items()}
        out.update({f"C.{k}": v for k, v in self.C.items()})
        return out

    def load_arrays(self, arrays: dict[str, np.ndarray], *, source: str) -> None:
        """Fill the tables from ``arrays()``-style data; errors name the table and the file."""
        for name, table in self.arrays().items():
            if name not in arrays:
                raise ValueError(f"{source}: the {self.LEARNER} policy has no table {name!r}")
            data = np.asarray(arrays[name], dtype=float)
            if data.shape != table.shape:
                raise ValueError(
                    f"{source}: table {name!r} has shape {data.shape}, expected {table.shape}"
                )
            if not np.isfinite(data).all():
                raise ValueError(f"{source}: table {name!r} holds values that are not finite")
            table[...] = data
        extra = sorted(set(arrays) - set(self.arrays()))
        if extra:
            raise ValueError(f"{source}: unknown {self.LEARNER} tables {extra}")


class MaxQTables(CompletionTables):
    """``V`` for every leaf (primitive or HC node) and ``C`` for every composite task."""

    def __init__(self, *, gamma: float = 0.95) -> None:
        super().__init__(gamma=gamma)
        for prim, space in PRIMITIVE_STATES.items():
            self.V[leaf_key(prim)] = np.zeros(space.size)
        for task in Task:
            if task.is_human:
                self.V[leaf_key(task)] = np.zeros(TASK_STATES[task].size)

    def task_size(self, task: Task) -> int:
        return TASK_STATES[task].size

    # -- values -------------------------------------------------------------------------------
    def leaf_value(self, node: Node, state: int) -> float:
        """``V(a, s)`` of a primitive or HC node at its abstract state index."""
        return float(self.V[leaf_key(node)][state])

    def value(self, node: Node, states: dict[Task, int], allowed: Allowed | None = None) -> float:
        """``V(node, s)``: a leaf's table value, or a composite's best ``Q`` over its
        children (those ``allowed(node)`` gives, all of them without it)."""
        if isinstance(node, Primitive):
            return float(self.V[leaf_key(node)][states[_owner(node)]])
        if node.is_human:
            return float(self.V[leaf_key(node)][states[node]])
        return self.best_q(node, states, allowed)

    def greedy(
        self,
        task: Task,
        states: dict[Task, int],
        choices: tuple[Node, ...],
        allowed: Allowed | None = None,
    ) -> Node:
        """The child among ``choices`` with the largest ``Q``; ties go to the earliest in
        ``CHILDREN`` order."""
        best, best_q = choices[0], -np.inf
        for child in CHILDREN[task]:
            if child in choices:
                value = self.q(task, states, child, allowed)
                if value > best_q + 1e-12:
                    best, best_q = child, value
        return best

    # -- learning ------------------------------------------------------------------------------
    def learn_leaf(self, node: Node, state: int, reward: float, alpha: float) -> None:
        """``V(a, s) ← (1 − α) V(a, s) + α r`` for a primitive or an HC node."""
        table = self.V[leaf_key(node)]
        table[state] += alpha * (reward - table[state])


def _owner(primitive: Primitive) -> Task:
    """The task whose abstract state a primitive's value table is indexed by."""
    if primitive is Primitive.TAG:
        return Task.IDENTIFY
    if primitive is Primitive.EXIT:
        return Task.EXPLORE
    return Task.NAVIGATE
