"""Typed, sequence-numbered events (``server.bus`` fans them out to subscribers).

Everything that happens in a session (a frame, a decision, a prompt and its answer, a move's
result, a change of mode or control, a tag, an e-stop, a deadman stop; a trial's start and
end, in ``server.trial_events``; the robot's link and faults, in ``server.link_events``) is
published as an ``Event``: a monotonic sequence number, the time, and a frozen ``body``
whose class says what happened.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import ClassVar

from robot_bridge.types import Action, LinkState, MoveResult, Pose, SensorFrame, VideoFrame
from server.control import Role
from server.deliberation.decisions import Mode, Prompt, PromptKind, PromptResponse
from server.driving import DrivingState
from server.trial import TrialStatus

__all__ = [
    "Collision",
    "CommandDropped",
    "ControlChanged",
    "DeadmanStop",
    "DecisionKind",
    "DecisionMade",
    "EStopChanged",
    "Event",
    "EventBody",
    "FrameSensed",
    "HandedBack",
    "MapChanged",
    "ModeChanged",
    "MoveFinished",
    "Mover",
    "PromptClosed",
    "PromptEscalated",
    "PromptOpened",
    "PromptTimed",
    "SessionEnded",
    "SessionStarted",
    "StateSnapshot",
    "StopReason",
    "VictimTagged",
    "VideoCaptured",
    "WaypointEnded",
    "WaypointSet",
    "WeightsChanged",
]


class Mover(enum.Enum):
    """Who ordered a move."""

    CONTROLLER = "controller"
    OPERATOR = "operator"


class DecisionKind(enum.Enum):
    """What the controller decided."""

    ACTION = "action"
    PROMPT = "prompt"
    TAG = "tag"
    EXIT = "exit"


class StopReason(enum.Enum):
    """Why the deadman stopped the robot."""

    SILENT = "silent"
    """The driving client was not heard for the deadman's limit."""
    DISCONNECTED = "disconnected"
    CONTROL_TAKEN = "control_taken"
    RELEASED = "released"
    MODE_CHANGED = "mode_changed"
    SESSION_CHANGED = "session_changed"
    BRIDGE = "bridge"
    """The bridge's own deadman: the runtime's loop stopped feeding it."""


class EventBody:
    """Base of every event body. ``kind`` names it on the wire; ``coalesces`` marks the ones a
    viewer gets merged with a newer one of the same kind still queued (``merged``);
    ``telemetry`` the ones a viewer may lose outright when its queue is full."""

    kind: ClassVar[str] = "event"
    telemetry: ClassVar[bool] = False
    coalesces: ClassVar[bool] = False

    def merged(self, newer: EventBody) -> EventBody:
        """This body and a newer one of its kind as one (by default: the newer wins)."""
        return newer


@dataclass(frozen=True, eq=False, slots=True)
class VideoCaptured(EventBody):
    """The cameras at video rate, mid-move too (telemetry, for the viser console)."""

    kind: ClassVar[str] = "video"
    telemetry: ClassVar[bool] = True
    coalesces: ClassVar[bool] = True
    video: VideoFrame


@dataclass(frozen=True, slots=True)
class SessionStarted(EventBody):
    """A session began: the scene (or robot), its start, the mode."""

    kind: ClassVar[str] = "session_started"
    scene: str | None
    """The simulated robot's scene and start; ``None`` for a real robot."""
    start: int | None
    mode: Mode
    driver: str


@dataclass(frozen=True, slots=True)
class SessionEnded(EventBody):
    """A session ended (the controller left the scene, the scene was reset, shutdown)."""

    kind: ClassVar[str] = "session_ended"
    reason: str


@dataclass(frozen=True, eq=False, slots=True)
class FrameSensed(EventBody):
    """One sensor frame (telemetry; the arrays are for the viser console and the recorder)."""

    kind: ClassVar[str] = "frame"
    telemetry: ClassVar[bool] = True
    coalesces: ClassVar[bool] = True
    frame: SensorFrame


@dataclass(frozen=True, slots=True)
class MapChanged(EventBody):
    """Cells of the belief map whose category changed: ``(x, y, CellBelief value)`` each."""

    kind: ClassVar[str] = "map_changed"
    coalesces: ClassVar[bool] = True
    cells: tuple[tuple[int, int, int], ...]

    def merged(self, newer: EventBody) -> EventBody:
        """Both updates as one; where both name a cell, the newer category wins."""
        assert isinstance(newer, MapChanged)
        cells = {(x, y): c for x, y, c in self.cells}
        cells.update({(x, y): c for x, y, c in newer.cells})
        return MapChanged(tuple((x, y, c) for (x, y), c in cells.items()))


@dataclass(frozen=True, slots=True)
class DecisionMade(EventBody):
    """What the controller decided: ``action``, ``prompt``, ``tag`` or ``exit``."""

    kind: ClassVar[str] = "decision"
    decision: DecisionKind
    detail: str
    reason: str


@dataclass(frozen=True, eq=False, slots=True)
class PromptOpened(EventBody):
    """An HC request to the operators; the controller holds until it is answered."""

    kind: ClassVar[str] = "prompt_opened"
    prompt: Prompt


@dataclass(frozen=True, slots=True)
class PromptClosed(EventBody):
    """A prompt was answered (``response``) or withdrawn (``response`` ``None``)."""

    kind: ClassVar[str] = "prompt_closed"
    prompt_id: int
    response: PromptResponse | None
    by: str
    reason: str


@dataclass(frozen=True, slots=True)
class PromptEscalated(EventBody):
    """A prompt has waited ``age_s`` unanswered, past ``times`` × the escalation time
    (``--prompt-escalate-s``): the console flashes it and tells the operators again."""

    kind: ClassVar[str] = "prompt_escalated"
    prompt_id: int
    prompt_kind: PromptKind
    age_s: float
    times: int


@dataclass(frozen=True, slots=True)
class PromptTimed(EventBody):
    """How long a prompt took, for studies (published as it closes, after
    ``PromptClosed``): ``opened_at`` and ``closed_at`` on the runtime's clock, ``open_s``
    between them, ``robot_waited_s`` of it the robot stood waiting for the answer (0 for a
    ``parked`` prompt: it went on with other work), ``escalations`` how often it was
    escalated, ``outcome`` ``answered`` or ``withdrawn``."""

    kind: ClassVar[str] = "prompt_timed"
    prompt_id: int
    prompt_kind: PromptKind
    opened_at: float
    closed_at: float
    open_s: float
    robot_waited_s: float
    parked: bool
    escalations: int
    outcome: str


@dataclass(frozen=True, slots=True)
class MoveFinished(EventBody):
    """A move ended: who ordered it (``controller`` or ``operator``), how it ended, and the
    pose it started from (where a collision happened from)."""

    kind: ClassVar[str] = "move_finished"
    action: Action
    result: MoveResult
    by: Mover
    pose: Pose | None
    command_id: int | None = None


@dataclass(frozen=True, slots=True)
class Collision(EventBody):
    """A move ended in a collision (or a fall): counted by every study."""

    kind: ClassVar[str] = "collision"
    action: Action
    result: MoveResult
    by: Mover
    pose: Pose | None


@dataclass(frozen=True, slots=True)
class VictimTagged(EventBody):
    """A victim was tagged at ``cell`` (by the controller, or by the operator)."""

    kind: ClassVar[str] = "victim_tagged"
    cell: tuple[int, int]
    p: float
    by_operator: bool


@dataclass(frozen=True, slots=True)
class ModeChanged(EventBody):
    """The mode changed from ``previous`` to ``mode``."""

    kind: ClassVar[str] = "mode_changed"
    mode: Mode
    previous: Mode
    by: str


@dataclass(frozen=True, slots=True)
class WeightsChanged(EventBody):
    """The operator set the exploration weights (eqs. 8–10)."""

    kind: ClassVar[str] = "weights_changed"
    w_l: float
    w_p: float
    w_q: float
    by: str


@dataclass(frozen=True, slots=True)
class ControlChanged(EventBody):
    """Driving control passed to ``holder`` (``None``: nobody drives)."""

    kind: ClassVar[str] = "control_changed"
    holder: str | None
    role: Role | None
    previous: str | None
    reason: str


@dataclass(frozen=True, slots=True)
class EStopChanged(EventBody):
    """The e-stop latch was set or reset, and by whom."""

    kind: ClassVar[str] = "estop_changed"
    latched: bool
    by: str


@dataclass(frozen=True, slots=True)
class DeadmanStop(EventBody):
    """The robot got an explicit STOP because its driver went away, silent or let go."""

    kind: ClassVar[str] = "deadman_stop"
    reason: StopReason
    client: str
    detail: str


@dataclass(frozen=True, slots=True)
class CommandDropped(EventBody):
    """A teleop command was not carried out (too old when the robot was free, or refused)."""

    kind: ClassVar[str] = "command_dropped"
    client: str
    action: Action
    command_id: int | None
    reason: str


@dataclass(frozen=True, slots=True)
class WaypointSet(EventBody):
    """An operator sent the robot to ``cell`` (a waypoint, like an RViz goal pose): the
    controller drives there next; ``moves`` is the plan's length when it was set."""

    kind: ClassVar[str] = "waypoint_set"
    cell: tuple[int, int]
    moves: int
    by: str


@dataclass(frozen=True, slots=True)
class WaypointEnded(EventBody):
    """The waypoint ``cell`` is over: ``reason`` says how (reached, unreachable, cleared by
    someone, the e-stop …)."""

    kind: ClassVar[str] = "waypoint_ended"
    cell: tuple[int, int]
    reason: str


@dataclass(frozen=True, slots=True)
class StateSnapshot(EventBody):
    """The console's state now (telemetry, latest-value-wins): ``state`` on the wire."""

    kind: ClassVar[str] = "state"
    telemetry: ClassVar[bool] = True
    coalesces: ClassVar[bool] = True
    pose: Pose | None
    mode: Mode
    holder: str | None
    holder_role: Role | None
    estop: bool
    driver: str
    link: LinkState
    coverage: float | None
    """Share of the scene explored (ground truth: a simulated robot's only)."""
    victims: tuple[tuple[int, int], ...]
    counts: tuple[tuple[str, int], ...]
    moving: bool
    operator_driving: bool
    done: bool
    pending_prompt: int | None
    last_command_id: int | None
    utilities: tuple[tuple[str, float], ...] | None = None
    direction: str | None = None
    faults: tuple[tuple[str, str, bool], ...] = ()
    """The unacknowledged robot faults: ``(code, text, latched)`` each, oldest first."""
    waiting_for_operator: str | None = None
    """``reconnect`` (confirm_reconnect is due), ``fault`` (ack_fault is due) or ``None``."""
    trial: TrialStatus | None = None
    """The session's trial (``server.trial``); ``None`` only in a snapshot made by hand."""
    driving: DrivingState = DrivingState.ROBOT
    """Who drives now (``server.driving``): the banner every tab shows."""
    estop_by: str | None = None
    """Who latched the e-stop (while it is latched)."""
    takeover_resolved: bool = False
    """During a take-over: one of the operator's moves went through (they may hand back)."""
    waypoint: tuple[int, int] | None = None
    """The operator's waypoint the robot drives to next (``None``: none)."""
    ahead: str = "clear"
    """The way ahead (``server.deliberation.ahead``): ``clear``, ``caution`` or ``blocked``."""
    ahead_reason: str = ""
    """Why, in plain words (shown to the operator)."""


@dataclass(frozen=True, slots=True)
class HandedBack(EventBody):
    """The operator ``by`` gave the driving back to the robot after a take-over (``resolved``:
    one of their moves had gone through since)."""

    kind: ClassVar[str] = "handed_back"
    by: str
    resolved: bool


@dataclass(frozen=True, eq=False, slots=True)
class Event:
    """One published event: its sequence number (1, 2, …), host monotonic time, body."""

    seq: int
    time: float
    body: EventBody

    @property
    def kind(self) -> str:
        """The body's kind."""
        return self.body.kind
