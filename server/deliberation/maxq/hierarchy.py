"""The paper's MAXQ task hierarchy (Doroodgar et al. 2014, Fig. 3) and its state abstraction.

Root → {Explore (NUR), Identify (VI), Human}; Explore → {Exit, Navigate, Human};
Identify → {Tag, Navigate, Human}; Navigate → {forward, backward, rotate left, rotate
right, Human}. ``Human`` is the HC branch: the operator does the parent's job (answers a
prompt or drives) and the parent learns from the result.

Each composite task sees only the variables it needs (Dietterich's state abstraction):
that is what keeps MAXQ's tables small and its learning fast, compared with flat Q-learning
over every variable at once.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from math import prod

__all__ = ["CHILDREN", "TASK_STATES", "Node", "Primitive", "StateSpace", "Task", "human_of"]


class Task(enum.Enum):
    """The composite subtasks, and the HC (operator) node under each of them."""

    ROOT = "root"
    EXPLORE = "explore"
    """NUR: navigate to unvisited regions, by the direction-based exploration of eq. (7)."""
    IDENTIFY = "identify"
    """VI: victim identification."""
    NAVIGATE = "navigate"
    """NG: local navigation in the desired direction ``D_E`` (or towards a victim)."""
    HUMAN_ROOT = "human_root"
    HUMAN_EXPLORE = "human_explore"
    """HC at level 2 for NUR: the operator picks the search direction."""
    HUMAN_IDENTIFY = "human_identify"
    """HC at level 2 for VI: the operator tags or rejects the possible victim."""
    HUMAN_NAVIGATE = "human_navigate"
    """HC at level 3: the operator drives until the robot's moves succeed again."""

    @property
    def is_human(self) -> bool:
        """Whether this node hands the job to the operator."""
        return self.value.startswith("human")


class Primitive(enum.Enum):
    """The primitive actions (leaves of the hierarchy)."""

    FORWARD = "forward"
    BACKWARD = "backward"
    ROTATE_LEFT = "rotate_left"
    ROTATE_RIGHT = "rotate_right"
    TAG = "tag"
    EXIT = "exit"


Node = Task | Primitive

CHILDREN: dict[Task, tuple[Node, ...]] = {
    Task.ROOT: (Task.EXPLORE, Task.IDENTIFY, Task.HUMAN_ROOT),
    Task.EXPLORE: (Primitive.EXIT, Task.NAVIGATE, Task.HUMAN_EXPLORE),
    Task.IDENTIFY: (Primitive.TAG, Task.NAVIGATE, Task.HUMAN_IDENTIFY),
    Task.NAVIGATE: (
        Primitive.FORWARD,
        Primitive.BACKWARD,
        Primitive.ROTATE_LEFT,
        Primitive.ROTATE_RIGHT,
        Task.HUMAN_NAVIGATE,
    ),
}
"""Each composite task's children, in a fixed order (the learner's tie-break)."""


def human_of(task: Task) -> Task:
    """The HC node under a composite task."""
    return {
        Task.ROOT: Task.HUMAN_ROOT,
        Task.EXPLORE: Task.HUMAN_EXPLORE,
        Task.IDENTIFY: Task.HUMAN_IDENTIFY,
        Task.NAVIGATE: Task.HUMAN_NAVIGATE,
    }[task]


@dataclass(frozen=True)
class StateSpace:
    """Named discrete variables with their sizes; a state is a tuple of their values."""

    names: tuple[str, ...]
    sizes: tuple[int, ...]

    @property
    def size(self) -> int:
        """How many distinct states."""
        return prod(self.sizes)

    def index(self, values: tuple[int, ...]) -> int:
        """The flat index of a state (row-major)."""
        i = 0
        for v, n in zip(values, self.sizes, strict=True):
            if not 0 <= v < n:
                raise ValueError(f"state value {v} out of range 0..{n - 1} in {self.names}")
            i = i * n + v
        return i


ROOT_STATE = StateSpace(("victim", "interest_left"), (2, 2))
EXPLORE_STATE = StateSpace(("interest_left", "ambiguous"), (2, 2))
IDENTIFY_STATE = StateSpace(("certainty", "adjacent"), (3, 2))
NAVIGATE_STATE = StateSpace(("direction", "ahead", "behind", "stuck"), (5, 3, 2, 2))

TASK_STATES: dict[Task, StateSpace] = {
    Task.ROOT: ROOT_STATE,
    Task.EXPLORE: EXPLORE_STATE,
    Task.IDENTIFY: IDENTIFY_STATE,
    Task.NAVIGATE: NAVIGATE_STATE,
    Task.HUMAN_ROOT: ROOT_STATE,
    Task.HUMAN_EXPLORE: EXPLORE_STATE,
    Task.HUMAN_IDENTIFY: IDENTIFY_STATE,
    Task.HUMAN_NAVIGATE: NAVIGATE_STATE,
}
"""Which abstract state each task (and each HC node) sees. Primitives see their parent's:
moves Navigate's, Tag Identify's, Exit Explore's."""

PRIMITIVE_STATES: dict[Primitive, StateSpace] = {
    Primitive.FORWARD: NAVIGATE_STATE,
    Primitive.BACKWARD: NAVIGATE_STATE,
    Primitive.ROTATE_LEFT: NAVIGATE_STATE,
    Primitive.ROTATE_RIGHT: NAVIGATE_STATE,
    Primitive.TAG: IDENTIFY_STATE,
    Primitive.EXIT: EXPLORE_STATE,
}
