"""The pages FastAPI serves for the operator: ``/`` (the landing page) and ``/teleop``.

``/`` links to the viser console, the teleop page and the API docs, and says what the
presented token allows. A valid ``?token=`` on either page is moved into the ``hri_token``
cookie (``HttpOnly``, ``SameSite=Strict``) by a redirect to the same page without it.
``/teleop`` is a static page (no build step) that drives over ``/ws/operator`` with the
keyboard and the Gamepad API, with the viser console embedded beside it. Both know only
what the app holds: its tokens, the runtime's viser port and the settings' deadman clocks.
"""

from __future__ import annotations

import html
import json
from importlib import resources

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse, Response

from hri_web import replay_pages, study_pages
from hri_web.access import console_url
from hri_web.viser_page import VIEW_PATH
from server.api.gate import forget_token, login_redirect, page_visitor
from server.api.headers import page_policy
from server.settings import Settings

__all__ = ["ROLE_RIGHTS", "router"]

router = APIRouter(include_in_schema=False)
router.include_router(replay_pages.router)  # the landing page's Replay entry
router.include_router(study_pages.router)  # the experimenter's study pages

ROLE_RIGHTS = {
    "operator": "drive when you hold control, answer prompts, tag victims, set the mode and "
    "the exploration weights, e-stop and reset it",
    "experimenter": "everything an operator may, and take control from anyone; switch "
    "scenes and robots over REST",
    "observer": "see everything; drive nothing; e-stop (but not reset it)",
}
"""What each role's token allows, as the landing page says it."""

_PAGE_POLICY = page_policy(framed_by=())
"""The landing page: its own style sheet, no script at all, framed by nobody."""


_STYLE_SHEETS = frozenset({"teleop", "landing"})


def _static(name: str) -> str:
    return (resources.files("hri_web") / "static" / name).read_text(encoding="utf-8")


@router.get("/", response_class=HTMLResponse)
async def landing(request: Request) -> Response:
    """The landing page: links, and what the presented token allows."""
    visitor = page_visitor(request)
    if visitor.token and visitor.from_query:
        return login_redirect(request, visitor.token)
    role = visitor.role.value if visitor.role else None
    runtime = getattr(request.app.state, "runtime", None)
    viser_port = getattr(runtime, "viser_port", None)
    host = request.url.hostname or "127.0.0.1"
    settings: Settings = request.app.state.settings
    # No token in the link: the cookie this page set lets the console in (per host, not port).
    console = console_url(host, viser_port, tls=settings.tls) if viser_port else None
    if role is not None:
        rights = (
            f'<p class="role" id="role">Your token is the <b>{role}</b>\'s: you may '
            f"{ROLE_RIGHTS[role]}.</p>"
        )
    else:
        problem = "is not one of this console's" if visitor.rejected else "was not presented"
        rights = (
            f'<p class="role none" id="role">A token {problem}: the console and the teleop '
            "page will ask for one. Add <code>?token=…</code> (printed by "
            "<code>hri-console serve</code>) or enter it here:</p>"
            '<form method="get"><input name="token" size="30" placeholder="token" '
            'aria-label="token"> <button type="submit">Enter</button></form>'
        )
    teleop = "/teleop"
    links = []
    if console:
        links.append(
            f'<a class="big" id="console-link" href="{html.escape(console)}">3-D console</a>'
        )
    links.append(f'<a class="big" id="teleop-link" href="{teleop}">Teleop page</a>')
    links.append('<a class="big" id="replay-link" href="/replay">Replay</a>')
    links.append('<a class="big" id="study-link" href="/study">Studies</a>')
    links.append('<a class="big" id="docs-link" href="/docs">API docs</a>')
    body = (
        f"<!doctype html><html><head><meta charset='utf-8'><title>USAR HRI console</title>"
        "<link rel='stylesheet' href='/static/landing.css'></head><body><h1>USAR HRI console</h1>"
        "<p>An operator console for a semi-autonomous rescue robot: the 3-D map and sensor "
        "views (viser), a teleop page for keyboard and gamepad, and the REST/WebSocket API.</p>"
        f"{rights}<p>{''.join(links)}</p>"
        "<p>The WebSocket protocol: <code>/ws/operator</code>, <code>/ws/observer</code>; "
        'its schema at <a href="/api/ws-schema">/api/ws-schema</a>.</p></body></html>'
    )
    response = HTMLResponse(body, headers={"Content-Security-Policy": _PAGE_POLICY})
    if visitor.rejected:
        forget_token(response)
    return response


@router.get("/teleop", response_class=HTMLResponse)
async def teleop_page(request: Request) -> Response:
    """The keyboard and gamepad teleop page (its WebSocket carries the cookie)."""
    visitor = page_visitor(request)
    if visitor.token and visitor.from_query:
        return login_redirect(request, visitor.token)
    settings: Settings = request.app.state.settings
    runtime = getattr(request.app.state, "runtime", None)
    viser_port = getattr(runtime, "viser_port", None)
    console = None
    if viser_port and visitor.token:  # the cookie lets the frame in
        # The view-only console (``/view``): the page drives, the frame only shows.
        base = console_url(request.url.hostname or "127.0.0.1", viser_port, tls=settings.tls)
        console = base + VIEW_PATH.lstrip("/")
    config = {
        "viserPort": viser_port,
        "deadmanMs": round(settings.deadman_s * 1000),
        "keepaliveMs": round(settings.keepalive_s * 1000),
        "role": visitor.role.value if visitor.role else None,
        "tokenRejected": visitor.rejected,
        "consoleUrl": console,
    }
    # A data block, not a script (the policy runs no inline script); '<' escaped so no
    # value can close the block.
    data = json.dumps(config).replace("<", "\\u003c")
    page = _static("teleop.html").replace("/*CONFIG*/", data)
    host = request.url.hostname or "127.0.0.1"
    frames = []
    if config["viserPort"]:
        frames = [f"{scheme}://{host}:{config['viserPort']}" for scheme in ("http", "https")]
    policy = page_policy(frames=frames, framed_by=("'self'",))
    response = HTMLResponse(
        page, headers={"Content-Security-Policy": policy, "Cache-Control": "no-store"}
    )
    if visitor.rejected:
        forget_token(response)
    return response


@router.get("/static/teleop.js")
async def teleop_script() -> Response:
    """The teleop page's script."""
    return Response(_static("teleop.js"), media_type="application/javascript")


@router.get("/static/{name}.css")
async def style_sheet(name: str) -> Response:
    """The pages' style sheets (``teleop.css``, ``landing.css``)."""
    if name not in _STYLE_SHEETS:
        return Response("no such style sheet", status_code=404, media_type="text/plain")
    return Response(_static(f"{name}.css"), media_type="text/css")
