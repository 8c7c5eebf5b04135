"""The deliberation loop: sense → update belief → decide → act or prompt → publish; the
operator's queued step when the operator drives; and the cameras on a task of their own.

One turn of the loop runs under the runtime's lock, so a command never sees half a step.
Before the trial starts the loop only senses (the console shows the robot's first look);
once it ended, nothing at all: the counts and the map stay as they were at End.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from typing import TYPE_CHECKING

from robot_bridge.errors import BridgeError, LinkLostError, NotConnectedError
from robot_bridge.types import Action, MoveResult
from server.deliberation.decisions import ActionDecision, ExitScene, Prompt, Tag
from server.errors import ConsoleError
from server.events import (
    Collision,
    DecisionKind,
    DecisionMade,
    FrameSensed,
    MapChanged,
    MoveFinished,
    Mover,
    SessionEnded,
    VictimTagged,
    VideoCaptured,
)
from server.link_events import LinkProblem
from server.runtime.snapshot import map_cells
from server.runtime.types import TeleopCommand
from server.trial import TrialEndReason

if TYPE_CHECKING:
    from server.runtime.runtime import Runtime

__all__ = ["DeliberationLoop"]

log = logging.getLogger("server.runtime")

_FAILED = (MoveResult.COLLIDED, MoveResult.FELL)


def _trouble_kind(error: BridgeError) -> str:
    """What a link problem is, for publishing it once: a link that is down says so in two
    ways (lost under a command, not connected after), one problem."""
    if isinstance(error, LinkLostError | NotConnectedError):
        return "link_down"
    return type(error).__name__


class DeliberationLoop:
    """The runtime's loop and video tasks (``runtime.start`` runs them)."""

    def __init__(self, runtime: Runtime) -> None:
        self._rt = runtime
        self._state = runtime.state
        self._wake = asyncio.Event()
        self.unwatched_video_turns = 0
        """Turns of the video task with nobody to show the cameras to (nothing rendered)."""
        self.turns = 0
        """Turns of the loop so far (the tests count them rather than wait on a clock)."""

    def wake(self) -> None:
        """Something changed that the loop should see now, not after its idle wait."""
        self._wake.set()

    async def run(self) -> None:
        """Turn until the runtime closes; a link problem is published once and retried."""
        rt, state = self._rt, self._state
        while not rt.closing:
            idle = True
            await rt.trials.check_time_limit()
            if not (rt.estop.latched or state.session_over or rt.trials.ended):
                try:
                    async with rt.lock:
                        idle = await self._step()
                except BridgeError as error:
                    await self._link_trouble(
                        _trouble_kind(error), f"{type(error).__name__}: {error}"
                    )
                    await self._wait(0.5)
                    continue
                except ConsoleError as error:
                    await self._link_trouble(error.code, f"step refused: {error}")
                else:
                    state.link_problem = None
            self.turns += 1
            if idle:
                await self._wait(rt.config.idle_s)
            else:
                await asyncio.sleep(0)  # at full speed, let the operators' messages in

    async def _link_trouble(self, kind: str, detail: str) -> None:
        """Publish a link problem when it starts or changes kind, not at every retry."""
        if kind == self._state.link_problem:
            return
        self._state.link_problem = kind
        await self._rt.bus.publish(LinkProblem(detail))

    async def _wait(self, seconds: float) -> None:
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(self._wake.wait(), seconds)
        self._wake.clear()

    async def _sense(self) -> None:
        rt, state = self._rt, self._state
        frame = await rt.bridge.sense()
        state.frame = frame
        state.frame_fresh = True
        changed = rt.controller.observe(frame)
        await rt.bus.publish(FrameSensed(frame))
        if changed:
            await rt.bus.publish(MapChanged(map_cells(rt.controller, changed)))
        if state.snapshot_due:
            await rt.publish_snapshot()

    async def _step(self) -> bool:
        """One turn of the loop; ``True`` when there was nothing to do."""
        rt, state = self._rt, self._state
        if not state.frame_fresh:
            await self._sense()  # the look after a move, before anything else
        if not rt.trials.moving_allowed:
            # Before Start (or past the time limit): the robot looks, nothing is decided.
            command, state.command = state.command, None
            if command is not None:
                self._disarm_after(command)
                await rt.drop(command, "the trial does not run")
            await self._sense_if_stale()
            return True
        if rt.operator_may_drive:
            command, state.command = state.command, None
            if command is not None and (state.reconnect is not None or rt.faults.latched):
                # Held since it was accepted: refused, never carried out later by itself.
                self._disarm_after(command)
                why = (
                    "the robot waits for an operator after a reconnect"
                    if state.reconnect is not None
                    else "a robot fault holds every move"
                )
                await rt.drop(command, why)
                command = None
            if command is None:
                await self._sense_if_stale()
                return True
            # The frame taken after the last move still holds while nothing moved: the
            # command goes to the robot without waiting for another look.
            await self._operator_step(command)
            return False
        await self._sense_if_stale()
        if rt.held:
            return True  # paused: nothing is decided until an operator acknowledges
        decision = rt.controller.decide()
        await rt.sync_prompt()
        if decision is None:
            return True
        if isinstance(decision, ActionDecision):
            return await self._act(decision)
        if isinstance(decision, Prompt):
            await rt.bus.publish(
                DecisionMade(DecisionKind.PROMPT, decision.kind.value, decision.reason)
            )
        elif isinstance(decision, Tag):
            state.counts["tags"] += 1
            await rt.bus.publish(
                DecisionMade(DecisionKind.TAG, str(decision.cell), f"p = {decision.p}")
            )
            await rt.bus.publish(VictimTagged(decision.cell, decision.p, decision.by_operator))
            state.snapshot_due = True
        elif isinstance(decision, ExitScene):
            await rt.bus.publish(DecisionMade(DecisionKind.EXIT, "", decision.reason))
            with contextlib.suppress(BridgeError):
                await rt.bridge.stop()
            await rt.trials.finish(TrialEndReason.ROBOT_DONE)
            state.session_over = True
            await rt.bus.publish(SessionEnded(f"the robot left the scene: {decision.reason}"))
            state.snapshot_due = True
            return True
        return False

    async def _act(self, decision: ActionDecision) -> bool:
        """Carry out the controller's move and tell it how the move ended."""
        rt = self._rt
        await rt.bus.publish(
            DecisionMade(DecisionKind.ACTION, decision.action.value, decision.reason)
        )
        if decision.action is Action.STOP:
            await rt.bridge.stop()
            return False
        if rt.held or not rt.trials.moving_allowed:
            # A fault, a reconnect or End came while the decision was published: not
            # carried out, and the controller hears that it did not happen.
            rt.controller.feedback(decision.action, MoveResult.STOPPED)
            return True
        try:
            result = await self._execute(decision.action, Mover.CONTROLLER, None)
        except BridgeError:
            # The move did not happen (e-stop, link lost); the controller must not wait
            # for an outcome that never comes.
            rt.controller.feedback(decision.action, MoveResult.STOPPED)
            raise
        rt.controller.feedback(decision.action, result)
        await self._sense()  # the look after the move, before the loop turns
        return False

    async def _sense_if_stale(self) -> None:
        """Standing still, look again every ``idle_s`` (a victim may warm up, IR may change)."""
        frame = self._state.frame
        if frame is None or self._rt.clock() - frame.time >= self._rt.config.idle_s:
            await self._sense()

    async def video(self) -> None:
        """Capture the cameras at ``video_hz`` while a client that shows them is connected
        (nobody watching, nothing is rendered); a failing camera is reported once and tried
        again."""
        rt = self._rt
        period = 1.0 / rt.config.video_hz
        failing = False
        while True:
            started = rt.clock()
            if not any(client.video for client in rt.clients):
                self.unwatched_video_turns += 1
                await asyncio.sleep(period)
                continue
            try:
                video = await rt.bridge.video()
            except Exception as error:  # a camera's trouble must not stop the robot's loop
                if not failing:
                    log.warning("the cameras failed: %s", error)
                    await rt.bus.publish(LinkProblem(f"cameras: {error}"))
                failing = True
                video = None
            else:
                failing = False
            if video is not None:
                await rt.bus.publish(VideoCaptured(video))
            await asyncio.sleep(max(0.0, period - (rt.clock() - started)))

    async def _operator_step(self, command: TeleopCommand) -> None:
        rt, state = self._rt, self._state
        age = rt.clock() - command.received
        limit = rt.config.command_max_age_s
        if age > limit:
            self._disarm_after(command)
            await rt.drop(
                command,
                f"{age * 1000:.0f} ms old when the robot was free (limit {limit * 1000:.0f} ms)",
            )
            return
        if (
            rt.control.holder is not command.client
            or not command.client.connected
            or rt.deadman.client is not command.client
        ):
            await rt.drop(command, "its client no longer drives")
            return
        if not rt.trials.moving_allowed:
            self._disarm_after(command)
            await rt.drop(command, "the trial does not run")
            return
        state.running_command = command
        try:
            result = await self._execute(command.action, Mover.OPERATOR, command.command_id)
        finally:
            state.running_command = None
            self._disarm_after(command)
        rt.controller.learn_from_operator(command.action, result)
        state.last_command_id = command.command_id
        # The look after the move at once: the state that answers the command goes out with
        # the map it changed, without a turn of the loop (other tasks' work) in between.
        await self._sense()

    def _disarm_after(self, command: TeleopCommand) -> None:
        """``command``'s step is over (done, refused or dropped): the deadman stands down
        unless its client has queued the next step, so ``deadman_stops`` counts only stops
        of a robot that was, or was about to be, moving."""
        queued = self._state.command
        deadman = self._rt.deadman
        if deadman.client is command.client and (
            queued is None or queued.client is not command.client
        ):
            deadman.disarm()

    async def _execute(self, action: Action, by: Mover, command_id: int | None) -> MoveResult:
        rt, state = self._rt, self._state
        state.snapshot_due = True
        state.frame_fresh = False
        result = await rt.bridge.execute(action)
        state.counts["moves"] += 1
        if by is Mover.OPERATOR:
            state.counts["operator_moves"] += 1
        pose = state.frame.pose if state.frame is not None else None
        await rt.bus.publish(MoveFinished(action, result, by, pose, command_id))
        if result in _FAILED:
            state.counts["collisions"] += 1
            await rt.bus.publish(Collision(action, result, by, pose))
        return result
