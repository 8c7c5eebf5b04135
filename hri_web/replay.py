"""``ReplayConsole``: the viser console on a recorded session, read-only, with a timeline.

``hri-console replay ID`` (and the landing page's Replay entry) start one. It is the live
console's front (viser behind the same gate: ``Host`` check, tokens, TLS, frame caps) and
the live console's picture (a ``ConsoleMirror`` shown by the live console's own rendering,
``hri_web.tab_view.TabView``), fed not by a runtime's bus but by a player thread that reads
the recording (``server.recording.replay.ReplaySource``):

- playing, each turn it folds the events published between the last position and the
  ``Playhead``'s new one into the mirror, in order, as the live console's pump would have;
- after a seek or a step it builds the picture at the new position at once
  (``ReplaySource.state_at``: the last state, the map, the open prompt, the sensors, the
  trail, the cloud) and shows it whole in every tab;
- then it renders what changed in every tab and shows the timeline.

Every tab watches the same timeline: whoever plays, pauses or seeks moves it for all.
Nothing here reaches a robot; there is no runtime.
"""

from __future__ import annotations

import logging
import secrets
import threading
import time
from collections.abc import Callable

import viser

from hri_web.console import ConsoleRates
from hri_web.gate import GateLimits, ViserGate, tls_context
from hri_web.mirror import ConsoleMirror
from hri_web.replay_tab import ReplayTab
from hri_web.upstream import viser_behind_gate
from robot_bridge.types import Heading, MapSpec, Pose
from server.api.gate import FrontDoor, origin_allowed
from server.errors import ConsoleError
from server.events import Event, FrameSensed, PromptOpened, VideoCaptured
from server.recording.playhead import Playhead
from server.recording.replay import ReplaySource

__all__ = ["ReplayConsole"]

log = logging.getLogger(__name__)

PAUSED_TICK_S = 0.25
"""How often the player looks for a command while paused (a command wakes it at once)."""


class ReplayConsole:
    """The replay of ``source``, served on the address ``door``'s settings name (``port``
    to choose another; 0: one the OS picks) to the holders of ``door``'s tokens; the
    timeline runs on ``clock``."""

    def __init__(
        self,
        source: ReplaySource,
        door: FrontDoor,
        *,
        port: int | None = None,
        rates: ConsoleRates | None = None,
        limits: GateLimits | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        settings = door.settings
        self.source = source
        self.door = door
        self.host = settings.host
        self.requested_port = settings.viser_port if port is None else port
        self.rates = rates or ConsoleRates()
        self.limits = limits or GateLimits()
        self.duration = source.duration
        # The map's extent is what the tabs need of a MapSpec; the start pose is not shown.
        self.map_spec = MapSpec(source.width, source.height, source.cell_m, Pose(0, 0, Heading.N))
        self.mirror = ConsoleMirror(
            source.width, source.height, source.cell_m, points_every_s=self.rates.points_every_s
        )
        self.playhead = Playhead(source.duration, clock=clock)
        self._lock = threading.Lock()
        self._jump = True
        """The next turn shows the picture at the playhead whole (a seek, a step, the start)."""
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._shown = 0.0
        self.tabs: dict[int, ReplayTab] = {}
        self._tabs_lock = threading.Lock()
        self._server: viser.ViserServer | None = None
        self._gate: ViserGate | None = None
        self._player: threading.Thread | None = None
        self.turns = 0
        row = source.session
        where = f"scene {row.scene}, start {row.start}" if row.scene is not None else "a robot"
        self.name = f"Replay of session {row.id}: {where} ({row.driver}, {row.mode})"

    # -- life ---------------------------------------------------------------------------------
    @property
    def server(self) -> viser.ViserServer:
        """The viser server (after ``start``)."""
        assert self._server is not None, "the replay console is not started"
        return self._server

    @property
    def port(self) -> int:
        """The console's public port (after ``start``)."""
        assert self._gate is not None, "the replay console is not started"
        return self._gate.port

    def start(self) -> None:
        """Bind viser and the gate, start the player (``OSError`` when the port is taken)."""
        secret = secrets.token_urlsafe(32)
        server = viser_behind_gate(secret, port=0, label="USAR HRI replay", verbose=False)
        gate = ViserGate(
            host=self.host,
            port=self.requested_port,
            upstream_port=server.get_port(),
            door=self.door,
            origin_allowed=self._origin_allowed,
            keepalive=lambda _nonce: False,  # no tab of a replay drives: none keeps alive
            limits=self.limits,
            tls=tls_context(self.door.settings),
            secret=secret,
        )
        try:
            gate.start()
        except OSError as error:
            server.stop()
            raise OSError(
                f"the replay console's port {self.requested_port} on {self.host} is taken "
                f"({error}); free it or pass --port with another one (0: any free port)"
            ) from error
        self._server, self._gate = server, gate
        server.gui.configure_theme(
            control_width="large", show_share_button=False, show_logo=False, dark_mode=False
        )
        server.gui.set_panel_label("USAR HRI replay")
        server.on_client_connect(self._connected)
        server.on_client_disconnect(self._disconnected)
        self._player = threading.Thread(target=self._play, name="replay-player", daemon=True)
        self._player.start()

    def close(self) -> None:
        """Stop the player, the gate and viser, and let go of the recording."""
        self._stop.set()
        self._wake.set()
        if self._player is not None:
            self._player.join(5.0)
        if self._gate is not None:
            self._gate.stop()
        if self._server is not None:
            self._server.stop()
        self.source.close()

    def _origin_allowed(self, origin: str | None, host: str | None) -> bool:
        """A page may open the WebSocket if it is the console's own (the same host and
        port) or listed in ``allowed_origins``; a program (no ``Origin``) may."""
        return origin_allowed(origin, host, self.door.settings)

    # -- tabs -----------------------------------------------------------------------------------
    def _connected(self, client: viser.ClientHandle) -> None:
        tab = ReplayTab(self, client)
        with self._tabs_lock:
            self.tabs[client.client_id] = tab

    def _disconnected(self, client: viser.ClientHandle) -> None:
        with self._tabs_lock:
            tab = self.tabs.pop(client.client_id, None)
        if tab is not None:
            tab.leave()

    def admitted(self) -> list[ReplayTab]:
        """The tabs that are let in now."""
        with self._tabs_lock:
            return [t for t in self.tabs.values() if t.admitted]

    # -- the timeline (any thread: the tabs' callbacks, the tests) ------------------------------
    def play(self) -> None:
        """Play from where the timeline stands."""
        with self._lock:
            self.playhead.play()
        self._wake.set()

    def pause(self) -> None:
        """Pause where it stands."""
        with self._lock:
            self.playhead.pause()
        self._wake.set()

    def seek(self, t: float) -> None:
        """Stand at ``t`` seconds into the session."""
        with self._lock:
            self.playhead.seek(t)
            self._jump = True
        self._wake.set()

    def set_speed(self, speed: float) -> None:
        """Play at ``speed`` × (0.5 to 8; ``ValueError`` otherwise)."""
        with self._lock:
            self.playhead.set_speed(speed)
        self._wake.set()

    def step(self, direction: int) -> bool:
        """Pause at the next (``direction`` > 0) or previous event that is not telemetry;
        whether there was one."""
        with self._lock:
            here = self.playhead.position
            there = (
                self.source.next_step(here) if direction > 0 else self.source.previous_step(here)
            )
            if there is None:
                return False
            self.playhead.pause()
            self.playhead.seek(there)
            self._jump = True
        self._wake.set()
        return True

    # -- the player thread ----------------------------------------------------------------------
    def _play(self) -> None:
        period = 1.0 / self.rates.video_hz
        while not self._stop.is_set():
            started = time.monotonic()
            with self._lock:
                position = self.playhead.position
                playing, speed = self.playhead.playing, self.playhead.speed
                jump, self._jump = self._jump, False
            try:
                self._turn(position, jump=jump)
            except ConsoleError as error:  # a recording that cannot be read: say so, pause
                log.error("%s", error)
                self.pause()
                for tab in self.admitted():
                    tab.notify("Replay stopped", str(error), "red")
            last = self.source.last_event(position)
            shown = None if last is None else f"#{last.seq} {last.kind}"
            for tab in self.admitted():
                try:
                    tab.show_timeline(position, playing=playing, speed=speed, last_event=shown)
                except Exception:  # one tab's trouble must not blind the others
                    log.exception("the timeline of a replay tab failed")
            self.turns += 1
            every = period if playing else PAUSED_TICK_S
            self._wake.wait(max(0.0, every - (time.monotonic() - started)))
            self._wake.clear()

    def _turn(self, position: float, *, jump: bool) -> None:
        """Bring the picture to ``position`` and render it in every tab."""
        mirror, source = self.mirror, self.source
        if jump or position < self._shown:
            self._jump_to(position)
        elif position > self._shown:
            for event in source.events_between(self._shown, position):
                mirror.apply(event, points=lambda: source.points_at(position))
        self._shown = position
        # The session panel's timer counts from the start of the session to the position.
        mirror.session_started = time.monotonic() - position
        mirror.session_name = self.name
        changes = mirror.take()
        for tab in self.admitted():
            try:
                tab.render(changes)
            except Exception:
                log.exception("rendering a replay tab failed")

    def _jump_to(self, position: float) -> None:
        """The picture at ``position``, whole, in the mirror and in every tab."""
        state = self.source.state_at(position)
        mirror = self.mirror
        mirror.reset(
            self.source.width,
            self.source.height,
            self.source.cell_m,
            state.grid,
            trail=state.trail,
            points=state.points,
        )
        seq, at = state.seq or 0, self.source.start_time + state.t
        if state.snapshot is not None:
            mirror.apply(Event(seq, at, state.snapshot))
        if state.prompt is not None:
            mirror.apply(Event(seq, at, PromptOpened(state.prompt)))
        if state.frame is not None:
            mirror.apply(Event(seq, at, FrameSensed(state.frame)))
        if state.video is not None:
            mirror.apply(Event(seq, at, VideoCaptured(state.video)))
        mirror.session_started = time.monotonic() - position
        mirror.session_name = self.name
        mirror.take()  # the tabs get the whole picture instead
        whole = mirror.whole()
        for tab in self.admitted():
            try:
                tab.show_whole(whole)
            except Exception:
                log.exception("showing a replay tab the picture failed")
