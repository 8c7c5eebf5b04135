"""``ConsoleSession``: one browser tab of the viser console.

Until it presents a token the tab sees the token prompt only. Once let in, it is a client
of the runtime like a WebSocket one, with the rights of its token's role, and gets its own
3-D map and panels (every element client-scoped). Like a WebSocket client it must be heard
while it drives: its page is given a keep-alive script (``hri_web.keepalive.KEEPALIVE_JS``) that
runs on the page's own thread, so a frozen tab falls silent and the deadman stops the step
it drives within ``deadman_s``. When the tab goes away the runtime hears it: a step it
drives stops at once and the control it held is free.

What a tab shows and how it renders the mirror's changes (``TabView``, ``TabViews``) is
shared with the replay's read-only tabs (``hri_web.replay_tab``).
"""

from __future__ import annotations

import json
import logging
import secrets
import threading
import time
from collections.abc import Callable, Coroutine
from typing import TYPE_CHECKING, Any, cast

import viser
from viser._messages import RunJavascriptMessage

from hri_web.access import TokenGate, address_of_connection, token_of_connection
from hri_web.keepalive import KEEPALIVE_JS, KEEPALIVE_PATH
from hri_web.mirror import Changes, ConsoleMirror
from hri_web.panels.control import ControlPanel
from hri_web.panels.driving import DrivingBanner, you_drive
from hri_web.panels.map import MapView, legend_html
from hri_web.panels.prompts import PromptPanel
from hri_web.panels.sensors import IrPanel, SensorPanel
from hri_web.panels.session import AlertPanel, SessionPanel, StatusPanel
from hri_web.panels.trial import TrialPanel
from hri_web.text import markdown_text
from robot_bridge.types import Action, MapSpec
from server.control import Client, Role
from server.deliberation.decisions import Mode, PromptResponse
from server.deliberation.exploration import ExplorationWeights
from server.events import StateSnapshot
from server.runtime.commands import MOVE_WORDS

if TYPE_CHECKING:
    from hri_web.console import ConsoleRates, ViserConsole

__all__ = ["ConsoleSession", "TabView", "TabViews"]

log = logging.getLogger(__name__)


class TabViews:
    """Everything one admitted tab shows; ``controls`` puts the panel that commands the
    robot in its place (the live console's; a replay has a timeline there instead)."""

    def __init__(
        self,
        tab: TabView,
        role: Role,
        scene: MapSpec,
        controls: Callable[[viser.GuiApi], ControlPanel | None],
    ) -> None:
        client, rates = tab.client, tab.rates
        gui = client.gui
        gui.main_panel.dock_right()
        gui.main_panel.set_width(rates.panel_width)
        # Who drives, first of all (red while the e-stop is latched), then a robot fault or
        # a reconnect.
        self.driving = DrivingBanner(gui)
        self.alert = AlertPanel(gui, tab, may_answer=role.may_drive)
        # Then the trial: why the robot stands still before Start, and the summary after End.
        self.trial = TrialPanel(gui, tab, may_run=role.may_drive, order=0.5)
        self.prompt = PromptPanel(
            gui, tab.answer, may_answer=role.may_drive, notify=tab.notify, run_js=tab.run_js
        )
        gui.add_markdown(f"You are **{markdown_text(tab.label)}**")
        self.control = controls(gui)
        with gui.add_folder("Status", order=2):
            self.status = StatusPanel(gui)
        with gui.add_folder("IR proximity", order=3):
            self.ir = IrPanel(gui)
        with gui.add_folder("Session", order=4):
            self.session = SessionPanel(gui)
        with gui.add_folder("Map legend", order=5):
            gui.add_html(legend_html())
        self.sensor_panel = gui.add_panel()
        with self.sensor_panel.add_tab("Sensors", viser.Icon.CAMERA):
            self.sensors = SensorPanel(gui, jpeg_quality=rates.jpeg_quality)
        self.sensor_panel.dock_left()
        self.sensor_panel.set_width(rates.sensor_width)
        self.map = MapView(client.scene, scene.width, scene.height, scene.cell_m)
        # From the south, high enough that the whole map fits between the side panels.
        cx, cy = scene.width * scene.cell_m / 2, scene.height * scene.cell_m / 2
        extent = max(scene.width, scene.height) * scene.cell_m
        client.camera.position = (cx, cy - 0.8 * extent, 1.45 * extent)
        client.camera.look_at = (cx, cy, 0.0)
        self.snapshot: StateSnapshot | None = None


class TabView:
    """One browser tab's views and how the changes of a ``ConsoleMirror`` are shown in
    them: the live console's tabs (``ConsoleSession``) and a replay's
    (``hri_web.replay_tab.ReplayTab``) are each one. ``answer``, ``acknowledge_fault`` and
    ``confirm_reconnect`` are what the views' buttons call."""

    def __init__(
        self, client: viser.ClientHandle, mirror: ConsoleMirror, rates: ConsoleRates
    ) -> None:
        self.client = client
        self.mirror = mirror
        self.rates = rates
        self.views: TabViews | None = None
        self.closed = False
        self.lock = threading.Lock()
        self.renders = 0
        self._backlog = Changes()
        self._scene_at = 0.0
        self._place: tuple[float, float, float] | None = None

    @property
    def label(self) -> str:
        """Who this tab is, as its views name it."""
        return "viewer"

    @property
    def admitted(self) -> bool:
        """Whether the tab was let in and shows the console."""
        return self.views is not None

    def answer(self, prompt_id: int, response: str) -> bool:
        """Answer a prompt (a tab that may not: never)."""
        return False

    def acknowledge_fault(self) -> bool:
        """Acknowledge every active robot fault (a tab that may not: never)."""
        return False

    def confirm_reconnect(self, map_choice: str) -> bool:
        """After a reconnect: ``keep`` the belief map or ``clear`` it (here: never)."""
        return False

    def start_trial(self) -> bool:
        """Press Start (a tab that may not: never)."""
        return False

    def end_trial(self) -> bool:
        """Press End (here: never)."""
        return False

    def new_trial(self) -> bool:
        """A new trial on the same scene (here: never)."""
        return False

    # -- rendering (the console's render thread) ----------------------------------------------
    def render(self, changes: Changes) -> None:
        """Show what changed."""
        with self.lock:
            if self.views is None or self.closed:
                return
            self._render(changes, first=False)

    def _render(self, changes: Changes, *, first: bool) -> None:
        views = self.views
        assert views is not None
        mirror = self.mirror
        # The 3-D map is shown at most ``scene_hz`` times a second, the panels at every
        # render: each update of the scene costs the browser a redraw of the whole map
        # (costly without a GPU), and it must not starve the video. Until then the map's
        # changes wait here, merged.
        backlog = self._backlog
        if changes.full_map is not None:
            backlog.full_map, backlog.cells = changes.full_map, {}
        backlog.cells.update(changes.cells)
        if changes.trail is not None:
            backlog.trail = changes.trail
        if changes.points is not None:
            backlog.points = changes.points
        if changes.video is not None:
            self._place = changes.video.place
        now = time.monotonic()
        scene_due = first or now - self._scene_at >= 1.0 / self.rates.scene_hz
        if scene_due:
            self._scene_at = now
            self._backlog = Changes()
            if backlog.full_map is not None:
                views.map.apply_grid(backlog.full_map)
            if backlog.cells:
                views.map.apply_cells(backlog.cells)
            if backlog.trail is not None:
                views.map.apply_trail(backlog.trail)
            if backlog.points is not None:
                views.map.apply_points(backlog.points)
        if changes.prompt_closed is not None:
            prompt_id, response, by = changes.prompt_closed
            what = f"answered {response} by {by}" if response else "withdrawn"
            self.notify(f"Prompt {prompt_id} closed", what, "gray")
        shown = views.prompt.prompt
        views.prompt.render(*mirror.prompt_queue(), first=first, escalated=changes.escalated)
        if views.prompt.prompt is not shown:
            views.map.apply_prompt(views.prompt.prompt)
        snapshot = changes.snapshot or views.snapshot
        if changes.snapshot is not None:
            views.snapshot = changes.snapshot
            if views.control is not None:
                you = changes.snapshot.holder == self.label
                views.control.apply(
                    changes.snapshot, you, drives=you_drive(changes.snapshot, self.label)
                )
        if changes.weights is not None and views.control is not None:
            views.control.apply_weights(*changes.weights)
        frame = changes.frame or mirror.frame
        if changes.frame is not None:
            views.sensors.apply_frame(changes.frame)
            views.ir.apply_frame(changes.frame)
        if changes.video is not None:
            views.sensors.apply_video(changes.video)
        if scene_due:
            # The newest of each: victims and direction, the pose after the last move, and
            # the robot part-way through the move under way (from the video).
            if snapshot is not None:
                views.map.apply_snapshot(snapshot)
            if frame is not None:
                views.map.apply_pose(frame.pose)
            views.map.apply_place(self._place)
        views.driving.apply(snapshot, self.label)
        views.alert.apply(snapshot)
        views.trial.apply(snapshot)
        views.status.apply(snapshot, frame, self.label)
        views.session.apply(snapshot, mirror.session_started, mirror.session_name)
        for notice in changes.notices:
            self.notify(notice.title, notice.body, notice.color)
        self.renders += 1

    def run_js(self, source: str) -> None:
        """Run ``source`` in this tab's page (viser's GUI sends the same message for plotly)."""
        self.client._websock_connection.queue_message(RunJavascriptMessage(source=source))

    def notify(self, title: str, body: str, color: str = "blue") -> Any:
        """A passing message to this tab only; its handle (``remove()`` takes it away)."""
        return self.client.add_notification(
            title,
            body,
            color=cast(Any, color),
            auto_close_seconds=4.0,
        )


class ConsoleSession(TabView):
    """One browser tab (see the module's docstring)."""

    def __init__(self, console: ViserConsole, client: viser.ClientHandle) -> None:
        super().__init__(client, console.mirror, console.rates)
        self.console = console
        self.role: Role | None = None
        self.runtime_client: Client | None = None
        self.nonce = secrets.token_urlsafe(16)
        """Names this tab's keep-alives (the gate hears them)."""
        token = token_of_connection(console.server, client)
        role = console.door.tokens.role_of(token) if token else None
        self.gate: TokenGate | None = None
        if role is not None:
            self.admit(Role(role))
        else:
            address = address_of_connection(console.server, client)
            self.gate = TokenGate(
                client, console.door, address, self.admit, wrong=token is not None, ask_name=True
            )

    @property
    def label(self) -> str:
        """The runtime's name for this tab (``Operator``, ``Observer 2``, a typed name)."""
        return self.runtime_client.label if self.runtime_client else "viser (no token)"

    def admit(self, role: Role, name: str | None = None) -> None:
        """Let the tab in with ``role`` (and the ``name`` typed at the token prompt): a
        runtime client, its views, the whole picture."""
        runtime = self.console.runtime

        async def connect() -> Client:
            return runtime.connect(name, role, keepalive=True, video=True)

        self.role = role
        self.runtime_client = self.console.commands.call(connect)
        self.console.register_keepalive(self)
        every_ms = max(50, round(runtime.config.keepalive_s * 1000))
        source = KEEPALIVE_JS % {
            "nonce": json.dumps(self.nonce),
            "every_ms": every_ms,
            "path": KEEPALIVE_PATH,
        }
        # viser has no public call for this; its GUI sends the same message for plotly.
        self.client._websock_connection.queue_message(RunJavascriptMessage(source=source))
        with self.lock:
            if self.closed:
                return
            with self.client.atomic():
                self.views = TabViews(self, role, runtime.map_spec, self._controls)
                self._render(self.console.mirror.whole(), first=True)
        log.info("viser tab %s let in", self.label)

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
