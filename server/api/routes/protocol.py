"""``GET /api/ws-schema``: the JSON Schema of the operator WebSocket protocol."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from server.api.protocol import ws_schema

router = APIRouter(tags=["protocol"])


@router.get("/ws-schema")
async def get_ws_schema() -> dict[str, Any]:
    """Both directions of ``/ws/operator`` and ``/ws/observer`` (docs/operator-protocol.md)."""
    return ws_schema()
