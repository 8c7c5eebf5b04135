"""``ViserGate``: the console's own door in front of viser's port.

viser's server accepts 50 MiB frames, checks no ``Origin`` and caps no connections, and
none of that can be configured. So viser listens on a loopback port of its own that only
this gate talks to, and the gate serves the console's public port (8080) in a thread and
event loop of its own, so no amount of browser traffic reaches the runtime's loop. The gate
checks what the HTTP port checks, with the same ``FrontDoor``:

- every request's ``Host`` (400 unless it names the console: DNS rebinding);
- TLS when the console has a certificate (``--tls-cert/--tls-key``: HTTPS and WSS here too);
- tokens: from ``?token=`` or the ``hri_token`` cookie the HTTP port's pages set (cookies
  are per host, not per port, so the landing page's login lets the console in too); a wrong
  one counts against the client's address in the limiter both ports share, and a held-back
  address is refused (429, ``Retry-After``);
- the page: viser's single-file client (``GET /``). Opened with a valid ``?token=`` it
  redirects to itself without it, the token moved into the cookie, so the token leaves the
  address bar; sent with ``no-referrer``, ``nosniff`` and ``no-store``;
- the WebSocket, checked at the handshake before anything is read: a page's ``Origin`` must
  be one of the console's own (``origin_allowed``), connections are capped in all and, much
  lower, for those that present no valid token; then frames are capped (16 KiB without a
  token: the token prompt needs no more; 256 KiB with one) and rate-limited per connection
  (over ``messages_per_s`` it is closed, 1008), and the frames are passed on to viser both
  ways, the token and the client's address with them (``CLIENT_ADDRESS_HEADER``). A frame
  over the cap is refused by its header, before its payload is read;
- ``/hri-keepalive?nonce=…``: the keep-alive each admitted tab's page sends while it lives
  (``KEEPALIVE_JS``); a frozen tab stops sending, and the deadman stops a step it drives.
"""

from __future__ import annotations

import asyncio
import contextlib
import gzip
import http
import logging
import math
import ssl
import threading
import time
import weakref
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import parse_qsl, urlencode, urlsplit

import viser
import websockets
from websockets.asyncio.client import connect
from websockets.asyncio.server import ServerConnection, serve
from websockets.datastructures import Headers
from websockets.http11 import Request, Response
from websockets.typing import Subprotocol

from hri_web.keepalive import KEEPALIVE_PATH
from hri_web.upstream import CLIENT_ADDRESS_HEADER, GATE_HEADER
from server.api.gate import (
    FrontDoor,
    cookie_header,
    cookie_token,
    host_refusal,
    url_without_token,
)
from server.errors import AuthError, TooManyAttemptsError
from server.settings import Settings, is_loopback

__all__ = ["GateLimits", "ViserGate", "tls_context"]

log = logging.getLogger(__name__)

CLOSE_FLOOD = 1008


def tls_context(settings: Settings) -> ssl.SSLContext | None:
    """The server side of TLS for ``settings``' certificate, or ``None`` without one."""
    if settings.tls_cert is None or settings.tls_key is None:
        return None
    context = ssl.create_default_context(ssl.Purpose.CLIENT_AUTH)
    context.load_cert_chain(settings.tls_cert, settings.tls_key)
    return context


@dataclass(frozen=True, slots=True)
class _Handshake:
    """What a browser's handshake presented: its address and token, and whether the token
    is one of the console's."""

    address: str
    token: str | None
    admitted: bool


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

    ``door`` checks hosts and tokens (shared with the HTTP port); ``origin_allowed(origin,
    host)`` decides a page's ``Origin``; ``keepalive(nonce)`` is told of each keep-alive (it
    returns whether the nonce is one of an admitted tab); with ``tls`` the port speaks TLS;
    ``secret`` is what it names itself with to viser (``viser_behind_gate``).
    """

    def __init__(
        self,
        *,
        host: str,
        port: int,
        upstream_port: int,
        door: FrontDoor,
        origin_allowed: Callable[[str | None, str | None], bool],
        keepalive: Callable[[str], bool],
        limits: GateLimits | None = None,
        tls: ssl.SSLContext | None = None,
        secret: str = "",
    ) -> None:
        self.host = host
        self.secret = secret
        self.requested_port = port
        self.upstream_port = upstream_port
        self.door = door
        self.origin_allowed = origin_allowed
        self.keepalive = keepalive
        self.limits = limits or GateLimits()
        self.tls = tls
        self._handshakes: weakref.WeakKeyDictionary[ServerConnection, _Handshake] = (
            weakref.WeakKeyDictionary()
        )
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
            ssl=self.tls,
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
    def _refuse(
        self, status: http.HTTPStatus, detail: str, headers: dict[str, str] | None = None
    ) -> Response:
        log.warning("viser gate refused a request: %s", detail)
        return _response(
            status,
            detail.encode(),
            {"Content-Type": "text/plain; charset=utf-8", **(headers or {})},
        )

    def _held_back(self, error: TooManyAttemptsError) -> Response:
        retry = {"Retry-After": str(math.ceil(error.retry_after_s))}
        return self._refuse(http.HTTPStatus.TOO_MANY_REQUESTS, str(error), retry)

    def _process_request(self, connection: ServerConnection, request: Request) -> Response | None:
        host = request.headers.get("Host")
        if not self.door.host_allowed(host):
            return self._refuse(http.HTTPStatus.BAD_REQUEST, host_refusal(host))
        address = _address(connection, request)
        if request.headers.get("Upgrade", "").lower() != "websocket":
            secure = _secure(connection, request, self.tls is not None)
            return self._serve_page(request, address, secure=secure)
        origin = request.headers.get("Origin")
        if not self.origin_allowed(origin, host):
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
        if urlsplit(request.path).path == KEEPALIVE_PATH:
            return None  # a nonce, not a token: an admitted tab's, or closed at its first word
        token = _query_token(request.path) or cookie_token(request.headers.get("Cookie"))
        try:
            self.door.authenticate(address=address, token=token, where="the viser port")
            admitted = True
        except TooManyAttemptsError as error:
            return self._held_back(error)
        except AuthError:
            admitted = False
        if not admitted and self.without_token >= limits.max_without_token:
            return self._refuse(
                http.HTTPStatus.SERVICE_UNAVAILABLE,
                f"{limits.max_without_token} tabs wait for a token already; open the "
                "console with the link hri-console serve printed",
            )
        self._handshakes[connection] = _Handshake(address, token, admitted)
        return None

    def _serve_page(self, request: Request, address: str, *, secure: bool) -> Response:
        parts = urlsplit(request.path)
        if parts.path not in ("/", "/index.html"):
            return _response(
                http.HTTPStatus.NOT_FOUND, b"not found", {"Content-Type": "text/plain"}
            )
        token = _query_token(request.path)
        presented = token or cookie_token(request.headers.get("Cookie"))
        headers: dict[str, str] = {}
        if presented:
            try:
                self.door.authenticate(address=address, token=presented, where="GET / (viser)")
            except TooManyAttemptsError as error:
                return self._held_back(error)
            except AuthError:
                if token is None:  # a stale cookie (another run's token) is dropped
                    headers["Set-Cookie"] = cookie_header(None, secure=secure)
            else:
                if token:  # into the cookie, out of the address bar
                    query = parse_qsl(parts.query, keep_blank_values=True)
                    location = url_without_token(parts.path, query)
                    cookie_value = cookie_header(token, secure=secure)
                    return _response(
                        http.HTTPStatus.SEE_OTHER,
                        b"",
                        {
                            "Location": location,
                            "Set-Cookie": cookie_value,
                            "Cache-Control": "no-store",
                        },
                    )
        zipped = "gzip" in request.headers.get("Accept-Encoding", "")
        body = self._page_gzip if zipped else self._page
        headers.update(
            {
                "Content-Type": "text/html; charset=utf-8",
                "Content-Encoding": "gzip" if zipped else "identity",
                "Referrer-Policy": "no-referrer",
                "X-Content-Type-Options": "nosniff",
                "Cache-Control": "no-store",
            }
        )
        return _response(http.HTTPStatus.OK, body, headers)

    # -- connections ----------------------------------------------------------------------------
    async def _handle(self, connection: ServerConnection) -> None:
        request = connection.request
        assert request is not None
        if urlsplit(request.path).path == KEEPALIVE_PATH:
            await self._keepalive(connection, request)
            return
        handshake = self._handshakes.pop(connection)
        self.connections += 1
        if not handshake.admitted:
            self.without_token += 1
            connection.protocol.max_message_size = self.limits.frame_bytes_without_token
        try:
            await self._proxy(connection, request, handshake)
        finally:
            self.connections -= 1
            if not handshake.admitted:
                self.without_token -= 1

    async def _keepalive(self, connection: ServerConnection, request: Request) -> None:
        nonce = dict(parse_qsl(urlsplit(request.path).query)).get("nonce", "")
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

    async def _proxy(
        self, browser: ServerConnection, request: Request, handshake: _Handshake
    ) -> None:
        protocols = [browser.subprotocol] if browser.subprotocol else None
        parts = urlsplit(request.path)
        # The token viser's session reads (from the URL or the cookie), never the cookie.
        query = [(k, v) for k, v in parse_qsl(parts.query, keep_blank_values=True) if k != "token"]
        if handshake.token:
            query.append(("token", handshake.token))
        path = parts.path + (f"?{urlencode(query)}" if query else "")
        try:
            upstream = await connect(
                f"ws://127.0.0.1:{self.upstream_port}{path}",
                additional_headers={
                    CLIENT_ADDRESS_HEADER: handshake.address,
                    GATE_HEADER: self.secret,
                },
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


def _response(status: http.HTTPStatus, body: bytes, headers: dict[str, str]) -> Response:
    # The gate's server answers one request a connection and closes it (it is a WebSocket
    # server): it says so, or a client that reuses the connection finds it closed.
    headers = {**headers, "Content-Length": str(len(body)), "Connection": "close"}
    return Response(status.value, status.phrase, Headers(headers), body)


def _address(connection: ServerConnection, request: Request) -> str:
    """The browser's address: the peer's, or, from a reverse proxy on loopback, the last one
    in ``X-Forwarded-For`` (as uvicorn takes it on the HTTP port)."""
    peer = connection.remote_address
    address = str(peer[0]) if peer else "unknown"
    forwarded = request.headers.get("X-Forwarded-For")
    if forwarded and is_loopback(address):
        return forwarded.split(",")[-1].strip() or address
    return address


def _secure(connection: ServerConnection, request: Request, tls: bool) -> bool:
    """Whether the browser reached the page over HTTPS (here, or at a proxy on loopback)."""
    if tls:
        return True
    peer = connection.remote_address
    proto = request.headers.get("X-Forwarded-Proto", "")
    return bool(peer) and is_loopback(str(peer[0])) and proto.lower() == "https"


def _query_token(path: str) -> str | None:
    return next((v for k, v in parse_qsl(urlsplit(path).query) if k == "token"), None) or None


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
