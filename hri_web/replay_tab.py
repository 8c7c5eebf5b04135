"""``ReplayTab``: one browser tab of the replay console, read-only.

Let in by any of the console's tokens (from the link, the cookie or the token panel, as the
live console's tabs are: ``hri_web.access``), it gets the live console's own views
(``TabViews``: map, sensors, IR, status, session, prompt, alert) rendered by the live
console's own code (``TabView``), as an observer would see them, with no control panel:
in its place the timeline. A prompt's buttons are shown disabled, the alert's answers are
hidden; the tab is no client of any runtime, drives nothing and sends no keep-alives.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import viser

from hri_web.access import TokenGate, address_of_connection, token_of_connection
from hri_web.mirror import Changes
from hri_web.panels.control import ControlPanel
from hri_web.replay_panel import TimelinePanel
from hri_web.tab_view import TabView, TabViews
from server.control import Role

if TYPE_CHECKING:
    from hri_web.replay import ReplayConsole

__all__ = ["ReplayTab"]

log = logging.getLogger(__name__)


class ReplayTab(TabView):
    """One tab of ``console`` (see the module's docstring)."""

    def __init__(self, console: ReplayConsole, client: viser.ClientHandle) -> None:
        super().__init__(client, console.mirror, console.rates)
        self.console = console
        self.timeline: TimelinePanel | None = None
        token = token_of_connection(console.server, client)
        role = console.door.tokens.role_of(token) if token else None
        self.gate: TokenGate | None = None
        if role is not None:
            self.admit(Role(role))
        else:
            address = address_of_connection(console.server, client)
            self.gate = TokenGate(
                client, console.door, address, self.admit, wrong=token is not None
            )

    @property
    def label(self) -> str:
        """How the tab names its viewer."""
        return f"watching a replay of session {self.console.source.session.id} (read-only)"

    def admit(self, role: Role) -> None:
        """Let the tab in (whatever ``role``, it watches as an observer): the views, the
        timeline, the whole picture now."""
        with self.lock:
            if self.closed:
                return
            with self.client.atomic():
                self.views = TabViews(
                    self, Role.OBSERVER, self.console.map_spec, self._timeline_panel
                )
                self._render(self.mirror.whole(), first=True)
        log.info("replay tab let in (%s token)", role.value)

    def _timeline_panel(self, gui: viser.GuiApi) -> ControlPanel | None:
        with gui.add_folder("Timeline", order=1):
            self.timeline = TimelinePanel(gui, self.console, duration=self.console.duration)
        return None

    def leave(self) -> None:
        """The tab went away."""
        with self.lock:
            self.closed = True
            self.views = None

    def show_whole(self, picture: Changes) -> None:
        """After a jump on the timeline: ``picture`` replaces everything shown (a prompt
        shown is taken away unless the picture has it too; nothing is notified)."""
        with self.lock:
            views = self.views
            if views is None or self.closed:
                return
            with self.client.atomic():
                if views.prompt.prompt is not None and (
                    picture.prompt_opened is None
                    or picture.prompt_opened.id != views.prompt.prompt.id
                ):
                    views.prompt.close()
                    views.map.apply_prompt(None)
                # The picture's state replaces the one shown, even where it has none yet.
                views.snapshot = picture.snapshot
                self._backlog = Changes()
                self._render(picture, first=True)

    def show_timeline(
        self, t: float, *, playing: bool, speed: float, last_event: str | None
    ) -> None:
        """Show where the replay stands."""
        with self.lock:
            if self.timeline is not None and self.views is not None and not self.closed:
                self.timeline.apply(t, playing=playing, speed=speed, last_event=last_event)
