"""The operator's waypoint, through the runtime: ``runtime.waypoints``.

``set`` sends the robot to a known cell next (a click on the console's map, like an RViz
"goal pose"): it passes the same checks as every other command (driving control, the
e-stop latch, the trial, the robot's holds) and is refused in plain words when the cell
cannot be reached; the controller then plans to it before its own exploration target. A
waypoint is the robot's to drive, so none is taken while the operator drives (teleop, or
after a take-over). Every waypoint is an event on the bus (``WaypointSet``,
``WaypointEnded``), so the recorder keeps it; it ends when the robot gets there, when the
way turns out blocked, when it takes more moves than planned, when someone clears it, when
the e-stop is pressed or the operator starts to drive.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from server.control import Client
from server.deliberation.decisions import Mode
from server.deliberation.waypoints import WaypointError, plan_waypoint
from server.errors import CommandError
from server.events import WaypointEnded, WaypointSet

if TYPE_CHECKING:
    from server.runtime.runtime import Runtime

__all__ = ["WaypointDesk"]

_WHAT = "send the robot to a cell"


class WaypointDesk:
    """Sets, clears and follows up the operator's waypoint (see the module's docstring)."""

    def __init__(self, runtime: Runtime) -> None:
        self._rt = runtime
        self._cell: tuple[int, int] | None = None
        """The waypoint as last published (to say which one ended)."""

    @property
    def cell(self) -> tuple[int, int] | None:
        """The waypoint the robot drives to now, if any."""
        return self._rt.controller.exploration.waypoint

    async def set(self, client: Client, cell: tuple[int, int]) -> int:
        """Send the robot to ``cell`` next; returns the moves planned. ``CommandError``
        says why not."""
        rt = self._rt
        if client.role.may_drive:  # an observer hears that it may never drive, first
            rt.trials.require_moving_allowed(_WHAT)
        rt.control.require_commander(client, _WHAT)
        rt.estop.require_clear(_WHAT)
        rt.require_may_move(_WHAT)
        if rt.operator_may_drive:
            raise CommandError(
                "You are driving, so the robot does not drive itself to a cell. Hand back "
                "to the robot (or switch to semi-automatic) first.",
                code="operator_drives",
            )
        async with rt.lock:
            controller = rt.controller
            try:
                plan = plan_waypoint(controller.belief.grid, controller.belief.pose, cell)
            except WaypointError as error:
                raise CommandError(
                    f"The robot cannot go there: {error}.", code=WaypointError.code
                ) from None
            previous = self._cell
            controller.exploration.end_waypoint("replaced")
            controller.exploration.start_waypoint(plan)
            self._cell = plan.target.cell
        if previous is not None:
            await rt.bus.publish(
                WaypointEnded(previous, f"replaced by a new waypoint from {client.label}")
            )
        await rt.bus.publish(WaypointSet(plan.target.cell, plan.cost, client.label))
        rt.state.snapshot_due = True
        rt.wake()
        return plan.cost

    async def clear(self, client: Client) -> None:
        """Forget the waypoint: the robot goes on exploring by itself."""
        rt = self._rt
        rt.control.require_commander(client, "clear the waypoint")
        rt.controller.exploration.end_waypoint(f"cleared by {client.label}")
        await self.sync()
        rt.wake()

    async def sync(self) -> None:
        """Publish the end of a waypoint that ended (the runtime's watch calls this every
        tick): reached or given up by the controller, the e-stop, the operator driving, a
        new map."""
        rt = self._rt
        exploration = rt.controller.exploration
        if exploration.waypoint is not None:
            if rt.estop.latched:
                exploration.end_waypoint("the e-stop was pressed")
            elif rt.mode is Mode.TELEOP or rt.controller.operator_driving:
                exploration.end_waypoint("the operator drives")
        if self._cell is None or exploration.waypoint == self._cell:
            return
        cell, self._cell = self._cell, exploration.waypoint
        reason = exploration.waypoint_ended or "the map was cleared"
        exploration.waypoint_ended = None
        await rt.bus.publish(WaypointEnded(cell, reason))
        rt.state.snapshot_due = True
