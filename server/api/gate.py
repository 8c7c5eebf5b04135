"""The console's front door: which ``Host`` it answers to, who a caller is, and how many wrong
tokens one address may try.

Every HTTP request and WebSocket handshake passes ``HostCheck`` first: a ``Host`` header
naming neither a loopback name, the bound address nor one of ``allowed_hosts`` is refused
(400), so a page on a rebound DNS name cannot reach the console from the operator's browser.
A caller's token comes from the ``Authorization: Bearer`` header (REST), the ``?token=``
query (WebSocket, the first load of a page) or the ``hri_token`` cookie the pages set
(``HttpOnly``, ``SameSite=Strict``). ``AuthLimiter`` counts wrong tokens per client address:
after ``auth_max_failures`` within ``auth_window_s`` every attempt from that address is
refused (429, ``Retry-After``) until the window has passed, the right token included (else
the refusal itself would tell a guesser when it had guessed right).
"""

from __future__ import annotations

import ipaddress
import logging
import math
import threading
import time
from collections import deque
from collections.abc import Awaitable, Callable, Iterable, MutableMapping
from dataclasses import dataclass
from http.cookies import CookieError, SimpleCookie
from typing import Any
from urllib.parse import urlencode, urlsplit

from fastapi import Request, WebSocket
from fastapi.responses import JSONResponse, RedirectResponse, Response

from server.control import Role
from server.errors import AuthError, NotPermittedError, TooManyAttemptsError
from server.settings import Settings, Tokens, is_loopback

__all__ = [
    "TOKEN_COOKIE",
    "AuthLimiter",
    "FrontDoor",
    "HostCheck",
    "PageVisitor",
    "admit_websocket",
    "authenticate",
    "cookie_header",
    "cookie_token",
    "forget_token",
    "host_allowed",
    "host_refusal",
    "login_redirect",
    "origin_allowed",
    "page_visitor",
    "refuse_handshake",
    "url_without_token",
]

log = logging.getLogger(__name__)

TOKEN_COOKIE = "hri_token"
"""The cookie the landing and teleop pages set from a valid ``?token=``."""

_LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1")
_MAX_ADDRESSES = 10_000
"""Addresses remembered at most; the oldest are forgotten first (a flood of spoofed sources
must not grow the table without bound)."""

Clock = Callable[[], float]


class AuthLimiter:
    """Counts wrong tokens per client address within a sliding window (``clock`` in seconds,
    monotonic; injectable so tests do not depend on the machine's speed). Both ports share
    one, from their own threads: every call takes its lock."""

    def __init__(
        self, *, max_failures: int, window_s: float, clock: Clock = time.monotonic
    ) -> None:
        self.max_failures = max_failures
        self.window_s = window_s
        self._clock = clock
        self._failures: dict[str, deque[float]] = {}
        self._lock = threading.Lock()

    @classmethod
    def from_settings(cls, settings: Settings, *, clock: Clock = time.monotonic) -> AuthLimiter:
        """The limiter ``settings`` describe."""
        return cls(
            max_failures=settings.auth_max_failures, window_s=settings.auth_window_s, clock=clock
        )

    def _recent(self, address: str) -> deque[float]:
        now = self._clock()
        times = self._failures.get(address)
        if times is None:
            return deque()
        while times and times[0] <= now - self.window_s:
            times.popleft()
        if not times:
            del self._failures[address]
        return times

    def retry_after(self, address: str) -> float | None:
        """Seconds until ``address`` may try again, or ``None`` if it may now."""
        with self._lock:
            times = self._recent(address)
            if len(times) < self.max_failures:
                return None
            return times[-self.max_failures] + self.window_s - self._clock()

    def fail(self, address: str) -> int:
        """Count a wrong token from ``address``; how many it has within the window."""
        with self._lock:
            times = self._recent(address)
            if address not in self._failures:
                if len(self._failures) >= _MAX_ADDRESSES:
                    del self._failures[next(iter(self._failures))]
                self._failures[address] = times
            times.append(self._clock())
            return len(times)


def authenticate(
    tokens: Tokens, limiter: AuthLimiter, *, address: str, token: str | None, where: str
) -> Role:
    """The role of ``token`` presented from ``address`` (to ``where``, for the log).

    Raises ``TooManyAttemptsError`` while the address is held back (whatever the token),
    ``AuthError`` for a missing or wrong token; a wrong one is counted and logged with the
    address (never the token: it may be a typo of the real one)."""
    wait = limiter.retry_after(address)
    if wait is not None:
        raise TooManyAttemptsError(
            f"too many wrong tokens from {address}: try again in {math.ceil(wait)} s",
            retry_after_s=wait,
        )
    if not token:
        raise AuthError(
            "no token: send 'Authorization: Bearer TOKEN', add ?token=TOKEN, or open the "
            "landing page with ?token=TOKEN once (an operator, observer or experimenter "
            "token, printed by hri-console serve or set in HRI_*_TOKEN)"
        )
    role = tokens.role_of(token)
    if role is None:
        count = limiter.fail(address)
        log.warning(
            "wrong token from %s on %s (%d of %d allowed within %g s)",
            address,
            where,
            count,
            limiter.max_failures,
            limiter.window_s,
        )
        if count >= limiter.max_failures:
            log.warning(
                "holding back %s for %g s after %d wrong tokens", address, limiter.window_s, count
            )
        raise AuthError("the token is not one of this console's")
    return Role(role)


@dataclass(frozen=True, slots=True)
class FrontDoor:
    """What every port of the console checks a caller against: the settings (``Host``, TLS),
    the tokens, and one wrong-token limiter, so guesses on the HTTP port and on the viser
    port count together per address."""

    settings: Settings
    tokens: Tokens
    limiter: AuthLimiter

    def host_allowed(self, host_header: str | None) -> bool:
        """Whether ``host_header`` names this console (``host_allowed``)."""
        return host_allowed(host_header, self.settings)

    def authenticate(self, *, address: str, token: str | None, where: str) -> Role:
        """``authenticate`` with this door's tokens and limiter."""
        return authenticate(self.tokens, self.limiter, address=address, token=token, where=where)


def host_refusal(host: str | None) -> str:
    """What a refused ``Host`` is told."""
    if not host:
        return "no Host header: this console answers only requests that name it"
    return (
        f"Host {host!r} is not one this console answers to: open it by its address, or "
        "list the name with --allowed-hosts / HRI_ALLOWED_HOSTS"
    )


# -- pages: the token once in the URL, then in a cookie ------------------------------------


@dataclass(frozen=True, slots=True)
class PageVisitor:
    """Who opened a page: the role and token presented (``?token=`` or the cookie), and
    whether the token was wrong (``rejected``)."""

    role: Role | None
    token: str | None
    from_query: bool
    rejected: bool


def page_visitor(request: Request) -> PageVisitor:
    """The visitor of a page; a wrong token counts against the address as anywhere else
    (raises ``TooManyAttemptsError`` while it is held back)."""
    query = request.query_params.get("token")
    token = query or request.cookies.get(TOKEN_COOKIE)
    if not token:
        return PageVisitor(None, None, from_query=False, rejected=False)
    try:
        role = authenticate(
            request.app.state.tokens,
            request.app.state.auth_limiter,
            address=request.client.host if request.client else "unknown",
            token=token,
            where=f"GET {request.url.path}",
        )
    except TooManyAttemptsError:
        raise
    except AuthError:
        return PageVisitor(None, None, from_query=bool(query), rejected=True)
    return PageVisitor(role, token, from_query=bool(query), rejected=False)


def login_redirect(request: Request, token: str) -> Response:
    """To the same page without ``?token=``, the token now in an ``HttpOnly``,
    ``SameSite=Strict`` cookie (``Secure`` over HTTPS, a reverse proxy's included), so it
    leaves the address bar, the history and the ``Referer`` of every link."""
    url = url_without_token(request.url.path, request.query_params.multi_items())
    response = RedirectResponse(url, status_code=303, headers={"Cache-Control": "no-store"})
    response.headers.append(
        "set-cookie", cookie_header(token, secure=request.url.scheme == "https")
    )
    return response


def url_without_token(path: str, query: Iterable[tuple[str, str]]) -> str:
    """``path`` with ``query`` but its ``token``: where a login redirects to."""
    rest = [(key, value) for key, value in query if key != "token"]
    return path + (f"?{urlencode(rest)}" if rest else "")


def cookie_header(token: str | None, *, secure: bool) -> str:
    """The ``Set-Cookie`` value of the token's cookie (``HttpOnly``, ``SameSite=Strict``,
    ``Path=/``, ``Secure`` if asked), or (``None``) of the cookie dropped; both ports set
    it with this."""
    jar: SimpleCookie = SimpleCookie()
    jar[TOKEN_COOKIE] = token or ""
    morsel = jar[TOKEN_COOKIE]
    morsel["path"] = "/"
    morsel["httponly"] = True
    morsel["samesite"] = "strict"
    if secure:
        morsel["secure"] = True
    if token is None:
        morsel["max-age"] = 0
    return morsel.OutputString()


def cookie_token(cookie_header_value: str | None) -> str | None:
    """The token in a request's ``Cookie`` header, if any."""
    if not cookie_header_value:
        return None
    jar: SimpleCookie = SimpleCookie()
    try:
        jar.load(cookie_header_value)
    except CookieError:
        return None
    morsel = jar.get(TOKEN_COOKIE)
    return morsel.value if morsel is not None and morsel.value else None


def forget_token(response: Response) -> None:
    """Drop a cookie whose token is not (or no longer) one of the console's."""
    response.headers.append("set-cookie", cookie_header(None, secure=False))


# -- Host -----------------------------------------------------------------------------------


def _hostname(host_header: str) -> str | None:
    """The name in a ``Host`` header, lower case, without port or IPv6 brackets."""
    try:
        name = urlsplit(f"//{host_header}").hostname
    except ValueError:
        return None
    return name or None


def _is_ip(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


def host_allowed(host_header: str | None, settings: Settings) -> bool:
    """Whether a request naming ``host_header`` is for this console.

    Allowed: the loopback names, the bound address, ``allowed_hosts`` (``*.domain`` matching
    its subdomains), and, when bound to every interface (0.0.0.0, ::), any IP address: a
    DNS-rebinding page always names the attacker's domain, never an address."""
    if not host_header:
        return False
    name = _hostname(host_header)
    if name is None:
        return False
    bound = settings.host.strip("[]").lower()
    if name in _LOOPBACK_NAMES or name == bound or (_is_ip(name) and is_loopback(name)):
        return True
    if bound in ("0.0.0.0", "::", "") and _is_ip(name):
        return True
    for allowed in settings.allowed_hosts:
        allowed = allowed.strip("[]")
        if name == allowed or (allowed.startswith("*.") and name.endswith(allowed[1:])):
            return True
    return False


_Scope = MutableMapping[str, Any]
_Receive = Callable[[], Awaitable[MutableMapping[str, Any]]]
_Send = Callable[[MutableMapping[str, Any]], Awaitable[None]]


class HostCheck:
    """ASGI middleware: refuse every HTTP request and WebSocket handshake whose ``Host`` is
    not the console's (``host_allowed``) with a 400 naming the host and the setting."""

    def __init__(self, app: Callable[[_Scope, _Receive, _Send], Awaitable[None]]) -> None:
        self.app = app

    async def __call__(self, scope: _Scope, receive: _Receive, send: _Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        settings: Settings = scope["app"].state.settings
        host = next(
            (value.decode("latin-1") for key, value in scope["headers"] if key == b"host"), None
        )
        if host_allowed(host, settings):
            await self.app(scope, receive, send)
            return
        detail = host_refusal(host)
        log.warning("refused Host %r from %s", host, (scope.get("client") or ("?",))[0])
        if scope["type"] == "http":
            response = JSONResponse({"code": "host_not_allowed", "detail": detail}, 400)
            await response(scope, receive, send)
        else:
            await refuse_handshake(WebSocket(scope, receive, send), 400, detail)


# -- WebSocket handshakes -------------------------------------------------------------------


def origin_allowed(origin: str | None, host: str | None, settings: Settings) -> bool:
    """Whether a WebSocket handshake's ``Origin`` may connect (its ``Host`` checked before).

    No ``Origin`` (a program, not a browser page): yes, the token decides. A browser page:
    only one served by this console (same host and port, or the viser console's port on the
    same host) or listed in ``allowed_origins``.
    """
    if origin is None:
        return True
    if origin in settings.allowed_origins:
        return True
    parts = urlsplit(origin)
    if parts.scheme not in ("http", "https") or not parts.netloc or not host:
        return False
    if parts.netloc == host:
        return True
    hostname = urlsplit(f"//{host}").hostname
    return parts.hostname == hostname and parts.port == settings.viser_port


async def refuse_handshake(
    websocket: WebSocket, status: int, detail: str, headers: dict[str, str] | None = None
) -> None:
    """Refuse a WebSocket handshake with an HTTP status, before any message is read."""
    if "websocket.http.response" in websocket.scope.get("extensions", {}):
        body = {"code": status, "detail": detail}
        await websocket.send_denial_response(JSONResponse(body, status, headers=headers))
    else:
        await websocket.close(code=1008, reason=detail[:120])


def _client_address(websocket: WebSocket) -> str:
    return websocket.client.host if websocket.client else "unknown"


async def admit_websocket(websocket: WebSocket, *, operator: bool) -> Role | None:
    """The role a handshake may connect with, or ``None`` once it has been refused: a
    foreign ``Origin`` (403), an address held back (429), a missing or wrong token (401), an
    observer's token on the operator endpoint (403). The token comes from ``?token=`` or,
    for a page of this console, its cookie."""
    app = websocket.app
    settings: Settings = app.state.settings
    origin = websocket.headers.get("origin")
    if not origin_allowed(origin, websocket.headers.get("host"), settings):
        await refuse_handshake(
            websocket, 403, f"origin {origin!r} may not open this console's WebSocket"
        )
        return None
    token = websocket.query_params.get("token") or websocket.cookies.get(TOKEN_COOKIE)
    try:
        role = authenticate(
            app.state.tokens,
            app.state.auth_limiter,
            address=_client_address(websocket),
            token=token,
            where=websocket.url.path,
        )
        if operator and role is Role.OBSERVER:
            raise NotPermittedError("an observer token may connect to /ws/observer only")
    except TooManyAttemptsError as error:
        retry = str(math.ceil(error.retry_after_s))
        await refuse_handshake(websocket, 429, str(error), {"Retry-After": retry})
        return None
    except NotPermittedError as error:
        await refuse_handshake(websocket, 403, str(error))
        return None
    except AuthError as error:
        await refuse_handshake(websocket, 401, f"{error} (?token= on the WebSocket URL)")
        return None
    return role
