"""``/api/faults`` and ``/api/reconnect``: what holds the robot, and the operator's answer."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter
from pydantic import BaseModel, ConfigDict

from server.api.deps import AnyRole, CommanderRole, RuntimeDep
from server.api.protocol import FaultModel, FaultName
from server.api.routes._errors import responses
from server.link_events import MapChoice
from server.runtime import Runtime

router = APIRouter(tags=["faults"])


class HoldOut(BaseModel):
    """The robot's unacknowledged faults and what, if anything, it waits for."""

    faults: list[FaultModel]
    waiting_for_operator: Literal["fault", "reconnect"] | None


class AckIn(BaseModel):
    """The fault to acknowledge (omitted or null: every active one)."""

    model_config = ConfigDict(extra="forbid")

    code: FaultName | None = None


class ReconnectIn(BaseModel):
    """``keep`` the belief map (the robot's pose as it reports it now) or ``clear`` it."""

    model_config = ConfigDict(extra="forbid")

    map: MapChoice


def _out(runtime: Runtime) -> HoldOut:
    snap = runtime.snapshot()
    return HoldOut(
        faults=[
            FaultModel(code=code, text=text, latched=latched)  # type: ignore[arg-type]
            for code, text, latched in snap.faults
        ],
        waiting_for_operator=snap.waiting_for_operator,  # type: ignore[arg-type]
    )


@router.get("/faults", responses=responses(401))
async def get_faults(runtime: RuntimeDep, _caller: AnyRole) -> HoldOut:
    """The active faults now."""
    return _out(runtime)


@router.post("/faults/ack", responses=responses(400, 401, 403, 409))
async def post_faults_ack(body: AckIn, runtime: RuntimeDep, caller: CommanderRole) -> HoldOut:
    """Acknowledge a fault, or all (operator or experimenter); 409 when none is active."""
    await runtime.commands.acknowledge_fault(caller, body.code)
    return _out(runtime)


@router.post("/reconnect/confirm", responses=responses(400, 401, 403, 409))
async def post_reconnect_confirm(
    body: ReconnectIn, runtime: RuntimeDep, caller: CommanderRole
) -> HoldOut:
    """Confirm a reconnect, keeping or clearing the map (operator or experimenter); 409
    when no reconnect waits."""
    await runtime.commands.confirm_reconnect(caller, body.map)
    return _out(runtime)
