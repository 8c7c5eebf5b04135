"""The robot's own reports: FAULTs and link changes, heard from the driver's hooks.

A FAULT stops the robot and holds the controller until an operator acknowledges it; a
latching one (``server.faults``) refuses every move until then. A link that came back after
it was lost stops the robot and holds everything until an operator confirms the reconnect.
The hooks run on the event loop; the stops they need are spawned beside the loop's work.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any

from robot_bridge.bridge import BridgeEvent
from robot_bridge.serial import messages as serial_messages
from robot_bridge.types import LinkEvent, LinkState
from server.events import DeadmanStop, EventBody, StopReason
from server.faults import latches
from server.link_events import BridgeChanged, LinkReconnected, RobotFault

if TYPE_CHECKING:
    from server.runtime.runtime import Runtime

__all__ = ["RobotReports"]

log = logging.getLogger("server.runtime")


class RobotReports:
    """Turns the driver's and the bridge's reports into holds, stops and events."""

    def __init__(self, runtime: Runtime) -> None:
        self._rt = runtime
        self._state = runtime.state

    def attach(self, driver: Any) -> None:
        """Hear ``driver``'s FAULTs and link changes, where it reports them (a serial robot
        does: ``on_fault``, ``on_state``; the simulator has neither)."""
        self._state.link_lost = False
        if hasattr(driver, "on_fault"):
            driver.on_fault = self._on_robot_fault
        if hasattr(driver, "on_state"):
            driver.on_state = self._on_link_state

    def on_bridge_event(self, event: BridgeEvent) -> None:
        """The bridge switched drivers or its own deadman stopped the robot."""
        body: EventBody
        if event.kind == "deadman_stop":
            body = DeadmanStop(StopReason.BRIDGE, "bridge", event.detail)
        else:
            body = BridgeChanged(event.driver, event.detail)
        self._rt.spawn(self._rt.bus.publish(body))

    def _on_robot_fault(self, fault: serial_messages.Fault) -> None:
        # Held at once, before any other step or command can run; the STOP follows.
        self._rt.faults.report(serial_messages.FaultCode(fault.code), fault.text)
        self._state.command = None
        self._state.snapshot_due = True
        self._rt.spawn(self._fault_stop(fault))

    async def _fault_stop(self, fault: serial_messages.Fault) -> None:
        code = serial_messages.FaultCode(fault.code)
        await self._rt.hold_stop()
        log.warning("robot fault %s: %s", code.name, fault.text)
        await self._rt.bus.publish(RobotFault(code.name, fault.text, latches(code)))
        self._state.snapshot_due = True
        self._rt.wake()

    def _on_link_state(self, event: LinkEvent) -> None:
        state = self._state
        if event.state is LinkState.LOST:
            state.link_lost = True
            state.command = None
        elif event.state is LinkState.CONNECTED and state.link_lost:
            state.link_lost = False
            state.command = None
            reconnects = self._rt.bridge.driver.health().reconnects
            body = LinkReconnected(event.port, event.detail, reconnects)
            state.reconnect = body
            state.snapshot_due = True
            self._rt.spawn(self._reconnected(body))

    async def _reconnected(self, body: LinkReconnected) -> None:
        await self._rt.hold_stop()
        self._state.link_problem = None
        log.warning("robot link back (%s): waiting for an operator", body.detail)
        await self._rt.bus.publish(body)
        self._state.snapshot_due = True
        self._rt.wake()
