"""viser's single-file client as the gate serves it (``GET /``).

Opened with a valid ``?token=`` the page redirects to itself without it, the token moved
into the cookie, so the token leaves the address bar; a stale cookie (another run's token)
is dropped; the page is sent with ``no-referrer``, ``nosniff`` and ``no-store``.
"""

from __future__ import annotations

import gzip
import http
from pathlib import Path
from urllib.parse import parse_qsl, urlsplit

import viser
from websockets.http11 import Request, Response

from hri_web.gate_http import held_back, query_token, response
from server.api.cookies import cookie_header, cookie_token, url_without_token
from server.api.gate import FrontDoor
from server.errors import AuthError, TooManyAttemptsError

__all__ = ["PAGE_PATHS", "VIEW_PATH", "ViserPage", "is_view_path"]

VIEW_PATH = "/view"
"""The console as a view only (the teleop page embeds it): its tab drives nothing, answers
nothing and never asks for control. viser's page opens its WebSocket on the page's own path,
so the session hears which of the two was opened (``is_view_path``)."""
PAGE_PATHS = ("/", "/index.html", VIEW_PATH, VIEW_PATH + "/")


def is_view_path(path: str | None) -> bool:
    """Whether a page or WebSocket request's ``path`` is the view-only console's."""
    return path is not None and urlsplit(path).path.rstrip("/") == VIEW_PATH


def _index_html() -> bytes:
    root = Path(viser.__file__).resolve().parent / "client" / "build"
    return (root / "index.html").read_bytes()


class ViserPage:
    """viser's page, read (and gzipped) once, served to the visitors ``door`` checks."""

    def __init__(self, door: FrontDoor) -> None:
        self.door = door
        self._page = _index_html()
        self._page_gzip = gzip.compress(self._page)

    def serve(self, request: Request, address: str, *, secure: bool) -> Response:
        """The answer to a plain ``GET`` from ``address`` (``secure``: over HTTPS)."""
        parts = urlsplit(request.path)
        if parts.path not in PAGE_PATHS:
            return response(http.HTTPStatus.NOT_FOUND, b"not found", {"Content-Type": "text/plain"})
        token = query_token(request.path)
        presented = token or cookie_token(request.headers.get("Cookie"))
        headers: dict[str, str] = {}
        if presented:
            try:
                self.door.authenticate(address=address, token=presented, where="GET / (viser)")
            except TooManyAttemptsError as error:
                return held_back(error)
            except AuthError:
                if token is None:  # a stale cookie (another run's token) is dropped
                    headers["Set-Cookie"] = cookie_header(None, secure=secure)
            else:
                if token:  # into the cookie, out of the address bar
                    query = parse_qsl(parts.query, keep_blank_values=True)
                    location = url_without_token(parts.path, query)
                    cookie_value = cookie_header(token, secure=secure)
                    return response(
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
        return response(http.HTTPStatus.OK, body, headers)
