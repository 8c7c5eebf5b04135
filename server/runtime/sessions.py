"""Switching sessions: another scene or start for the simulated robot, or another robot.

A new session stops the robot, ends the trial that runs, withdraws the open prompt, ends the
old session on the bus, switches the bridge's driver and starts over with a fresh controller
and counts, its trial waiting for Start.
"""

from __future__ import annotations

import contextlib
from typing import TYPE_CHECKING

import sim
from robot_bridge.driver import RobotDriver
from robot_bridge.errors import BridgeError
from server.control import Client, Role, require_not_observer
from server.errors import CommandError, NotPermittedError, RobotSetupError
from server.events import SessionEnded, StopReason
from server.link_events import LinkProblem
from server.robots import read_robot_url, start_of
from server.trial import TrialEndReason

if TYPE_CHECKING:
    from server.runtime.runtime import Runtime

__all__ = ["SessionSwitcher"]


class SessionSwitcher:
    """Scene and robot changes, each a new session (``runtime.sessions``)."""

    def __init__(self, runtime: Runtime) -> None:
        self._rt = runtime

    async def select_scene(self, client: Client, scene: sim.Scene, start: int) -> None:
        """Put the simulated robot in ``scene`` at ``start``: a new session, a fresh map."""
        rt = self._rt
        if client.role not in (Role.EXPERIMENTER, Role.OPERATOR):
            raise NotPermittedError(f"{client.label} may not change the scene")
        if not rt.bridge.driver.capabilities.simulated:
            raise self._not_simulator()
        driver = rt.robots.simulator(scene, start)
        await self._new_session(driver, start, f"scene {scene.name} start {start}", client)

    async def reset_scene(self, client: Client) -> None:
        """The same scene and start again, from scratch."""
        scene = self._rt.scene
        if scene is None:
            raise self._not_simulator()
        await self.select_scene(client, scene, self._rt.start_index)

    def _not_simulator(self) -> CommandError:
        return CommandError(
            f"the active robot is {self._rt.bridge.driver.name}, not the simulator: scenes are "
            "the simulator's; switch the bridge to sim first",
            code="not_simulator",
        )

    async def switch_robot(self, client: Client, url: str) -> None:
        """Switch to the robot ``url`` names (``robot_bridge.urls``: ``sim://A?start=1``,
        ``/dev/ttyUSB0?map=20x20&start=1,1,north``, ``loop://B`` …): a new session."""
        require_not_observer(client, "switch the robot")
        robot = read_robot_url(url)
        driver = self._rt.robots.open(robot)
        await self._new_session(driver, start_of(robot), f"robot → {robot}", client)

    async def _new_session(self, driver: RobotDriver, start: int, why: str, client: Client) -> None:
        rt = self._rt
        rt.state.command = None
        if rt.deadman.client is not None:
            await rt.deadman_stop(StopReason.SESSION_CHANGED, rt.deadman.client, why)
        with contextlib.suppress(BridgeError):
            await rt.bridge.stop()
        async with rt.lock:
            await rt.trials.finish(TrialEndReason.SESSION_CHANGED, client.label)
            await rt.close_prompt(None, "withdrawn: " + why)
            await rt.bus.publish(SessionEnded(why))
            rt.reports.attach(driver)
            try:
                await rt.bridge.switch(driver)
            except BridgeError as error:
                await rt.bus.publish(LinkProblem(f"{why} failed: {error}"))
                raise RobotSetupError(
                    f"{why}: the robot could not be reached: {error}", code="connect_failed"
                ) from error
            rt.start_index = start
            # A new controller numbers its prompts from 1 again: the old session's closed ids
            # must not hide its prompts (the robot would wait for an answer nobody is asked).
            rt.renew_controller()
            rt.state.new_session()
            rt.trials.new_session()
            rt.faults.clear()
            await rt.bus.publish(rt.session_started())
        rt.state.snapshot_due = True
        rt.wake()
