"""The error responses the routes declare in the OpenAPI document."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel

__all__ = ["HOST_REFUSED", "ErrorOut", "responses"]


class ErrorOut(BaseModel):
    """A refusal: ``code`` (stable, for programs) and ``detail`` (what was wrong and where)."""

    code: str
    detail: str


_TEXT = {
    401: "No token, or not one of this console's",
    403: "The token's role may not do this",
    400: "The body is not JSON, or the Host header is not one this console answers to",
    404: "Names a scene, start or robot port that is not there or cannot be reached",
    409: "Refused in the console's current state (e-stop, control, mode, robot)",
}


HOST_REFUSED = "The Host header is not one this console answers to (see --allowed-hosts)"


def responses(*codes: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI ``responses`` for the error codes a route may answer with."""
    return {code: {"model": ErrorOut, "description": _TEXT[code]} for code in codes}
