"""The operators' commands: take and release control, drive, answer, tag, mode and weights,
the e-stop, and the acknowledgements that release a held robot.

Each command raises a ``ConsoleError`` when it is refused (``server.api`` turns it into a
reply); who may do what is ``server.control``'s to say, and whether the robot may move at
all is the trial's (``server.runtime.trials``: not before Start, not after End). A command
that can stop the robot stops it before it publishes anything.
"""

from __future__ import annotations

import contextlib
from typing import TYPE_CHECKING

from robot_bridge.errors import BridgeError
from robot_bridge.types import Action
from server.control import Client, Role, require_not_observer
from server.deliberation.decisions import Mode, PromptResponse, Tag
from server.deliberation.errors import AnswerError, DeliberationError
from server.deliberation.exploration import ExplorationWeights
from server.errors import CommandError, PromptError
from server.events import (
    ControlChanged,
    EStopChanged,
    HandedBack,
    MapChanged,
    ModeChanged,
    StopReason,
    VictimTagged,
    WeightsChanged,
)
from server.link_events import FaultAcknowledged, MapChoice, ReconnectConfirmed
from server.runtime.snapshot import map_cells
from server.runtime.types import TeleopCommand

if TYPE_CHECKING:
    from server.runtime.runtime import Runtime

__all__ = ["MOVE_WORDS", "OperatorCommands"]

MOVE_WORDS = {
    Action.FORWARD: "moving forward",
    Action.BACKWARD: "moving back",
    Action.ROTATE_LEFT: "turning left",
    Action.ROTATE_RIGHT: "turning right",
}
"""An operator's step in plain words, as a refusal names it."""

_MODE_WORDS = {Mode.SEMI_AUTO: "semi-autonomous", Mode.AUTONOMOUS: "autonomous"}


class OperatorCommands:
    """What a connected client may ask of the runtime (``runtime.commands``)."""

    def __init__(self, runtime: Runtime) -> None:
        self._rt = runtime
        self._state = runtime.state

    # -- control ------------------------------------------------------------------------------
    async def take_control(self, client: Client) -> None:
        """``client`` takes driving control (an experimenter from anyone)."""
        rt = self._rt
        if rt.control.holder is client:
            return
        previous = rt.control.take(client)
        if previous is not None and rt.deadman.client is previous:
            await rt.deadman_stop(
                StopReason.CONTROL_TAKEN, previous, f"{client.label} took control"
            )
        await rt.bus.publish(
            ControlChanged(client.label, client.role, previous.label if previous else None, "taken")
        )
        self._state.snapshot_due = True

    async def release_control(self, client: Client) -> None:
        """``client`` lets go of control; a step it drives stops now. During a take-over
        the robot does not take the driving back by itself: it waits (``nobody`` drives)
        for another operator to take control, or for ``hand_back``."""
        rt = self._rt
        rt.control.release(client)
        if rt.deadman.client is client:
            await rt.deadman_stop(
                StopReason.RELEASED, client, "the driving client released control"
            )
        self._state.command = None
        await rt.bus.publish(ControlChanged(None, None, client.label, "released"))
        self._state.snapshot_due = True

    # -- driving ------------------------------------------------------------------------------
    async def teleop(self, client: Client, action: Action, command_id: int | None = None) -> None:
        """One operator step (or ``STOP``, carried out at once). Refused unless ``client``
        holds control, the mode lets the operator drive and the e-stop is clear."""
        rt, state = self._rt, self._state
        if action is Action.STOP:
            require_not_observer(client, "drive; use estop to stop", code="observer_cannot_drive")
            state.command = None
            rt.deadman.disarm()
            with contextlib.suppress(BridgeError):
                await rt.bridge.stop()
            state.last_command_id = command_id
            state.snapshot_due = True
            return
        what = MOVE_WORDS.get(action, action.value)
        if not client.role.may_drive:  # an observer hears that it may never drive, first
            rt.control.require(client, what)
        rt.trials.require_moving_allowed(what)
        rt.estop.require_clear(what)
        if not rt.operator_may_drive:
            how = "switch the mode to teleop"
            if rt.mode is Mode.SEMI_AUTO:
                how += " or accept a take-over prompt"
            raise CommandError(
                f"{what} refused: the robot drives itself ({_MODE_WORDS[rt.mode]} mode); "
                f"to drive, {how}",
                code="not_driving_mode",
            )
        rt.control.require(client, what)
        rt.require_may_move(what)
        frame = state.frame
        rt.forward_guard.check(client, action, rt.ahead(), None if frame is None else frame.pose)
        superseded = state.command
        state.command = TeleopCommand(client, action, command_id, rt.clock())
        rt.deadman.arm(client)
        if superseded is not None:
            await rt.drop(superseded, "superseded by a newer command")
        rt.wake()

    async def operator_tag(self, client: Client) -> Tag:
        """The operator tags the cell the robot faces (teleop, or while it drives)."""
        rt = self._rt
        if client.role.may_drive:
            rt.trials.require_moving_allowed("tag")
        rt.control.require(client, "tagging")
        if not rt.operator_may_drive:
            raise CommandError(
                f"tagging refused: the robot tags by itself ({_MODE_WORDS[rt.mode]} mode); "
                "answer its prompts",
                code="not_driving_mode",
            )
        async with rt.lock:
            tag = rt.controller.operator_tag()
        if tag is None:
            raise CommandError(
                "nothing to tag: the robot does not face a cell with a possible victim",
                code="nothing_to_tag",
            )
        self._state.counts["tags"] += 1
        await rt.bus.publish(VictimTagged(tag.cell, tag.p, True))
        self._state.snapshot_due = True
        return tag

    async def hand_back(self, client: Client) -> None:
        """After a take-over, the operator gives the driving back to the robot: a step they
        drive stops, and the robot decides again from where it stands."""
        rt = self._rt
        require_not_observer(
            client, "hand back the driving; an operator does", code="observer_cannot_drive"
        )
        if rt.mode is Mode.TELEOP or not rt.controller.operator_driving:
            why = (
                "in teleop mode the operator always drives: switch the mode to semi-autonomous "
                "to let the robot drive"
                if rt.mode is Mode.TELEOP
                else "the robot drives already (no take-over is under way)"
            )
            raise CommandError(f"nothing to hand back: {why}", code="no_takeover")
        rt.control.require_commander(client, "handing back to the robot")
        if rt.deadman.client is not None:
            await rt.deadman_stop(StopReason.RELEASED, rt.deadman.client, "handed back")
        self._state.command = None
        async with rt.lock:
            resolved = rt.controller.takeover_resolved
            rt.controller.hand_back()
        await rt.bus.publish(HandedBack(client.label, resolved))
        self._state.snapshot_due = True
        rt.wake()

    # -- the controller's questions and settings ------------------------------------------------
    async def answer(self, client: Client, prompt_id: int, response: PromptResponse) -> None:
        """Answer the open prompt, once. ``PromptError`` names what was wrong."""
        rt, state = self._rt, self._state
        if (
            response is PromptResponse.TAKE_CONTROL
            and client.role is Role.EXPERIMENTER
            and rt.control.holder is not client
        ):
            # Whoever accepts a take-over drives: an experimenter answers without control,
            # so they take it (nobody would hold it otherwise).
            await self.take_control(client)
        rt.control.require_commander(client, "answering a prompt")
        async with rt.lock:
            prompt = next((p for p in rt.controller.open_prompts if p.id == prompt_id), None)
            try:
                rt.controller.answer(prompt_id, response)  # the one check of an answer
            except DeliberationError as error:
                code = error.code if isinstance(error, AnswerError) else "bad_answer"
                raise PromptError(str(error), code=code) from error
            state.counts["answers"] += 1
            # Closed under the lock: the loop must not find it gone and call it withdrawn.
            await rt.prompts.close(prompt_id, response, client.label, "answered")
        if response is PromptResponse.TAKE_CONTROL:
            rt.trials.count_handover()
        if response is PromptResponse.TAG and prompt is not None and prompt.cell is not None:
            # The operator confirmed the victim: a tag like any other, counted and published
            # (the controller marked the cell as it took the answer).
            state.counts["tags"] += 1
            await rt.bus.publish(VictimTagged(prompt.cell, prompt.p or 0.5, True))
        await rt.sync_prompt()
        state.snapshot_due = True
        rt.wake()

    async def set_mode(self, client: Client, mode: Mode) -> None:
        """Switch the mode at run time; an armed teleop step stops."""
        rt = self._rt
        rt.control.require_commander(client, "changing the mode")
        previous = rt.mode
        if mode is previous:
            return
        if rt.deadman.client is not None:
            await rt.deadman_stop(
                StopReason.MODE_CHANGED, rt.deadman.client, f"mode → {mode.value}"
            )
        self._state.command = None
        async with rt.lock:
            rt.controller.set_mode(mode)
            rt.mode = mode
        if mode is Mode.TELEOP:
            rt.trials.count_handover()
        await rt.bus.publish(ModeChanged(mode, previous, client.label))
        await rt.sync_prompt()
        self._state.snapshot_due = True
        rt.wake()

    async def set_weights(self, client: Client, weights: ExplorationWeights) -> None:
        """Set the exploration weights w_l, w_p, w_q (eqs. 8–10)."""
        rt = self._rt
        rt.control.require_commander(client, "changing the weights")
        async with rt.lock:
            rt.controller.set_weights(weights)
            rt.weights = weights
        await rt.bus.publish(WeightsChanged(weights.w_l, weights.w_p, weights.w_q, client.label))

    # -- the e-stop and the holds ---------------------------------------------------------------
    async def engage_estop(self, client: Client) -> None:
        """E-stop: the robot stops now and nothing moves until ``reset_estop``."""
        rt = self._rt
        self._state.command = None
        rt.deadman.disarm()
        with contextlib.suppress(BridgeError):
            await rt.bridge.estop()
        if rt.estop.engage(client):
            await rt.bus.publish(EStopChanged(True, client.label))
        self._state.snapshot_due = True

    async def reset_estop(self, client: Client) -> None:
        """Clear the e-stop latch (operators and experimenters only)."""
        rt = self._rt
        if rt.estop.reset(client):
            with contextlib.suppress(BridgeError):
                await rt.bridge.reset()
            await rt.bus.publish(EStopChanged(False, client.label))
        self._state.snapshot_due = True
        rt.wake()

    async def acknowledge_fault(self, client: Client, code: str | None = None) -> None:
        """An operator or experimenter acknowledges the robot's fault ``code`` (``None``:
        all); once none is left, moves are allowed and the controller goes on."""
        rt = self._rt
        cleared = rt.faults.acknowledge(client, code)
        await rt.bus.publish(FaultAcknowledged(tuple(f.code for f in cleared), client.label))
        self._state.snapshot_due = True
        rt.wake()

    async def confirm_reconnect(self, client: Client, map_choice: MapChoice | str) -> None:
        """An operator or experimenter confirms a reconnect: ``keep`` the belief map and
        accept the robot's pose as it reports it now, or ``clear`` it (a fresh controller,
        the open prompt withdrawn). Nothing moves until a fresh command or decision."""
        rt, state = self._rt, self._state
        require_not_observer(
            client,
            "confirm a reconnect; an operator or experimenter does",
            code="observer_cannot_confirm",
        )
        try:
            choice = MapChoice(map_choice)
        except ValueError:
            raise CommandError(
                f"confirm_reconnect map {map_choice!r} is neither 'keep' nor 'clear'",
                code="bad_map_choice",
            ) from None
        if state.reconnect is None:
            raise CommandError("no reconnect waits to be confirmed", code="no_reconnect_pending")
        async with rt.lock:
            if choice is MapChoice.CLEAR:
                await rt.close_prompt(None, "withdrawn: the map was cleared after a reconnect")
                rt.renew_controller()
            state.forget_frame()
            state.reconnect = None
        if choice is MapChoice.CLEAR:
            await rt.bus.publish(MapChanged(map_cells(rt.controller)))
        await rt.bus.publish(ReconnectConfirmed(choice, client.label))
        state.snapshot_due = True
        rt.wake()
