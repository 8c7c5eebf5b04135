"""The FastAPI app factory: it only assembles (routers, error replies, the lifespan)."""

from __future__ import annotations

import contextlib
import gc
import math
from collections.abc import AsyncIterator, Callable, Sequence
from typing import TYPE_CHECKING, Protocol

from fastapi import APIRouter, FastAPI, Request
from fastapi.exception_handlers import http_exception_handler
from fastapi.responses import JSONResponse, Response
from starlette.exceptions import HTTPException
from starlette.routing import Route

from server.api import ws
from server.api.budget import TokenBudgets, seats
from server.api.gate import AuthLimiter, FrontDoor, HostCheck
from server.api.headers import SecurityHeaders
from server.api.protocol import EventTexts
from server.api.routes import (
    bridge,
    config,
    docs,
    estop,
    faults,
    mode,
    protocol,
    scene,
    sessions,
    status,
    studies,
    trial,
    waypoint,
)
from server.api.routes._errors import HOST_REFUSED, ErrorOut
from server.errors import (
    AuthError,
    ConsoleError,
    ControlError,
    NotPermittedError,
    RobotSetupError,
    TooManyAttemptsError,
)
from server.runtime import Runtime
from server.settings import Settings, Tokens, resolve_tokens

if TYPE_CHECKING:  # the recorder imports the wire protocol from this package
    from server.recording import Recorder

__all__ = ["Companion", "CompanionFactory", "create_app"]


class Companion(Protocol):
    """Something that runs beside the runtime for the app's life (the viser console)."""

    async def start(self) -> None: ...
    async def close(self) -> None: ...


CompanionFactory = Callable[[Runtime, FrontDoor], Companion]
"""Makes a companion of the started runtime, knowing the console's front door (its tokens,
``Host`` check and wrong-token limiter)."""

_STATUS: list[tuple[type[ConsoleError], int]] = [
    (TooManyAttemptsError, 429),
    (AuthError, 401),
    (NotPermittedError, 403),
    (RobotSetupError, 404),
    (ControlError, 409),
    (ConsoleError, 409),
]


def _status_of(error: ConsoleError) -> int:
    return next(code for kind, code in _STATUS if isinstance(error, kind))


def create_app(
    settings: Settings,
    runtime_factory: Callable[[], Runtime],
    *,
    tokens: Tokens | None = None,
    companions: Sequence[CompanionFactory] = (),
    routers: Sequence[APIRouter] = (),
    auth_limiter: AuthLimiter | None = None,
    recorder: Recorder | None = None,
) -> FastAPI:
    """The console's ASGI app. ``runtime_factory`` builds the runtime inside the lifespan
    (the event loop's own); the lifespan starts it and its ``companions``, and on shutdown
    stops the robot first, then the companions. ``routers`` are pages served beside the
    API (the landing and teleop pages). Every request passes the ``Host`` check first;
    wrong tokens are counted by ``auth_limiter`` (by default one made from ``settings``);
    ``recorder`` is the one the runtime records into (``/api/status`` reports on it)."""

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        runtime = runtime_factory()
        await runtime.start()
        app.state.runtime = runtime
        started: list[Companion] = []
        try:
            for make in companions:
                companion = make(runtime, app.state.door)
                await companion.start()
                started.append(companion)
            # A full collection holds every thread while it runs, the deadman's watch
            # included: 92 ms in one run of the 60 KB flood test, a STOP 602 ms after
            # silence in CI. What the console built to start is kept for its whole life, so
            # it is moved out of the collector's sight; full passes then scan only what
            # came since.
            gc.collect()
            gc.freeze()
            yield
        finally:
            gc.unfreeze()
            await runtime.close()
            for companion in reversed(started):
                await companion.close()

    app = FastAPI(
        title="USAR HRI console",
        version="0.1.0",
        summary="REST and WebSocket backend of a semi-autonomous rescue robot's console.",
        lifespan=lifespan,
        docs_url=None,  # served by routes.docs, with a Content-Security-Policy
        redoc_url=None,
        # The Host check (gate.HostCheck) answers any request: every route may get it.
        responses={400: {"model": ErrorOut, "description": HOST_REFUSED}},
    )
    app.add_middleware(SecurityHeaders)
    app.state.settings = settings
    app.state.tokens = tokens or resolve_tokens(settings)
    app.state.auth_limiter = auth_limiter or AuthLimiter.from_settings(settings)
    app.state.door = FrontDoor(settings, app.state.tokens, app.state.auth_limiter)
    app.state.seats = seats(settings)
    app.state.token_budgets = TokenBudgets(settings)
    app.state.event_texts = EventTexts()
    app.state.recorder = recorder
    app.add_middleware(HostCheck)

    @app.exception_handler(ConsoleError)
    async def console_error(_request: Request, error: ConsoleError) -> JSONResponse:
        status = _status_of(error)
        headers = {"WWW-Authenticate": "Bearer"} if status == 401 else None
        if isinstance(error, TooManyAttemptsError):
            headers = {"Retry-After": str(math.ceil(error.retry_after_s))}
        return JSONResponse({"code": error.code, "detail": str(error)}, status, headers=headers)

    @app.exception_handler(HTTPException)
    async def http_error(request: Request, error: HTTPException) -> Response:
        if error.status_code == 405:
            # Starlette lists only the first matching route's methods; a resource here has
            # one route per method, so name them all (RFC 9110: Allow lists every one).
            path = request.url.path
            allowed = sorted(
                {
                    method
                    for route in app.routes
                    if isinstance(route, Route) and route.path_regex.match(path)
                    for method in route.methods or ()
                }
            )
            return JSONResponse(
                {
                    "code": "method_not_allowed",
                    "detail": f"{request.method} {path}: use " + ", ".join(allowed),
                },
                405,
                headers={"Allow": ", ".join(allowed)},
            )
        if error.status_code in (204, 304):
            return await http_exception_handler(request, error)
        return JSONResponse(
            {"code": f"http_{error.status_code}", "detail": str(error.detail)},
            error.status_code,
            headers=error.headers,
        )

    for router in (
        status,
        config,
        mode,
        bridge,
        estop,
        faults,
        scene,
        sessions,
        studies,
        trial,
        protocol,
        waypoint,
    ):
        app.include_router(router.router, prefix="/api")
    app.include_router(docs.router)
    app.include_router(ws.router)
    for page in routers:
        app.include_router(page)
    return app
