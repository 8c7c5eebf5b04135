"""``maxq-paper``'s MAXQ-Q tables over the paper's state (``state``): ``V(a, s)`` for every
leaf and ``C(i, s, a)`` for every composite task, ``Q(i, s, a) = V(a, s) + C(i, s, a)``.

The hierarchy is the paper's Fig. 2 (``maxq.hierarchy.CHILDREN``): Root → {NUR, VI, HC};
NUR → {Exit, Navigate, HC}; VI → {Tag, Navigate, HC}; Navigate → {F, B, rotate left,
rotate right, HC}. Each leaf's value table is indexed by its parent's abstract state; the
level-3 HC (the operator drives) is taken by rule when the robot is stuck, so its value
needs no state (one entry).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from server.deliberation.maxq.hierarchy import CHILDREN, Node, Primitive, StateSpace, Task
from server.deliberation.maxq.learner import CompletionTables
from server.deliberation.maxq_paper.state import (
    IDENTIFY_SPACE,
    NAVIGATE_SPACE,
    NUR_SPACE,
    ROOT_SPACE,
)

__all__ = ["LEAF_SPACES", "TASK_SPACES", "PaperTables", "stored_values_formula"]

Allowed = Callable[[Task], tuple[Node, ...]]

TASK_SPACES: dict[Task, StateSpace] = {
    Task.ROOT: ROOT_SPACE,
    Task.EXPLORE: NUR_SPACE,
    Task.IDENTIFY: IDENTIFY_SPACE,
    Task.NAVIGATE: NAVIGATE_SPACE,
}
"""The abstract state each composite task sees."""

_ONE = StateSpace(("any",), (1,))
_OWNER: dict[Node, Task | None] = {
    Primitive.FORWARD: Task.NAVIGATE,
    Primitive.BACKWARD: Task.NAVIGATE,
    Primitive.ROTATE_LEFT: Task.NAVIGATE,
    Primitive.ROTATE_RIGHT: Task.NAVIGATE,
    Primitive.TAG: Task.IDENTIFY,
    Primitive.EXIT: Task.EXPLORE,
    Task.HUMAN_ROOT: Task.ROOT,
    Task.HUMAN_EXPLORE: Task.EXPLORE,
    Task.HUMAN_IDENTIFY: Task.IDENTIFY,
    Task.HUMAN_NAVIGATE: None,
}
"""Whose state indexes each leaf's value (``None``: a single entry)."""
LEAF_SPACES: dict[Node, StateSpace] = {
    leaf: _ONE if owner is None else TASK_SPACES[owner] for leaf, owner in _OWNER.items()
}


def stored_values_formula() -> str:
    """How the stored values add up, as a sum of table sizes."""
    v = " + ".join(f"{s.size}" for s in LEAF_SPACES.values())
    c = " + ".join(f"{TASK_SPACES[t].size}×{len(ch)}" for t, ch in CHILDREN.items())
    return f"V: {v}; C: {c}"


class PaperTables(CompletionTables):
    """The value and completion tables; ``gamma`` discounts a child's ``N`` steps."""

    LEARNER = "maxq-paper"

    def __init__(self, *, gamma: float = 0.95) -> None:
        super().__init__(gamma=gamma)
        self.V.update({leaf.value: np.zeros(space.size) for leaf, space in LEAF_SPACES.items()})

    def task_size(self, task: Task) -> int:
        return TASK_SPACES[task].size

    @staticmethod
    def leaf_state(leaf: Node, states: dict[Task, int]) -> int:
        """The index of ``leaf``'s value in the state ``states``."""
        owner = _OWNER[leaf]
        return 0 if owner is None else states[owner]

    def value(self, node: Node, states: dict[Task, int], allowed: Allowed | None = None) -> float:
        """``V(node, s)``: a leaf's value, or a composite's best ``Q`` over its children
        (those ``allowed`` gives; all without it)."""
        if node in _OWNER:
            return float(self.V[node.value][self.leaf_state(node, states)])
        assert isinstance(node, Task)
        return self.best_q(node, states, allowed)

    def greedy(
        self,
        task: Task,
        states: dict[Task, int],
        choices: tuple[Node, ...],
        allowed: Allowed | None = None,
        rng: np.random.Generator | None = None,
    ) -> Node:
        """The child among ``choices`` with the largest ``Q``; ties are broken by ``rng``
        at random (without one: the earliest in ``CHILDREN`` order). With 52,488 Navigate
        states many stay unseen, all zero: a fixed tie-break would drive a greedy robot
        into the same wall for ever there."""
        values = [(child, self.q(task, states, child, allowed)) for child in choices]
        best_q = max(v for _, v in values)
        best = [
            c for c in CHILDREN[task] for child, v in values if c is child and v >= best_q - 1e-12
        ]
        if rng is None or len(best) == 1:
            return best[0]
        return best[int(rng.integers(len(best)))]

    def learn_leaf(self, leaf: Node, states: dict[Task, int], reward: float, alpha: float) -> None:
        """``V(a, s) ← (1 − α) V(a, s) + α r``."""
        table = self.V[leaf.value]
        i = self.leaf_state(leaf, states)
        table[i] += alpha * (reward - table[i])
