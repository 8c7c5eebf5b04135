"""``ConsoleSession``: one browser tab of the viser console.

Until it presents a token the tab sees the token prompt only. Once let in, it is a client
of the runtime like a WebSocket one, with the rights of its token's role, and gets its own
3-D map and panels (every element client-scoped). Like a WebSocket client it must be heard
while it drives: its page is given a keep-alive script (``hri_web.keepalive.KEEPALIVE_JS``) that
runs on the page's own thread, so a frozen tab falls silent and the deadman stops the step
it drives within ``deadman_s``. When the tab goes away the runtime hears it: a step it
drives stops at once and the control it held is free.

What a tab shows and how it renders the mirror's changes (``TabView``, ``TabViews``) is in
``hri_web.tab_view``, shared with the replay's read-only tabs (``hri_web.replay_tab``).
"""

from __future__ import annotations

import json
import logging
import secrets
from collections.abc import Callable, Coroutine
from typing import TYPE_CHECKING, Any

import viser
from viser._messages import RunJavascriptMessage

from hri_web.access import (
    TokenGate,
    address_of_connection,
    path_of_connection,
    token_of_connection,
)
from hri_web.keepalive import KEEPALIVE_JS, KEEPALIVE_PATH
from hri_web.panels.control import ControlPanel
from hri_web.tab_view import TabView, TabViews
from hri_web.viser_page import is_view_path
from robot_bridge.types import Action
from server.control import Client, Role
from server.deliberation.decisions import Mode, PromptResponse
from server.deliberation.exploration import ExplorationWeights
from server.runtime.commands import MOVE_WORDS

if TYPE_CHECKING:
    from hri_web.console import ViserConsole

__all__ = ["ConsoleSession"]

log = logging.getLogger(__name__)

VIEW_NAME = "3-D view"
"""The runtime's name for a view-only tab (``Observer`` rights, whatever its token)."""


class ConsoleSession(TabView):
    """One browser tab (see the module's docstring)."""

    def __init__(self, console: ViserConsole, client: viser.ClientHandle) -> None:
        super().__init__(client, console.mirror, console.rates)
        self.console = console
        self.role: Role | None = None
        self.runtime_client: Client | None = None
        self.nonce = secrets.token_urlsafe(16)
        """Names this tab's keep-alives (the gate hears them)."""
        self.view_only = is_view_path(path_of_connection(console.server, client))
        """Opened as ``/view`` (the teleop page embeds it): a view that drives nothing."""
        token = token_of_connection(console.server, client)
        role = console.door.tokens.role_of(token) if token else None
        self.gate: TokenGate | None = None
        if role is not None:
            self.admit(Role(role))
        else:
            address = address_of_connection(console.server, client)
            self.gate = TokenGate(
                client,
                console.door,
                address,
                self.admit,
                wrong=token is not None,
                ask_name=not self.view_only,
            )

    @property
    def label(self) -> str:
        """The runtime's name for this tab (``Operator``, ``Observer 2``, a typed name)."""
        return self.runtime_client.label if self.runtime_client else "viser (no token)"

    def admit(self, role: Role, name: str | None = None) -> None:
        """Let the tab in with ``role`` (and the ``name`` typed at the token prompt): a
        runtime client, its views, the whole picture. A view-only tab is an observer
        whatever its token (``VIEW_NAME``): it never holds nor asks for control, answers
        nothing, and shows no control panel."""
        runtime = self.console.runtime
        if self.view_only:
            role, name = Role.OBSERVER, VIEW_NAME

        async def connect() -> Client:
            return runtime.connect(name, role, keepalive=not self.view_only, video=True)

        self.role = role
        self.runtime_client = self.console.commands.call(connect)
        if not self.view_only:  # a tab that may drive must be heard while it lives
            self.console.register_keepalive(self)
            every_ms = max(50, round(runtime.config.keepalive_s * 1000))
            source = KEEPALIVE_JS % {
                "nonce": json.dumps(self.nonce),
                "every_ms": every_ms,
                "path": KEEPALIVE_PATH,
            }
            # viser has no public call for this; its GUI sends the same message for plotly.
            self.client._websock_connection.queue_message(RunJavascriptMessage(source=source))
        controls = self._no_controls if self.view_only else self._controls
        with self.lock:
            if self.closed:
                return
            with self.client.atomic():
                self.views = TabViews(
                    self, role, runtime.map_spec, controls, view_only=self.view_only
                )
                self._render(self.console.mirror.whole(), first=True)
        log.info("viser tab %s let in%s", self.label, " (view only)" if self.view_only else "")

    @staticmethod
    def _no_controls(_gui: viser.GuiApi) -> None:
        return None

    def _controls(self, gui: viser.GuiApi) -> ControlPanel:
        assert self.role is not None
        runtime = self.console.runtime
        with gui.add_folder("Control", order=1):
            weights = runtime.weights
            return ControlPanel(
                gui,
                self,
                may_drive=self.role.may_drive,
                mode=runtime.mode.value,
                weights=(weights.w_l, weights.w_p, weights.w_q),
            )

    def leave(self) -> None:
        """The tab went away: the runtime hears it (the robot stops if this tab drove)."""
        with self.lock:
            self.closed = True
            self.views = None
        client = self.runtime_client
        if client is not None:
            runtime = self.console.runtime

            async def disconnect() -> None:
                await runtime.disconnect(client)

            self.console.commands.submit(disconnect)

    # -- commands (viser's callback threads) ---------------------------------------------------
    def _command(self, what: str, make: Callable[[Client], Coroutine[Any, Any, Any]]) -> bool:
        client = self.runtime_client
        if client is None:
            return False
        return self.console.commands.run(
            what, lambda: make(client), lambda t, d: self.notify(t, d, "red")
        )

    def take_control(self) -> bool:
        """Take driving control."""
        return self._command("Take control", self.console.runtime.commands.take_control)

    def release_control(self) -> bool:
        """Let go of driving control (a step under way stops)."""
        return self._command("Release control", self.console.runtime.commands.release_control)

    def hand_back(self) -> bool:
        """After a take-over: give the driving back to the robot."""
        return self._command("Hand back to robot", self.console.runtime.commands.hand_back)

    def teleop(self, action: str) -> bool:
        """One step, or stop now (a refusal says why, in plain words)."""
        runtime = self.console.runtime
        chosen = Action(action)
        what = MOVE_WORDS.get(chosen, "Stop").capitalize()
        return self._command(what, lambda c: runtime.commands.teleop(c, chosen))

    def tag(self) -> bool:
        """Tag a victim in the cell ahead (when the operator drives)."""
        return self._command("Tag", self.console.runtime.commands.operator_tag)

    def estop(self) -> bool:
        """E-stop, latched."""
        return self._command("E-STOP", self.console.runtime.commands.engage_estop)

    def reset_estop(self) -> bool:
        """Clear the e-stop latch."""
        return self._command("Reset e-stop", self.console.runtime.commands.reset_estop)

    def acknowledge_fault(self) -> bool:
        """Acknowledge every active robot fault."""
        runtime = self.console.runtime
        return self._command("Acknowledge fault", lambda c: runtime.commands.acknowledge_fault(c))

    def confirm_reconnect(self, map_choice: str) -> bool:
        """After a reconnect: ``keep`` the belief map or ``clear`` it."""
        runtime = self.console.runtime
        return self._command(
            f"Reconnect ({map_choice} the map)",
            lambda c: runtime.commands.confirm_reconnect(c, map_choice),
        )

    sends_waypoints = True

    def send_to_cell(self, cell: tuple[int, int] | None) -> bool:
        """Send the robot to ``cell`` next (picked on the map): the runtime's waypoint, with
        its checks; a refusal says why. Takes driving control when nobody holds it."""
        if cell is None:
            self.notify(
                "Not on the map",
                'That click was not on a cell of the map. Press "Send robot to a cell" and '
                "click a cell.",
                "orange",
            )
            return False
        runtime = self.console.runtime

        async def send(client: Client) -> int:
            if client.role.may_drive and runtime.control.holder is None:
                await runtime.commands.take_control(client)
            return await runtime.waypoints.set(client, cell)

        sent = self._command(f"Send to cell ({cell[0]}, {cell[1]})", send)
        if sent:
            self.notify("Waypoint", f"The robot goes to cell ({cell[0]}, {cell[1]}) next.", "green")
        return sent

    def start_trial(self) -> bool:
        """Press Start: the robot may move and the trial clock runs."""
        return self._command("Start", self.console.runtime.trials.start)

    def end_trial(self) -> bool:
        """Press End: the robot stops and the summary is shown."""
        return self._command("End", self.console.runtime.trials.end)

    def new_trial(self) -> bool:
        """The same scene and start again: a new session, waiting for Start."""
        return self._command("New trial", self.console.runtime.sessions.reset_scene)

    def set_mode(self, mode: str) -> bool:
        """Switch the mode."""
        runtime = self.console.runtime
        chosen = Mode(mode)
        return self._command("Mode", lambda c: runtime.commands.set_mode(c, chosen))

    def set_weights(self, w_l: float, w_p: float, w_q: float) -> bool:
        """Set the exploration weights."""
        runtime = self.console.runtime
        weights = ExplorationWeights(w_l, w_p, w_q)
        return self._command("Weights", lambda c: runtime.commands.set_weights(c, weights))

    def answer(self, prompt_id: int, response: str) -> bool:
        """Answer a prompt once. Answering needs driving control, as on the WebSocket: a
        tab takes it when nobody holds it (``take_control`` takes it in any case)."""
        runtime = self.console.runtime
        chosen = PromptResponse(response)

        async def send(client: Client) -> None:
            holder = runtime.control.holder
            free = holder is None or chosen is PromptResponse.TAKE_CONTROL
            if client.role.may_drive and holder is not client and free:
                await runtime.commands.take_control(client)
            await runtime.commands.answer(client, prompt_id, chosen)

        return self._command(f"Answer to prompt {prompt_id}", send)
