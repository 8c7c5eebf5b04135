"""``ViserConsole``: the operator's 3-D console, one per backend, on its own port.

Started by ``hri-console serve`` beside the FastAPI app (a companion of its lifespan). It
binds 127.0.0.1 by default, like the backend, and never asks viser for a share link. Three
parts, three threads of control:

- the *pump*, a task on the runtime's asyncio loop, subscribes to the event bus as a viewer
  (latest-value-wins) and folds every event into the ``ConsoleMirror``;
- the *render thread* takes what changed from the mirror at most ``ConsoleRates.video_hz``
  times a second and shows it in every admitted tab (``ConsoleSession``), each tab its own
  client-scoped scene and panels;
- viser's threads run the GUI callbacks, which reach the runtime only through its own
  commands (``CommandPort``), so the GUI obeys the same control authority, e-stop latch and
  deadman as the WebSocket clients.

The console decides nothing: it shows and it forwards.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import secrets
import threading
import time
from dataclasses import dataclass
from urllib.parse import urlsplit

import viser

from hri_web.commands import CommandPort
from hri_web.gate import GateLimits, ViserGate, tls_context
from hri_web.mirror import ConsoleMirror
from hri_web.session import ConsoleSession
from hri_web.upstream import viser_behind_gate
from server.api.gate import FrontDoor
from server.bus import Subscription, SubscriptionOverflowError
from server.events import Event, PromptEscalated, PromptOpened, SessionStarted
from server.runtime import Runtime

__all__ = ["ConsoleRates", "ViserConsole"]

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class ConsoleRates:
    """How often and how much the console sends each tab."""

    video_hz: float = 30.0
    """At most this many renders a second: camera, thermal and depth frames, map updates.
    Above the runtime's video rate (15 Hz), so a video frame is shown as it comes instead of
    being overtaken by the next one while the render waits its turn."""
    scene_hz: float = 8.0
    """At most this many updates a second of the 3-D map (cells, trail, cloud, the robot
    part-way through a move): smooth enough to follow, and each one costs the browser a
    redraw of the whole map."""
    points_every_s: float = 2.0
    """The point cloud is re-sent at most this often (it is the heaviest thing shown)."""
    jpeg_quality: int = 70
    panel_width: int = 400
    sensor_width: int = 340


class ViserConsole:
    """The viser console of ``runtime``, letting in the holders of the tokens ``door``
    knows, on the address and port its settings name (``port`` to choose another) and with
    their TLS certificate, if any."""

    def __init__(
        self,
        runtime: Runtime,
        door: FrontDoor,
        *,
        port: int | None = None,
        rates: ConsoleRates | None = None,
        limits: GateLimits | None = None,
    ) -> None:
        settings = door.settings
        self.runtime = runtime
        self.door = door
        self.host = settings.host
        self.requested_port = settings.viser_port if port is None else port
        self.rates = rates or ConsoleRates()
        self.limits = limits or GateLimits()
        self.allowed_origins = settings.allowed_origins
        self._gate: ViserGate | None = None
        self._keepalives: dict[str, ConsoleSession] = {}
        scene = runtime.map_spec
        self.mirror = ConsoleMirror(
            scene.width, scene.height, scene.cell_m, points_every_s=self.rates.points_every_s
        )
        self.sessions: dict[int, ConsoleSession] = {}
        self._sessions_lock = threading.Lock()
        self._stop = threading.Event()
        self._render_thread: threading.Thread | None = None
        self._pump: asyncio.Task[None] | None = None
        self._server: viser.ViserServer | None = None
        self._commands: CommandPort | None = None
        self.renders = 0

    # -- life ---------------------------------------------------------------------------------
    @property
    def server(self) -> viser.ViserServer:
        """The viser server (after ``start``)."""
        assert self._server is not None, "the viser console is not started"
        return self._server

    @property
    def commands(self) -> CommandPort:
        """How GUI callbacks reach the runtime (after ``start``)."""
        assert self._commands is not None, "the viser console is not started"
        return self._commands

    @property
    def gate(self) -> ViserGate:
        """The gate in front of viser (after ``start``)."""
        assert self._gate is not None, "the viser console is not started"
        return self._gate

    @property
    def port(self) -> int:
        """The console's public port: the gate's (the requested one, or the OS's for 0)."""
        return self.gate.port

    async def start(self) -> None:
        """Bind viser, start the pump and the render thread (on the runtime's loop)."""
        loop = asyncio.get_running_loop()
        self._commands = CommandPort(self.runtime, loop)
        # The picture and the subscription start together (no await between them), so no
        # event falls between what the mirror was told and what it hears from now on.
        self._reset_mirror()
        self._pump = asyncio.create_task(
            self._pump_events(self.runtime.subscribe(maxsize=512)), name="viser-console-pump"
        )
        # viser itself listens on loopback only, on a port the OS picks, and answers only
        # the gate (its secret header).
        secret = secrets.token_urlsafe(32)
        server = await asyncio.to_thread(
            viser_behind_gate, secret, port=0, label="USAR HRI console", verbose=False
        )
        self._server = server
        gate = ViserGate(
            host=self.host,
            port=self.requested_port,
            upstream_port=server.get_port(),
            door=self.door,
            origin_allowed=self._origin_allowed,
            keepalive=self._keepalive,
            limits=self.limits,
            tls=tls_context(self.door.settings),
            secret=secret,
        )
        try:
            await asyncio.to_thread(gate.start)
        except OSError as error:
            server.stop()
            self._pump.cancel()
            raise OSError(
                f"the viser console's port {self.requested_port} on {self.host} is taken "
                f"({error}); free it or pass --viser-port with another one"
            ) from error
        self._gate = gate
        server.gui.configure_theme(
            control_width="large", show_share_button=False, show_logo=False, dark_mode=False
        )
        server.gui.set_panel_label("USAR HRI console")
        server.on_client_connect(self._connected)
        server.on_client_disconnect(self._disconnected)
        self.runtime.viser_port = gate.port
        self._render_thread = threading.Thread(
            target=self._render_loop, name="viser-console-render", daemon=True
        )
        self._render_thread.start()

    async def close(self) -> None:
        """Stop rendering, the pump and viser (sessions end; the runtime hears each)."""
        self._stop.set()
        self.mirror.ready.set()
        if self._pump is not None:
            self._pump.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._pump
        if self._render_thread is not None:
            await asyncio.to_thread(self._render_thread.join, 5.0)
        if self._gate is not None:
            await asyncio.to_thread(self._gate.stop)
        if self._server is not None:
            await asyncio.to_thread(self._server.stop)

    # -- tabs -----------------------------------------------------------------------------------
    def _connected(self, client: viser.ClientHandle) -> None:
        session = ConsoleSession(self, client)
        with self._sessions_lock:
            self.sessions[client.client_id] = session

    def _disconnected(self, client: viser.ClientHandle) -> None:
        with self._sessions_lock:
            session = self.sessions.pop(client.client_id, None)
            if session is not None:
                self._keepalives.pop(session.nonce, None)
        if session is not None:
            session.leave()

    def register_keepalive(self, session: ConsoleSession) -> None:
        """``session``'s page will send keep-alives with its nonce (see ``hri_web.gate``)."""
        with self._sessions_lock:
            self._keepalives[session.nonce] = session

    def _keepalive(self, nonce: str) -> bool:
        """The gate heard a keep-alive (its thread): the tab's runtime client is heard."""
        with self._sessions_lock:
            session = self._keepalives.get(nonce)
        client = session.runtime_client if session is not None else None
        loop = self.runtime.loop
        if client is None or loop is None:
            return False
        with contextlib.suppress(RuntimeError):  # the loop closed: the console is ending
            loop.call_soon_threadsafe(self.runtime.heard, client)
        return True

    def _origin_allowed(self, origin: str | None, host: str | None) -> bool:
        """A page may open the console's WebSocket if it is the console's own page (same
        host and port) or listed in ``allowed_origins``; a program (no ``Origin``) may."""
        if origin is None or origin in self.allowed_origins:
            return True
        parts = urlsplit(origin)
        return parts.scheme in ("http", "https") and bool(host) and parts.netloc == host

    def admitted(self) -> list[ConsoleSession]:
        """The tabs that are let in now."""
        with self._sessions_lock:
            return [s for s in self.sessions.values() if s.admitted]

    # -- the pump (the runtime's loop) ----------------------------------------------------------
    def _reset_mirror(self) -> None:
        runtime = self.runtime
        scene = runtime.map_spec
        self.mirror.reset(scene.width, scene.height, scene.cell_m, runtime.controller.belief.grid)
        snapshot = runtime.snapshot()
        self.mirror.apply(Event(runtime.bus.seq, runtime.clock(), snapshot))
        for entry in runtime.prompts.queue:  # each with its age: when it opened
            opened = PromptOpened(entry.prompt)
            self.mirror.apply(Event(runtime.bus.seq, entry.opened_at, opened))
            if entry.escalations:
                escalated = PromptEscalated(
                    entry.prompt.id,
                    entry.prompt.kind,
                    runtime.clock() - entry.opened_at,
                    entry.escalations,
                )
                self.mirror.apply(Event(runtime.bus.seq, runtime.clock(), escalated))

    def _points(self) -> object:
        return self.runtime.controller.belief.points

    async def _pump_events(self, subscription: Subscription) -> None:
        try:
            while not self._stop.is_set():
                try:
                    async for event in subscription:
                        if isinstance(event.body, SessionStarted):
                            self._reset_mirror()
                        self.mirror.apply(event, points=self._points)
                    return  # the bus closed: the runtime is shutting down
                except SubscriptionOverflowError:
                    log.warning("the viser console fell behind the bus; a fresh picture")
                    subscription.close()
                    subscription = self.runtime.subscribe(maxsize=512)
                    self._reset_mirror()
        finally:
            subscription.close()

    # -- the render thread ----------------------------------------------------------------------
    def _render_loop(self) -> None:
        period = 1.0 / self.rates.video_hz
        while not self._stop.is_set():
            started = time.monotonic()
            self.mirror.ready.wait(1.0 / self.rates.scene_hz)  # the map's backlog, too
            if self._stop.is_set():
                return
            changes = self.mirror.take()
            for session in self.admitted():
                try:
                    session.render(changes)
                except Exception:  # one tab's trouble must not blind the others
                    log.exception("rendering for %s failed", session.label)
            self.renders += 1
            left = period - (time.monotonic() - started)
            if left > 0:
                self._stop.wait(left)
