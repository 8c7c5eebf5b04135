"""``GET /docs``: the API's Swagger UI, under a Content-Security-Policy of its own.

FastAPI's own page loads Swagger UI from its CDN and starts it with an inline script; here
the same page is served with a fresh nonce on that script, so the policy allows exactly it
and the CDN's files, and nothing else runs.
"""

from __future__ import annotations

import secrets
from urllib.parse import urlsplit

from fastapi import APIRouter, Request
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import HTMLResponse

from server.api.headers import page_policy

router = APIRouter(include_in_schema=False)

_SWAGGER_JS = "https://cdn.jsdelivr.net/npm/swagger-ui-dist@5/swagger-ui-bundle.js"
_SWAGGER_CSS = "https://cdn.jsdelivr.net/npm/swagger-ui-dist@5/swagger-ui.css"
_FAVICON = "https://fastapi.tiangolo.com/img/favicon.png"


def _origin(url: str) -> str:
    parts = urlsplit(url)
    return f"{parts.scheme}://{parts.netloc}"


@router.get("/docs")
async def swagger_ui(request: Request) -> HTMLResponse:
    """The interactive API documentation."""
    nonce = secrets.token_urlsafe(16)
    page = get_swagger_ui_html(
        openapi_url=request.app.openapi_url or "/openapi.json",
        title=f"{request.app.title} — API docs",
        swagger_js_url=_SWAGGER_JS,
        swagger_css_url=_SWAGGER_CSS,
        swagger_favicon_url=_FAVICON,
    )
    body = bytes(page.body).decode().replace("<script>", f'<script nonce="{nonce}">')
    policy = page_policy(
        scripts=(f"'nonce-{nonce}'", _origin(_SWAGGER_JS)),
        # Swagger UI sets style attributes as it renders: those need 'unsafe-inline' for
        # styles (never for scripts).
        styles=("'self'", _origin(_SWAGGER_CSS), "'unsafe-inline'"),
        images=("'self'", "data:", _origin(_FAVICON), _origin(_SWAGGER_JS)),
        framed_by=(),
    )
    return HTMLResponse(body, headers={"Content-Security-Policy": policy})
