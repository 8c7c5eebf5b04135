"""What one admitted tab of the viser console shows (``TabViews``) and how the changes of a
``ConsoleMirror`` are rendered in it (``TabView``): shared by the live console's tabs
(``hri_web.session.ConsoleSession``, which also commands the robot) and a replay's read-only
ones (``hri_web.replay_tab.ReplayTab``).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, cast

import viser
from viser._messages import RunJavascriptMessage

from hri_web.mirror import Changes, ConsoleMirror
from hri_web.panels.control import ControlPanel
from hri_web.panels.driving import DrivingBanner, you_drive
from hri_web.panels.map import MapView, legend_html
from hri_web.panels.map_controls import AheadPanel, MapControls
from hri_web.panels.prompt_banner import WITHDRAWN
from hri_web.panels.prompts import PromptPanel
from hri_web.panels.sensors import IrPanel, SensorPanel
from hri_web.panels.session import AlertPanel, SessionPanel, StatusPanel
from hri_web.panels.trial import TrialPanel
from hri_web.text import markdown_text
from robot_bridge.types import MapSpec
from server.control import Role
from server.events import StateSnapshot

if TYPE_CHECKING:
    from hri_web.console import ConsoleRates

__all__ = ["VIEW_ONLY_TEXT", "TabView", "TabViews"]

VIEW_ONLY_TEXT = "**View only**: drive, answer and stop from the page around this view."
"""What a view-only tab (``/view``, embedded in the teleop page) says in place of who it is."""


class TabViews:
    """Everything one admitted tab shows; ``controls`` puts the panel that commands the
    robot in its place (the live console's; a replay has a timeline there instead). A
    ``view_only`` tab (embedded in a page that drives) shows no driving banner of its own."""

    def __init__(
        self,
        tab: TabView,
        role: Role,
        scene: MapSpec,
        controls: Callable[[viser.GuiApi], ControlPanel | None],
        *,
        view_only: bool = False,
    ) -> None:
        client, rates = tab.client, tab.rates
        gui = client.gui
        gui.main_panel.dock_right()
        gui.main_panel.set_width(rates.panel_width)
        # Who drives, first of all (red while the e-stop is latched), then a robot fault or
        # a reconnect.
        self.driving = DrivingBanner(gui, shown=not view_only)
        self.alert = AlertPanel(gui, tab, may_answer=role.may_drive)
        # Then the trial: why the robot stands still before Start, and the summary after End.
        self.trial = TrialPanel(gui, tab, may_run=role.may_drive, order=0.5)
        self.prompt = PromptPanel(
            gui,
            tab.answer,
            may_answer=role.may_drive,
            notify=tab.notify,
            run_js=tab.run_js,
            buttons=not view_only,
        )
        self.ahead = AheadPanel(gui, order=0.7)
        if view_only:
            gui.add_markdown(VIEW_ONLY_TEXT)
        else:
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
        # Top-down, the whole map between the side panels (``MapControls.fit``).
        with gui.add_folder("Map", order=1.5):
            self.map_controls = MapControls(
                gui,
                client,
                self.map,
                tab.send_to_cell,
                may_send=role.may_drive and tab.sends_waypoints,
            )
        self.snapshot: StateSnapshot | None = None


class TabView:
    """One browser tab's views and how the changes of a ``ConsoleMirror`` are shown in
    them: the live console's tabs (``ConsoleSession``) and a replay's
    (``hri_web.replay_tab.ReplayTab``) are each one. ``answer``, ``acknowledge_fault`` and
    ``confirm_reconnect`` are what the views' buttons call."""

    sends_waypoints = False
    """Whether the map offers "Send robot to a cell" (``send_to_cell``)."""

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

    def send_to_cell(self, cell: tuple[int, int] | None) -> bool:
        """Send the robot to a cell picked on the map (here: never)."""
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
            prompt_id, words, by = changes.prompt_closed
            what = f"{words} ({by})" if by and words != WITHDRAWN else words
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
            views.map_controls.follow_robot()
        views.driving.apply(snapshot, self.label)
        views.ahead.apply(snapshot)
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
