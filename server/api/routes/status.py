"""``GET /api/status``: what the console is doing now."""

from __future__ import annotations

from fastapi import APIRouter
from pydantic import BaseModel

from server.api.deps import AnyRole, RuntimeDep
from server.api.protocol import PoseModel
from server.api.routes._errors import responses

router = APIRouter(tags=["status"])


class SceneOut(BaseModel):
    """The scene of the session: its name, the start used, its size in cells."""

    name: str
    start: int
    width: int
    height: int


class StatusOut(BaseModel):
    """The console's state (the same figures as the WebSocket's ``state``)."""

    mode: str
    pose: PoseModel | None
    holder: str | None
    estop: bool
    driver: str
    link: str
    coverage: float
    victims: list[tuple[int, int]]
    counts: dict[str, int]
    done: bool
    pending_prompt: int | None
    scene: SceneOut
    clients: int
    viser_port: int | None


@router.get("/status", responses=responses(401))
async def get_status(runtime: RuntimeDep, _caller: AnyRole) -> StatusOut:
    """The console's state now."""
    snap = runtime.snapshot()
    pose = snap.pose
    return StatusOut(
        mode=snap.mode,
        pose=PoseModel(x=pose.x, y=pose.y, heading=pose.heading.name) if pose else None,  # type: ignore[arg-type]
        holder=snap.holder,
        estop=snap.estop,
        driver=snap.driver,
        link=snap.link,
        coverage=snap.coverage,
        victims=list(snap.victims),
        counts=dict(snap.counts),
        done=snap.done,
        pending_prompt=snap.pending_prompt,
        scene=SceneOut(
            name=runtime.scene.name,
            start=runtime.start_index,
            width=runtime.scene.width,
            height=runtime.scene.height,
        ),
        clients=len(runtime.clients),
        viser_port=runtime.viser_port,
    )
