"""Typed, sequence-numbered events and the bus that fans them out to subscribers.

Everything that happens in a session (a frame, a decision, a prompt and its answer, a move's
result, a change of mode or control, a tag, an e-stop, a deadman stop) is published as an
``Event``: a monotonic sequence number, the time, and a frozen ``body`` whose class says what
happened. Subscribers each get their own bounded queue:

- a *viewer* (a browser, the viser console) gets telemetry latest-value-wins: a newer
  ``StateSnapshot``, ``FrameSensed`` or ``VideoCaptured`` replaces the one still queued, so
  a slow viewer never builds up lag; if its queue fills with events that may not be
  dropped it is *overflowed* and told so (it reconnects and gets a fresh picture);
- a *lossless* subscriber (the recorder) never loses an event: when its queue is full, the
  publisher waits for room.
"""

from __future__ import annotations

import asyncio
import time
from collections import deque
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from typing import Any, ClassVar

from robot_bridge.types import SensorFrame, VideoFrame
from server.deliberation.decisions import Prompt
from sim.geometry import Pose

__all__ = [
    "BridgeChanged",
    "Collision",
    "CommandDropped",
    "ControlChanged",
    "DeadmanStop",
    "DecisionMade",
    "EStopChanged",
    "Event",
    "EventBody",
    "EventBus",
    "FaultAcknowledged",
    "FrameSensed",
    "LinkProblem",
    "LinkReconnected",
    "MapChanged",
    "ModeChanged",
    "MoveFinished",
    "PromptClosed",
    "PromptOpened",
    "ReconnectConfirmed",
    "RobotFault",
    "SessionEnded",
    "SessionStarted",
    "StateSnapshot",
    "Subscription",
    "SubscriptionOverflowError",
    "VictimTagged",
    "VideoCaptured",
    "WeightsChanged",
]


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
    scene: str
    start: int
    mode: str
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
    decision: str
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
    response: str | None
    by: str
    reason: str


@dataclass(frozen=True, slots=True)
class MoveFinished(EventBody):
    """A move ended: who ordered it (``controller`` or ``operator``), how it ended, and the
    pose it started from (where a collision happened from)."""

    kind: ClassVar[str] = "move_finished"
    action: str
    result: str
    by: str
    pose: Pose | None
    command_id: int | None = None


@dataclass(frozen=True, slots=True)
class Collision(EventBody):
    """A move ended in a collision (or a fall): counted by every study."""

    kind: ClassVar[str] = "collision"
    action: str
    result: str
    by: str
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
    mode: str
    previous: str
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
    role: str | None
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
    reason: str
    client: str
    detail: str


@dataclass(frozen=True, slots=True)
class CommandDropped(EventBody):
    """A teleop command was not carried out (too old when the robot was free, or refused)."""

    kind: ClassVar[str] = "command_dropped"
    client: str
    action: str
    command_id: int | None
    reason: str


@dataclass(frozen=True, slots=True)
class BridgeChanged(EventBody):
    """The active robot driver changed."""

    kind: ClassVar[str] = "bridge_changed"
    driver: str
    detail: str


@dataclass(frozen=True, slots=True)
class LinkProblem(EventBody):
    """The robot could not be sensed or moved; the runtime retries."""

    kind: ClassVar[str] = "link_problem"
    detail: str


@dataclass(frozen=True, slots=True)
class RobotFault(EventBody):
    """The robot reported a FAULT (PROTOCOL.md ``code`` name, its text): the robot was
    stopped and the controller paused; ``latched``: every move is refused until an operator
    acknowledges it (``server.faults``)."""

    kind: ClassVar[str] = "robot_fault"
    code: str
    text: str
    latched: bool


@dataclass(frozen=True, slots=True)
class FaultAcknowledged(EventBody):
    """An operator or experimenter acknowledged the faults ``codes``."""

    kind: ClassVar[str] = "fault_acknowledged"
    codes: tuple[str, ...]
    by: str


@dataclass(frozen=True, slots=True)
class LinkReconnected(EventBody):
    """The robot's link came back after it was lost: the robot was stopped and waits for an
    operator to ``confirm_reconnect`` (its odometry may have been reset)."""

    kind: ClassVar[str] = "link_reconnected"
    port: str
    detail: str
    reconnects: int


@dataclass(frozen=True, slots=True)
class ReconnectConfirmed(EventBody):
    """An operator confirmed a reconnect: ``map`` ``keep`` (re-anchored on the robot's pose)
    or ``clear`` (a fresh belief map)."""

    kind: ClassVar[str] = "reconnect_confirmed"
    map: str
    by: str


@dataclass(frozen=True, slots=True)
class StateSnapshot(EventBody):
    """The console's state now (telemetry, latest-value-wins): ``state`` on the wire."""

    kind: ClassVar[str] = "state"
    telemetry: ClassVar[bool] = True
    coalesces: ClassVar[bool] = True
    pose: Pose | None
    mode: str
    holder: str | None
    holder_role: str | None
    estop: bool
    driver: str
    link: str
    coverage: float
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


class SubscriptionOverflowError(Exception):
    """A viewer fell so far behind that events that may not be dropped no longer fit."""


class Subscription:
    """One subscriber's bounded queue (made by ``EventBus.subscribe``)."""

    def __init__(self, bus: EventBus, *, lossless: bool, maxsize: int) -> None:
        if maxsize < 1:
            raise ValueError(f"a subscription's maxsize must be ≥ 1, not {maxsize}")
        self.lossless = lossless
        self.maxsize = maxsize
        self.dropped = 0
        """Telemetry events replaced by newer ones before this subscriber took them."""
        self.overflowed = False
        self.closed = False
        self._bus = bus
        self._items: deque[Event] = deque()
        self._ready = asyncio.Event()
        self._room = asyncio.Event()
        self._room.set()

    def __len__(self) -> int:
        return len(self._items)

    def _offer(self, event: Event) -> None:
        """Queue ``event`` the viewer way (never waits)."""
        if self.closed:
            return
        if event.body.coalesces:
            for index, queued in enumerate(self._items):
                if type(queued.body) is type(event.body):
                    del self._items[index]
                    event = Event(event.seq, event.time, queued.body.merged(event.body))
                    self.dropped += 1
                    break
        self._items.append(event)
        if len(self._items) > self.maxsize:
            for index, queued in enumerate(self._items):
                if queued.body.telemetry:
                    del self._items[index]
                    self.dropped += 1
                    break
            else:
                self.overflowed = True
                self.closed = True
        self._ready.set()

    async def _put(self, event: Event) -> None:
        """Queue ``event`` the lossless way (waits for room)."""
        while len(self._items) >= self.maxsize and not self.closed:
            self._room.clear()
            await self._room.wait()
        if self.closed:
            return
        self._items.append(event)
        self._ready.set()

    async def get(self) -> Event:
        """The next event; raises ``SubscriptionOverflowError`` for a viewer that fell behind."""
        while not self._items:
            if self.overflowed:
                raise SubscriptionOverflowError(
                    f"the subscriber fell more than {self.maxsize} events behind; reconnect"
                )
            if self.closed:
                raise StopAsyncIteration
            self._ready.clear()
            await self._ready.wait()
        event = self._items.popleft()
        self._room.set()
        return event

    def get_nowait(self) -> Event | None:
        """The next event if one is queued."""
        if not self._items:
            return None
        self._room.set()
        return self._items.popleft()

    def close(self) -> None:
        """Stop receiving; queued events stay readable for a lossless subscriber."""
        self.closed = True
        if not self.lossless:
            self._items.clear()
        self._ready.set()
        self._room.set()
        self._bus._unsubscribe(self)

    def __aiter__(self) -> AsyncIterator[Event]:
        return self

    async def __anext__(self) -> Event:
        return await self.get()


class EventBus:
    """Publishes ``EventBody``s as sequence-numbered ``Event``s to every subscriber."""

    def __init__(self, *, clock: Callable[[], float] = time.monotonic) -> None:
        self._clock = clock
        self._seq = 0
        self._subscribers: list[Subscription] = []
        self.listeners: list[Callable[[Event], Any]] = []
        """Called synchronously with every event (tests, counters); must not block."""

    @property
    def seq(self) -> int:
        """The sequence number of the last event published (0 before the first)."""
        return self._seq

    def subscribe(self, *, lossless: bool = False, maxsize: int = 256) -> Subscription:
        """A new subscriber's queue: a viewer's by default, the recorder's with ``lossless``."""
        subscription = Subscription(self, lossless=lossless, maxsize=maxsize)
        self._subscribers.append(subscription)
        return subscription

    def _unsubscribe(self, subscription: Subscription) -> None:
        if subscription in self._subscribers:
            self._subscribers.remove(subscription)

    async def publish(self, body: EventBody) -> Event:
        """Number ``body``, hand it to every subscriber; waits only for a full lossless one."""
        self._seq += 1
        event = Event(self._seq, self._clock(), body)
        waiting = []
        for subscriber in list(self._subscribers):
            if subscriber.lossless:
                waiting.append(subscriber)
            else:
                subscriber._offer(event)
        for listener in self.listeners:
            listener(event)
        for subscriber in waiting:
            await subscriber._put(event)
        return event

    def close(self) -> None:
        """Close every subscription."""
        for subscriber in list(self._subscribers):
            subscriber.close()
