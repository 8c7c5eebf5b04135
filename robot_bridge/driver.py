"""The interface every robot driver offers: the simulator, the serial robot, any future one."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from robot_bridge.types import Action, LinkHealth, MoveResult, RobotInfo, SensorFrame

__all__ = ["RobotDriver"]


@runtime_checkable
class RobotDriver(Protocol):
    """A robot the console can drive. Every method is a coroutine and never blocks the loop.

    ``execute`` runs one move to its end and returns how it ended; it raises
    ``RobotEStoppedError`` while the e-stop latch is set and ``RobotBusyError`` when another move is
    under way. ``stop`` ends a move under way (it ends ``STOPPED``); ``estop`` also latches
    until ``reset``.
    """

    @property
    def name(self) -> str:
        """What this driver drives, for events and logs (``"sim"``, a port)."""
        ...

    @property
    def info(self) -> RobotInfo | None:
        """What the robot told about itself, once connected."""
        ...

    def health(self) -> LinkHealth:
        """The link's counters now."""
        ...

    async def connect(self) -> RobotInfo:
        """Reach the robot and learn what it is; raise ``ConnectError`` if it cannot."""
        ...

    async def close(self) -> None:
        """Stop the robot if it moves, and let go of it. Safe to call twice."""
        ...

    async def sense(self) -> SensorFrame:
        """Take one complete sensor frame."""
        ...

    async def execute(self, action: Action) -> MoveResult:
        """Carry out one action to its end (``Action.STOP`` stops and returns STOPPED)."""
        ...

    async def stop(self) -> None:
        """Stop the motors now."""
        ...

    def halt(self) -> None:
        """Stop the motors now from any thread, without the event loop and without waiting
        for an answer: the deadman's watch thread calls it while the loop may be busy.
        ``stop`` is the acknowledged stop that follows it. Never raises."""
        ...

    async def estop(self) -> None:
        """Stop the motors now and latch: every move is refused until ``reset``."""
        ...

    async def reset(self) -> None:
        """Clear the e-stop latch."""
        ...
