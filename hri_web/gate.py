"""``ViserGate``: the console's own door in front of viser's port.

viser's server accepts 50 MiB frames, checks no ``Origin`` and caps no connections, and
none of that can be configured. So viser listens on a loopback port of its own that only
this gate talks to, and the gate serves the console's public port (8080) in a thread and
event loop of its own, so no amount of browser traffic reaches the runtime's loop:

- the page: viser's single-file client (``GET /``), with ``no-referrer`` (its URL carries
  the token) and ``nosniff``;
- the WebSocket, checked at the handshake before anything is read: a page's ``Origin`` must
  be one of the console's own (``origin_allowed``), connections are capped in all and, much
  lower, for those that present no valid token; then frames are capped (16 KiB without a
  token: the token prompt needs no more; 256 KiB with one) and rate-limited per connection
  (over ``messages_per_s`` it is closed, 1008), and the frames are passed on to viser both
  ways. A frame over the cap is refused by its header, before its payload is read;
- ``/hri-keepalive?nonce=…``: the keep-alive each admitted tab's page sends while it lives
  (``KEEPALIVE_JS``); a frozen tab stops sending, and the deadman stops a step it drives.
"""

from __future__ import annotations

import asyncio
import contextlib
import gzip
import http
import logging
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

import viser
import websockets
from websockets.asyncio.client import connect
from websockets.asyncio.server import ServerConnection, serve
from websockets.datastructures import Headers
from websockets.http11 import Request, Response
from websockets.typing import Subprotocol

__all__ = ["KEEPALIVE_JS", "KEEPALIVE_PATH", "GateLimits", "ViserGate"]

log = logging.getLogger(__name__)

KEEPALIVE_PATH = "/hri-keepalive"

KEEPALIVE_JS = """(() => {
  const url = (location.protocol === "https:" ? "wss://" : "ws://") + location.host +
    "%(path)s?nonce=" + encodeURIComponent(%(nonce)s);
  const code = `const url = ${JSON.stringify(url)}, every = %(every_ms)d;
    let socket = null;
    const open = () => {
      socket = new WebSocket(url);
      socket.onclose = () => setTimeout(open, every);
    };
    open();
    setInterval(() => { if (socket && socket.readyState === 1) socket.send("alive"); }, every);`;
  const script = URL.createObjectURL(new Blob([code], { type: "text/javascript" }));
  window.__hriKeepalive = new Worker(script);
})();"""
"""Run in an admitted tab's page (viser's ``RunJavascriptMessage``): a keep-alive from a
worker of the page, so it stops when the tab's process is frozen, suspended or gone (and the
page's rendering, which can hold its main thread for seconds without a GPU, does not delay
it). A main thread hung in a loop while its process runs is not caught: viser's own
connection lives in a worker too. ``%`` placeholders: ``nonce`` (a JSON string),
``every_ms``, ``path``."""

CLOSE_FLOOD = 1008


@dataclass(frozen=True, slots=True)
class GateLimits:
    """What the gate lets through."""

    max_connections: int = 32
    """Connections in all (tabs and their keep-alives)."""
    max_without_token: int = 4
    """Connections that presented no valid token (the token prompt)."""
    frame_bytes: int = 256 * 1024
    """The largest frame from a tab that presented a token (viser's GUI messages are a few
    hundred bytes)."""
    frame_bytes_without_token: int = 16 * 1024
    messages_per_s: int = 200
    """Frames a second from one tab (dragging the camera sends about 60); more: closed."""
    keepalives_per_s: int = 50


def _index_html() -> bytes:
    root = Path(viser.__file__).resolve().parent / "client" / "build"
    return (root / "index.html").read_bytes()


class ViserGate:
    """Serves ``host:port`` in front of viser on ``127.0.0.1:upstream_port``.

    ``role_of(token)`` names a token's role (or ``None``); ``origin_allowed(origin, host)``
    decides a page's ``Origin``; ``keepalive(nonce)`` is told of each keep-alive (it returns
    whether the nonce is one of an admitted tab).
    """

    def __init__(
        self,
        *,
        host: str,
        port: int,
        upstream_port: int,
        role_of: Callable[[str | None], str | None],
        origin_allowed: Callable[[str | None, str | None], bool],
        keepalive: Callable[[str], bool],
        limits: GateLimits | None = None,
    ) -> None:
        self.host = host
        self.requested_port = port
        self.upstream_port = upstream_port
        self.role_of = role_of
        self.origin_allowed = origin_allowed
        self.keepalive = keepalive
        self.limits = limits or GateLimits()
        self.port = 0
        self.connections = 0
        self.without_token = 0
        self._page = _index_html()
        self._page_gzip = gzip.compress(self._page)
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None

    # -- life ---------------------------------------------------------------------------------
    def start(self) -> int:
        """Bind and serve in a thread of its own; returns the port (``OSError`` if taken)."""
        self._thread = threading.Thread(target=self._run, name="viser-gate", daemon=True)
        self._thread.start()
        self._ready.wait(10)
        if self._error is not None:
            raise self._error
        if not self.port:
            raise OSError(f"the viser gate did not start on {self.host}:{self.requested_port}")
        return self.port

    def stop(self) -> None:
        """Close every connection and the port."""
        loop, stop = self._loop, self._stop
        if loop is not None and stop is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(stop.set)
        if self._thread is not None:
            self._thread.join(10)

    def _run(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as error:  # reported to start(); the thread ends
            self._error = error
            self._ready.set()

    async def _main(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        async with serve(
            self._handle,
            self.host,
            self.requested_port,
            process_request=self._process_request,
            select_subprotocol=_viser_subprotocol,
            max_size=self.limits.frame_bytes,
            compression=None,
            open_timeout=5,
            ping_interval=5,
            ping_timeout=10,
            close_timeout=2,
        ) as server:
            self.port = server.sockets[0].getsockname()[1]
            self._ready.set()
            await self._stop.wait()

    # -- the handshake --------------------------------------------------------------------------
    def _refuse(self, status: http.HTTPStatus, detail: str) -> Response:
        log.warning("viser gate refused a connection: %s", detail)
        return Response(
            status.value,
            status.phrase,
            Headers({"Content-Type": "text/plain; charset=utf-8", "Connection": "close"}),
            detail.encode(),
        )

    def _process_request(self, connection: ServerConnection, request: Request) -> Response | None:
        if request.headers.get("Upgrade", "").lower() != "websocket":
            return self._serve_page(request)
        origin = request.headers.get("Origin")
        if not self.origin_allowed(origin, request.headers.get("Host")):
            return self._refuse(
                http.HTTPStatus.FORBIDDEN,
                f"origin {origin!r} may not open this console's WebSocket",
            )
        limits = self.limits
        if self.connections >= limits.max_connections:
            return self._refuse(
                http.HTTPStatus.SERVICE_UNAVAILABLE,
                f"the console has {limits.max_connections} connections already; close a tab",
            )
        path = urlsplit(request.path)
        if (
            path.path != KEEPALIVE_PATH
            and self._token_role(request) is None
            and self.without_token >= limits.max_without_token
        ):
            return self._refuse(
                http.HTTPStatus.SERVICE_UNAVAILABLE,
                f"{limits.max_without_token} tabs wait for a token already; open the "
                "console with the link hri-console serve printed",
            )
        return None

    def _serve_page(self, request: Request) -> Response:
        path = urlsplit(request.path).path
        if path not in ("/", "/index.html"):
            return Response(404, "Not Found", Headers({"Content-Type": "text/plain"}), b"not found")
        zipped = "gzip" in request.headers.get("Accept-Encoding", "")
        body = self._page_gzip if zipped else self._page
        headers = Headers(
            {
                "Content-Type": "text/html; charset=utf-8",
                "Content-Length": str(len(body)),
                "Content-Encoding": "gzip" if zipped else "identity",
                "Referrer-Policy": "no-referrer",
                "X-Content-Type-Options": "nosniff",
                "Cache-Control": "no-store",
            }
        )
        return Response(200, "OK", headers, body)

    def _token_role(self, request: Request) -> str | None:
        values = parse_qs(urlsplit(request.path).query).get("token")
        return self.role_of(values[0]) if values else None

    # -- connections ----------------------------------------------------------------------------
    async def _handle(self, connection: ServerConnection) -> None:
        request = connection.request
        assert request is not None
        if urlsplit(request.path).path == KEEPALIVE_PATH:
            await self._keepalive(connection, request)
            return
        with_token = self._token_role(request) is not None
        self.connections += 1
        if not with_token:
            self.without_token += 1
            connection.protocol.max_message_size = self.limits.frame_bytes_without_token
        try:
            await self._proxy(connection, request)
        finally:
            self.connections -= 1
            if not with_token:
                self.without_token -= 1

    async def _keepalive(self, connection: ServerConnection, request: Request) -> None:
        nonce = (parse_qs(urlsplit(request.path).query).get("nonce") or [""])[0]
        connection.protocol.max_message_size = 64
        times: deque[float] = deque()
        self.connections += 1
        try:
            async for _ in connection:
                if not self.keepalive(nonce):
                    await connection.close(CLOSE_FLOOD, "not the keep-alive of a tab let in")
                    return
                if _over(times, self.limits.keepalives_per_s):
                    await connection.close(CLOSE_FLOOD, "keep-alives too fast")
                    return
        except websockets.ConnectionClosed:
            pass
        finally:
            self.connections -= 1

    async def _proxy(self, browser: ServerConnection, request: Request) -> None:
        protocols = [browser.subprotocol] if browser.subprotocol else None
        try:
            upstream = await connect(
                f"ws://127.0.0.1:{self.upstream_port}{request.path}",
                subprotocols=protocols,
                max_size=None,
                compression=None,
                ping_interval=None,
                open_timeout=5,
            )
        except (OSError, websockets.InvalidHandshake, TimeoutError) as error:
            log.warning("the viser gate could not reach viser: %s", error)
            await browser.close(1011, "the console is not ready; reload")
            return

        async def inbound() -> None:
            times: deque[float] = deque()
            async for message in browser:
                if _over(times, self.limits.messages_per_s):
                    await browser.close(
                        CLOSE_FLOOD, f"over {self.limits.messages_per_s} messages in one second"
                    )
                    return
                await upstream.send(message)

        async def outbound() -> None:
            async for message in upstream:
                await browser.send(message)

        async with upstream:
            tasks = [asyncio.create_task(inbound()), asyncio.create_task(outbound())]
            try:
                await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
            finally:
                for task in tasks:
                    task.cancel()
                for task in tasks:
                    with contextlib.suppress(asyncio.CancelledError, websockets.ConnectionClosed):
                        await task
        await browser.close()


def _viser_subprotocol(
    _connection: ServerConnection, subprotocols: Sequence[Subprotocol]
) -> Subprotocol | None:
    return next((p for p in subprotocols if p.startswith("viser-v")), None)


def _over(times: deque[float], per_s: int) -> bool:
    now = time.monotonic()
    times.append(now)
    while times and now - times[0] > 1.0:
        times.popleft()
    return len(times) > per_s
