"""Who may do what: roles, driving control, the e-stop latch and the deadman's timing.

Exactly one client holds driving control at a time. An operator takes it when nobody holds
it; an experimenter takes it from anyone; an observer never drives. The e-stop may be set by
any authenticated client and is latched until an operator or experimenter resets it. The
deadman is *armed* by a teleop step and disarmed by an explicit stop; while armed, the
driving client must be heard every ``timeout`` seconds (a viser tab by the keep-alive its
page sends through the console's gate, ``hri_web.gate``).

Pure logic: the clock is passed in, nothing here does I/O.
"""

from __future__ import annotations

import enum
import itertools
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from server.errors import CommandError, ControlError, NotPermittedError

__all__ = [
    "Client",
    "ControlAuthority",
    "Deadman",
    "EStopLatch",
    "Role",
    "require_not_observer",
    "role_title",
]


class Role(enum.Enum):
    """What a client's token lets it do."""

    OPERATOR = "operator"
    """Drives (when it holds control), answers prompts, sets the mode and weights."""
    OBSERVER = "observer"
    """Sees everything, drives nothing; may e-stop."""
    EXPERIMENTER = "experimenter"
    """An operator who may also take control from anyone (runs the study)."""

    @property
    def may_drive(self) -> bool:
        """Whether this role may ever hold driving control."""
        return self is not Role.OBSERVER


_ids = itertools.count(1)


@dataclass(eq=False)
class Client:
    """One connected client: a WebSocket, a viser GUI, a REST caller."""

    name: str
    role: Role
    keepalive: bool = True
    """Must be heard to count as alive (a WebSocket); ``False``: alive while connected."""
    last_heard: float = 0.0
    connected: bool = True
    video: bool = False
    """Shows the cameras (a viser tab): video is captured only while such a client is here."""
    id: int = field(default_factory=lambda: next(_ids))

    @property
    def label(self) -> str:
        """The client's human name (``Operator``, ``Observer 2``, a name typed at the token
        prompt), for events, messages and every page; the runtime keeps it unique among the
        connected clients (``Runtime.connect``)."""
        return self.name


def role_title(role: Role) -> str:
    """``Operator``, ``Observer``, ``Experimenter``: a client's name when it gave none."""
    return role.value.capitalize()


def require_not_observer(client: Client, what: str, *, code: str = "not_permitted") -> None:
    """Raise unless ``client`` is an operator or an experimenter (``what``: what an observer
    may not do, and what to do instead)."""
    if client.role is Role.OBSERVER:
        raise NotPermittedError(f"{client.label} is an observer and may not {what}", code=code)


class ControlAuthority:
    """Holds the one client with driving control."""

    def __init__(self) -> None:
        self.holder: Client | None = None

    def take(self, client: Client) -> Client | None:
        """Give ``client`` control; returns the client it was taken from (or ``None``)."""
        if not client.role.may_drive:
            raise NotPermittedError(
                f"{client.label} is an observer: observers see everything and drive nothing; "
                "use an operator or experimenter token to drive",
                code="observer_cannot_drive",
            )
        previous = self.holder
        if previous is client:
            return None
        if previous is not None and client.role is not Role.EXPERIMENTER:
            raise ControlError(
                f"driving control is held by {previous.label}; they must release it first "
                "(only an experimenter may take control from another operator)",
                code="control_held",
            )
        self.holder = client
        return previous

    def release(self, client: Client) -> None:
        """``client`` lets go of control; refused if it does not hold it."""
        if self.holder is not client:
            holder = self.holder.label if self.holder else "nobody"
            raise ControlError(
                f"{client.label} cannot release control: it is held by {holder}",
                code="not_in_control",
            )
        self.holder = None

    def drop(self, client: Client) -> bool:
        """``client`` went away: if it held control, nobody holds it now."""
        if self.holder is client:
            self.holder = None
            return True
        return False

    def require_commander(self, client: Client, what: str) -> None:
        """Raise unless ``client`` may command now: an experimenter at any time, an operator
        while it holds control."""
        if client.role is not Role.EXPERIMENTER:
            self.require(client, what)

    def require(self, client: Client, what: str) -> None:
        """Raise unless ``client`` holds control (``what`` names the command refused)."""
        if not client.role.may_drive:
            raise NotPermittedError(
                f"{client.label} is an observer and may not {what}", code="observer_cannot_drive"
            )
        if self.holder is not client:
            if self.holder is None:
                detail = "nobody holds it: press Take control first"
            else:
                detail = (
                    f"{self.holder.label} holds it; they must release it first (or hand back "
                    "to the robot)"
                )
            raise ControlError(f"{what} needs driving control: {detail}", code="not_in_control")


class EStopLatch:
    """The console's e-stop: set by anyone authenticated, reset by an operator or experimenter."""

    def __init__(self) -> None:
        self.latched = False
        self.by: str | None = None

    def engage(self, client: Client) -> bool:
        """Latch; returns whether it was not latched before."""
        was = self.latched
        self.latched, self.by = True, client.label
        return not was

    def reset(self, client: Client) -> bool:
        """Clear the latch; observers may not. Returns whether it was latched."""
        if client.role is Role.OBSERVER:
            raise NotPermittedError(
                f"{client.label} may set the e-stop but not reset it; an operator or "
                "experimenter resets it",
                code="observer_cannot_reset",
            )
        was = self.latched
        self.latched, self.by = False, None
        return was

    def require_clear(self, what: str) -> None:
        """Raise if the latch is set (``what`` names the command refused)."""
        if self.latched:
            raise CommandError(
                f"{what} refused: the e-stop is latched (set by {self.by}); nothing moves until "
                "an operator or experimenter presses Reset e-stop",
                code="estopped",
            )


class Deadman:
    """Armed by a teleop step of ``client``; ``overdue`` when that client fell silent.

    Thread-safe: the loop arms and disarms it, the watch thread (``server.deadman_watch``)
    trips it, and a trip and an arm never interleave."""

    def __init__(self, timeout: float, *, clock: Callable[[], float] = time.monotonic) -> None:
        self.timeout = timeout
        self.clock = clock
        self.client: Client | None = None
        self._lock = threading.Lock()

    @property
    def armed(self) -> bool:
        """Whether a teleop step may be under way that the driver must keep alive."""
        return self.client is not None

    def arm(self, client: Client) -> None:
        """``client`` commanded a step."""
        with self._lock:
            self.client = client

    def disarm(self) -> Client | None:
        """The robot got an explicit stop; returns the client that had armed it."""
        with self._lock:
            client, self.client = self.client, None
        return client

    def silence(self) -> float:
        """Seconds since the arming client was last heard (0 if it needs no keepalive)."""
        client = self.client
        if client is None or not client.keepalive:
            return 0.0
        return self.clock() - client.last_heard

    def overdue(self) -> bool:
        """Armed, and the arming client has been silent for ``timeout`` or has gone."""
        client = self.client
        if client is None:
            return False
        return not client.connected or self.silence() >= self.timeout

    def trip(self) -> tuple[Client, float] | None:
        """If overdue, disarm and return the arming client and its silence, in one step."""
        with self._lock:
            client = self.client
            if client is None or not self.overdue():
                return None
            silence = self.silence()
            self.client = None
        return client, silence
