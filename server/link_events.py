"""The events of the robot's link (``server.events`` bodies, on the bus like every other): the
driver changed, the link failed or came back, the robot reported a fault, and what an
operator did about it (acknowledged the fault, confirmed the reconnect)."""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import ClassVar

from server.events import EventBody

__all__ = [
    "BridgeChanged",
    "FaultAcknowledged",
    "LinkProblem",
    "LinkReconnected",
    "MapChoice",
    "ReconnectConfirmed",
    "RobotFault",
]


class MapChoice(enum.Enum):
    """What ``confirm_reconnect`` does with the belief map."""

    KEEP = "keep"
    """Keep it, re-anchored on the pose the robot reports now."""
    CLEAR = "clear"
    """Clear it: a fresh controller and map."""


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
    map: MapChoice
    by: str
