"""What every route and endpoint depends on: the runtime, the settings, the caller's role.

REST callers send their token as ``Authorization: Bearer TOKEN``; WebSocket clients as
``?token=TOKEN`` on the URL (browsers cannot set headers on a WebSocket handshake).
"""

from __future__ import annotations

from typing import Annotated
from urllib.parse import urlsplit

from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from server.control import Client, Role
from server.errors import AuthError, NotPermittedError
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

_bearer = HTTPBearer(auto_error=False, description="A role's token (operator, observer, …).")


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
    if credentials is None:
        raise AuthError(
            "no token: send 'Authorization: Bearer TOKEN' with an operator, observer or "
            "experimenter token (printed by hri-console serve)"
        )
    role = tokens.role_of(credentials.credentials)
    if role is None:
        raise AuthError("the bearer token is not one of this console's tokens")
    return Client(name="rest", role=Role(role), keepalive=False)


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


def origin_allowed(origin: str | None, host: str | None, settings: Settings) -> bool:
    """Whether a WebSocket handshake's ``Origin`` may connect.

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
