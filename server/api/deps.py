"""What every route and endpoint depends on: the runtime, the settings, the caller's role.

REST callers send their token as ``Authorization: Bearer TOKEN``; WebSocket clients as
``?token=TOKEN`` on the URL (browsers cannot set headers on a WebSocket handshake); a browser
that opened a page with ``?token=`` once sends the ``hri_token`` cookie instead (see
``server.api.gate``, which also counts and holds back wrong tokens per address).
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from server.api.gate import TOKEN_COOKIE, AuthLimiter, authenticate, origin_allowed
from server.control import Client, Role, role_title
from server.errors import NotPermittedError
from server.runtime import Runtime
from server.settings import Settings, Tokens

__all__ = [
    "AnyRole",
    "CommanderRole",
    "ExperimenterRole",
    "RuntimeDep",
    "SettingsDep",
    "origin_allowed",
]

_bearer = HTTPBearer(
    auto_error=False,
    description="A role's token (operator, observer, …); a browser may send the hri_token "
    "cookie instead, set by the landing page.",
)


def get_runtime(request: Request) -> Runtime:
    """The app's runtime (started by the lifespan)."""
    runtime: Runtime = request.app.state.runtime
    return runtime


def get_settings(request: Request) -> Settings:
    """The settings the app was made with."""
    settings: Settings = request.app.state.settings
    return settings


RuntimeDep = Annotated[Runtime, Depends(get_runtime)]
SettingsDep = Annotated[Settings, Depends(get_settings)]


def _caller(request: Request, credentials: HTTPAuthorizationCredentials | None) -> Client:
    tokens: Tokens = request.app.state.tokens
    limiter: AuthLimiter = request.app.state.auth_limiter
    token = credentials.credentials if credentials else request.cookies.get(TOKEN_COOKIE)
    role = authenticate(
        tokens,
        limiter,
        address=request.client.host if request.client else "unknown",
        token=token,
        where=f"{request.method} {request.url.path}",
    )
    return Client(name=f"{role_title(role)} (REST)", role=role, keepalive=False)


def any_role(
    request: Request,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> Client:
    """Any authenticated caller."""
    return _caller(request, credentials)


def commander_role(
    request: Request,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> Client:
    """An operator or an experimenter (resetting the e-stop)."""
    client = _caller(request, credentials)
    if client.role is Role.OBSERVER:
        raise NotPermittedError(
            "observers may set the e-stop but change nothing else; use an operator or "
            "experimenter token"
        )
    return client


def experimenter_role(
    request: Request,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> Client:
    """The experimenter only: REST has no control lock of its own, so what would need driving
    control on the WebSocket (mode, weights) and what changes the robot (bridge, scene) is the
    experimenter's."""
    client = _caller(request, credentials)
    if client.role is not Role.EXPERIMENTER:
        raise NotPermittedError(
            f"this needs the experimenter's token; yours is the {client.role.value}'s"
        )
    return client


AnyRole = Annotated[Client, Depends(any_role)]
CommanderRole = Annotated[Client, Depends(commander_role)]
ExperimenterRole = Annotated[Client, Depends(experimenter_role)]
