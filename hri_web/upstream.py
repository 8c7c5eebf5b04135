"""viser behind the gate: its own server on a loopback port that answers the gate only.

A page in the operator's browser may open a WebSocket to any local port, and viser's server
takes 50 MiB frames from anyone and checks no ``Origin``; so viser answers only requests
that carry the gate's secret header, which no browser page can add.
"""

from __future__ import annotations

import hmac
import http
import threading
from typing import Any

import viser
from websockets.asyncio.server import ServerConnection
from websockets.datastructures import Headers
from websockets.http11 import Request, Response

__all__ = ["CLIENT_ADDRESS_HEADER", "GATE_HEADER", "viser_behind_gate"]

CLIENT_ADDRESS_HEADER = "X-HRI-Client-Address"
"""The header on the gate's connection to viser that names the browser's address (viser
sees only the gate's), so the token prompt counts wrong tokens against the right one."""


GATE_HEADER = "X-HRI-Gate"
"""The header with which the gate names itself to viser: viser's loopback port refuses every
request without it (a page in the operator's browser can open a WebSocket to any local
port, but cannot add a header to it)."""

_VISER_START = threading.Lock()

_REFUSAL = b"this port is the console's own; open the console's public port"
_FORBIDDEN = Response(
    http.HTTPStatus.FORBIDDEN.value,
    http.HTTPStatus.FORBIDDEN.phrase,
    Headers(
        {
            "Content-Type": "text/plain; charset=utf-8",
            "Content-Length": str(len(_REFUSAL)),
            "Connection": "close",
        }
    ),
    _REFUSAL,
)


def viser_behind_gate(secret: str, **options: Any) -> viser.ViserServer:
    """A ``viser.ViserServer`` on a loopback port (``options`` as viser takes them) that
    answers only requests carrying ``GATE_HEADER: secret``: 403 for anything else, page or
    handshake, before a frame is read; and that prints no banner (its port is not one to
    open). viser offers neither, so its server is started with ``websockets``' ``serve``
    wrapped (viser calls it by module attribute while it starts; the gate imported its own
    reference, and the lock keeps two starts apart)."""
    import rich
    import websockets.asyncio.server as ws_server

    original = ws_server.serve

    def serve(handler: Any, *args: Any, process_request: Any = None, **kwargs: Any) -> Any:
        def check(connection: ServerConnection, request: Request) -> Response | None:
            presented = request.headers.get(GATE_HEADER, "")
            if not hmac.compare_digest(presented.encode(), secret.encode()):
                return _FORBIDDEN
            return process_request(connection, request) if process_request else None

        return original(handler, *args, process_request=check, **kwargs)

    with _VISER_START:
        console = rich.get_console()
        quiet = console.quiet
        ws_server.serve = serve  # type: ignore[misc,assignment]
        console.quiet = True
        try:
            return viser.ViserServer(host="127.0.0.1", **options)
        finally:
            ws_server.serve = original  # type: ignore[misc]
            console.quiet = quiet
