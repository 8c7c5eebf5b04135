"""``GET /api/status``: what the console is doing now."""

from __future__ import annotations

import time
from dataclasses import asdict
from typing import TYPE_CHECKING

from fastapi import APIRouter, Request
from pydantic import BaseModel, Field

from server.api.deps import AnyRole, RuntimeDep
from server.api.protocol import FaultModel, PoseModel
from server.api.routes._errors import responses
from server.api.routes.waypoint import Cell
from server.deliberation.ahead import AheadLevel
from server.runtime import Runtime
from server.trial import TrialState

if TYPE_CHECKING:  # the recorder imports the wire protocol from this package
    from server.recording import Recorder

router = APIRouter(tags=["status"])


class SceneOut(BaseModel):
    """The map of the session: the simulated robot's scene and start (``None`` for a real
    robot), the map's size in cells."""

    name: str | None
    start: int | None
    width: int
    height: int


class LinkHealthOut(BaseModel):
    """The robot link's counters, added up over reconnects (the simulator has only ``state``
    and ``packets_sent``, its moves)."""

    state: str
    packets_sent: int
    packets_received: int = Field(description="Valid packets (frames) from the robot.")
    crc_errors: int
    framing_errors: int = Field(
        description="Packets dropped for anything but the CRC (COBS, length, version, type)."
    )
    bad_payloads: int
    lost_packets: int = Field(description="Gaps in the robot's seq.")
    resyncs: int = Field(description="Times the robot's seq jumped back (it restarted).")
    reconnects: int
    last_heard_s: float | None = Field(
        description="Seconds since the last valid packet; null before the first."
    )


def link_health(runtime: Runtime) -> LinkHealthOut:
    """The active driver's link counters now."""
    health = runtime.bridge.driver.health()
    heard = health.last_heard
    counters = {name: value for name, value in asdict(health).items() if isinstance(value, int)}
    since = None if heard is None else round(max(0.0, time.monotonic() - heard), 3)
    return LinkHealthOut(state=health.state.value, last_heard_s=since, **counters)


class RecordingOut(BaseModel):
    """The recorder: where it writes, the session it records, how far behind it is."""

    database: str
    session_id: int | None
    written: int = Field(description="Items committed since the console started.")
    pending: int = Field(description="Events heard and not yet on disk.")
    lag_s: float = Field(description="How long the last batch's oldest event waited.")
    error: str | None = Field(
        description="Why writes fail now (they are retried; nothing is dropped); null: fine."
    )


class StatusOut(BaseModel):
    """The console's state (the same figures as the WebSocket's ``state``)."""

    mode: str
    pose: PoseModel | None
    holder: str | None
    estop: bool
    driver: str
    link: str
    link_health: LinkHealthOut
    coverage: float | None
    victims: list[tuple[int, int]]
    counts: dict[str, int]
    done: bool
    pending_prompt: int | None
    faults: list[FaultModel]
    waiting_for_operator: str | None
    scene: SceneOut
    clients: int
    viser_port: int | None
    recording: RecordingOut | None = Field(
        description="The recorder's state; null when this console records nothing."
    )
    trial_state: TrialState = Field(
        description="The trial: waiting_for_start (nothing moves), running, ended."
    )
    ahead: AheadLevel = Field(
        description="The way ahead: blocked means a forward move would collide."
    )
    ahead_reason: str = Field(description="Why, in plain words (show it as text).")
    waypoint: Cell | None = Field(
        description="The operator's waypoint [x, y] the robot drives to next (null: none)."
    )


@router.get("/status", responses=responses(401))
async def get_status(request: Request, runtime: RuntimeDep, _caller: AnyRole) -> StatusOut:
    """The console's state now."""
    recorder: Recorder | None = request.app.state.recorder
    snap = runtime.snapshot()
    scene = runtime.scene
    pose = snap.pose
    return StatusOut(
        mode=snap.mode.value,
        pose=PoseModel(x=pose.x, y=pose.y, heading=pose.heading.name) if pose else None,  # type: ignore[arg-type]
        holder=snap.holder,
        estop=snap.estop,
        driver=snap.driver,
        link=snap.link.value,
        link_health=link_health(runtime),
        coverage=snap.coverage,
        victims=list(snap.victims),
        counts=dict(snap.counts),
        done=snap.done,
        pending_prompt=snap.pending_prompt,
        faults=[
            FaultModel(code=code, text=text, latched=latched)  # type: ignore[arg-type]
            for code, text, latched in snap.faults
        ],
        waiting_for_operator=snap.waiting_for_operator,
        scene=SceneOut(
            name=None if scene is None else scene.name,
            start=None if scene is None else runtime.start_index,
            width=runtime.map_spec.width,
            height=runtime.map_spec.height,
        ),
        clients=len(runtime.clients),
        viser_port=runtime.viser_port,
        recording=None if recorder is None else RecordingOut(**asdict(recorder.status())),
        trial_state=runtime.trials.status().state,
        ahead=AheadLevel(snap.ahead),
        ahead_reason=snap.ahead_reason,
        waypoint=None if snap.waypoint is None else list(snap.waypoint),
    )
