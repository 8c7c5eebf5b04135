"""What the runtime's parts share: the controller it drives, its clocks, the operator's queued
step and the session's mutable state."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from robot_bridge.types import Action, MapSpec, MoveResult, SensorFrame
from server.control import Client
from server.deliberation.belief import BeliefMap
from server.deliberation.config import PromptPolicy
from server.deliberation.decisions import Decision, Mode, Prompt, PromptResponse, Tag
from server.deliberation.exploration import ExplorationWeights
from server.deliberation.targeting import ExplorationState
from server.events import Event
from server.link_events import LinkReconnected

__all__ = [
    "COUNTS",
    "ControllerFactory",
    "DeliberationController",
    "EventSink",
    "RuntimeConfig",
    "SessionState",
    "TeleopCommand",
]


class DeliberationController(Protocol):
    """What the runtime needs of ``server.deliberation.Controller``."""

    @property
    def mode(self) -> Mode: ...
    @property
    def pending_prompt(self) -> Prompt | None: ...
    @property
    def open_prompts(self) -> tuple[Prompt, ...]: ...
    @property
    def operator_driving(self) -> bool: ...
    @property
    def takeover_resolved(self) -> bool: ...
    @property
    def belief(self) -> BeliefMap: ...
    @property
    def utility(self) -> Any: ...
    @property
    def exploration(self) -> ExplorationState: ...
    @property
    def tagged(self) -> list[Tag]: ...
    @property
    def hc_requests(self) -> int: ...
    @property
    def done(self) -> bool: ...
    def set_mode(self, mode: Mode) -> None: ...
    def set_weights(self, weights: ExplorationWeights) -> None: ...
    def observe(self, frame: SensorFrame) -> list[tuple[int, int]]: ...
    def decide(self) -> Decision | None: ...
    def feedback(self, action: Action, result: MoveResult) -> None: ...
    def answer(self, prompt_id: int, response: PromptResponse) -> None: ...
    def learn_from_operator(self, action: Action, result: MoveResult) -> None: ...
    def operator_tag(self) -> Tag | None: ...
    def hand_back(self) -> None: ...


ControllerFactory = Callable[
    [MapSpec, Mode, ExplorationWeights, PromptPolicy | None], DeliberationController
]
"""Makes a fresh controller for a map's extent, in a mode, with the operator's weights and
a study condition's ``PromptPolicy`` (``None``: the factory's own)."""


class EventSink(Protocol):
    """The recorder hook: hears every event, in order, none lost (hand I/O to a thread);
    closed once the runtime has closed and the sink heard its last event."""

    def record(self, event: Event) -> None: ...
    def close(self) -> None: ...


@dataclass(frozen=True, slots=True)
class RuntimeConfig:
    """The runtime's clocks, in seconds, and how its trials start and end (``Settings``
    gives them)."""

    deadman_s: float = 0.5
    keepalive_s: float = 0.2
    command_max_age_s: float = 0.5
    state_hz: float = 30.0
    tick_s: float = 0.02
    idle_s: float = 0.25
    """How long the loop waits when there is nothing to do before it senses again."""
    video_hz: float = 15.0
    """How often the cameras are captured for the console, mid-move too (0: never). Video
    has its own task: rendering or reading cameras never delays a step or a command."""
    autostart: bool = False
    """Start the first trial at once (scripts, tests, demos); otherwise the robot waits for
    an operator or the experimenter to press Start. Later sessions always wait."""
    trial_time_limit_s: float | None = None
    """A trial ends itself this long after Start (``None``: only End or the robot ends it)."""
    prompt_escalate_s: float | None = 20.0
    """A prompt unanswered this long is escalated, and again every as long (``None``: never):
    the console flashes it and tells the operators again (``server.runtime.prompt_board``)."""
    into_obstacle: str = "confirm"
    """An operator's forward move into a known obstacle: ``confirm``, ``refuse`` or
    ``allow`` (``server.runtime.obstacles``)."""
    obstacle_confirm_s: float = 3.0
    """How long a press of forward confirms the refused one before it (``confirm``)."""


@dataclass(frozen=True, slots=True)
class TeleopCommand:
    """One operator step, stamped with the host monotonic time it arrived."""

    client: Client
    action: Action
    command_id: int | None
    received: float


COUNTS = (
    "moves",
    "operator_moves",
    "collisions",
    "prompts",
    "answers",
    "tags",
    "deadman_stops",
    "dropped_commands",
)
"""What a session counts (the snapshot adds the controller's ``hc_requests``)."""


@dataclass(slots=True, eq=False)
class SessionState:
    """The session's state that the loop, the operators' commands and the robot's reports
    share; everything here is touched on the event loop only."""

    command: TeleopCommand | None = None
    """The operator's step waiting for the robot (one at a time: a newer one supersedes)."""
    running_command: TeleopCommand | None = None
    open_prompt: Prompt | None = None
    closed_prompts: set[int] = field(default_factory=set)
    """Prompt ids of this controller that were answered or withdrawn: never reopened."""
    session_over: bool = False
    snapshot_due: bool = True
    last_command_id: int | None = None
    frame: SensorFrame | None = None
    frame_fresh: bool = False
    """Whether ``frame`` was sensed after the last move (else the loop looks first)."""
    reconnect: LinkReconnected | None = None
    """The reconnect an operator has yet to confirm; everything holds until then."""
    link_lost: bool = False
    link_problem: str | None = None
    """The kind of the link problem last published (published again only on a change)."""
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(COUNTS, 0))

    def forget_frame(self) -> None:
        """The robot's last look no longer holds (a new map or session)."""
        self.frame = None
        self.frame_fresh = False

    def new_session(self) -> None:
        """A fresh session: counts at 0, no prompt history, nothing held."""
        self.closed_prompts.clear()
        self.session_over = False
        self.forget_frame()
        self.reconnect = None
        self.link_problem = None
        for key in self.counts:
            self.counts[key] = 0
