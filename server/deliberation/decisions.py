"""What the controller tells the runtime to do next: an ``Action``, a ``Prompt`` to the
operator (an HC request), a ``Tag`` of a victim, or ``ExitScene``.

These are the only values ``Controller.decide()`` returns (or ``None``: nothing to do now,
e.g. a prompt is waiting for its answer, the mode is teleop, or the scene is done).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from robot_bridge.types import Action, Heading

__all__ = [
    "ActionDecision",
    "Decision",
    "ExitScene",
    "Mode",
    "Prompt",
    "PromptKind",
    "PromptResponse",
    "Tag",
]


class Mode(enum.Enum):
    """Who does what (ARCHITECTURE.md, Modes and control authority)."""

    TELEOP = "teleop"
    """The operator drives and tags; the robot only senses and maps."""
    SEMI_AUTO = "semi_auto"
    """The controller acts; HC requests go to the operator as prompts."""
    AUTONOMOUS = "autonomous"
    """The robot decides everything alone, uncertain victims and being stuck included."""


class PromptKind(enum.Enum):
    """The HC requests of the paper: level 2 (victim, direction) and level 3 (take-over)."""

    VICTIM = "victim"
    """Is this a victim? Answers: ``TAG`` or ``REJECT``."""
    DIRECTION = "direction"
    """Which way to search? Answers: ``N``, ``E``, ``S``, ``W``."""
    TAKEOVER = "takeover"
    """The robot is stuck or unsure where to go: take control and drive until its moves
    succeed. Answers: ``TAKE_CONTROL`` (or ``REJECT`` to let the robot retry)."""


class PromptResponse(enum.Enum):
    """Every answer an operator can give to a prompt."""

    TAG = "tag"
    REJECT = "reject"
    N = "N"
    E = "E"
    S = "S"
    W = "W"
    TAKE_CONTROL = "take_control"

    @property
    def heading(self) -> Heading | None:
        """The direction of a direction answer, else ``None``."""
        return Heading[self.value] if self.value in ("N", "E", "S", "W") else None


PROMPT_ANSWERS: dict[PromptKind, tuple[PromptResponse, ...]] = {
    PromptKind.VICTIM: (PromptResponse.TAG, PromptResponse.REJECT),
    PromptKind.DIRECTION: (PromptResponse.N, PromptResponse.E, PromptResponse.S, PromptResponse.W),
    PromptKind.TAKEOVER: (PromptResponse.TAKE_CONTROL, PromptResponse.REJECT),
}
"""The answers each kind of prompt accepts."""


@dataclass(frozen=True, eq=False)
class Prompt:
    """An HC request: what the operator is asked, about which cell, and why.

    ``id`` is unique within one controller; ``p`` the victim probability (victim prompts);
    ``thermal_crop`` the thermal image (kelvin) the robot judged by; ``options`` the answers
    accepted. ``parked``: the robot does not wait for the answer — it goes on with other
    work (a victim's cell is set aside, exploration continues) and applies the answer when
    it comes (``ControllerConfig.prompt_wait = "park"``); otherwise it waits.
    """

    id: int
    kind: PromptKind
    reason: str
    cell: tuple[int, int] | None = None
    p: float | None = None
    thermal_crop: np.ndarray | None = field(default=None, repr=False)
    parked: bool = False

    @property
    def options(self) -> tuple[PromptResponse, ...]:
        """The answers this prompt accepts."""
        return PROMPT_ANSWERS[self.kind]


@dataclass(frozen=True, slots=True)
class ActionDecision:
    """Move: the primitive for the robot to execute now."""

    action: Action
    reason: str = ""


@dataclass(frozen=True, slots=True)
class Tag:
    """Tag a victim at ``cell`` (the robot's estimate of where the person is)."""

    cell: tuple[int, int]
    p: float
    by_operator: bool = False


@dataclass(frozen=True, slots=True)
class ExitScene:
    """Leave the scene: the robot believes it has explored everything it can reach."""

    reason: str = ""


Decision = ActionDecision | Prompt | Tag | ExitScene
"""What ``Controller.decide()`` returns when there is something to do."""
