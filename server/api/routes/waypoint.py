"""``/api/waypoint``: the operator's waypoint (the console's "Send robot to a cell"): read
it, set a known cell, clear it.

REST has no driving control of its own, so setting and clearing are the experimenter's here
(what needs driving control on the WebSocket, ``set_waypoint`` and ``clear_waypoint``, is
the experimenter's on REST, as for the mode); the runtime then checks the rest as for every
client (the trial running, the e-stop clear, the robot free to move, the robot driving
itself, the cell reachable) and refuses in plain words.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter
from pydantic import BaseModel, ConfigDict, Field

from server.api.deps import AnyRole, ExperimenterRole, RuntimeDep
from server.api.protocol import MapIndex
from server.api.routes._errors import responses
from server.runtime import Runtime

router = APIRouter(tags=["waypoint"])

Cell = Annotated[list[int], Field(min_length=2, max_length=2, description="[x, y]")]
"""A cell on the wire: [x, y]. (A list, not a tuple: a nullable tuple's ``prefixItems``
is read wrongly by some OpenAPI tools.)"""


class WaypointBody(BaseModel):
    """A known cell of the map: [x, y] (column east, row south)."""

    model_config = ConfigDict(extra="forbid")

    cell: list[MapIndex] = Field(min_length=2, max_length=2, description="[x, y]")


class WaypointOut(BaseModel):
    """The waypoint the robot drives to next (null: none); ``moves`` planned when it was set."""

    cell: Cell | None
    moves: int | None = Field(None, description="Moves planned to it (the answer to a PUT).")


def _now(runtime: Runtime, moves: int | None = None) -> WaypointOut:
    cell = runtime.waypoints.cell
    return WaypointOut(cell=None if cell is None else list(cell), moves=moves)


@router.get("/waypoint", responses=responses(401))
async def get_waypoint(runtime: RuntimeDep, _caller: AnyRole) -> WaypointOut:
    """The waypoint now."""
    return _now(runtime)


@router.put("/waypoint", responses=responses(401, 403, 409))
async def put_waypoint(
    body: WaypointBody, runtime: RuntimeDep, caller: ExperimenterRole
) -> WaypointOut:
    """Send the robot to ``cell`` next (experimenter). 409 ``waypoint_refused`` (not
    reachable, not mapped yet, outside the map, the robot is there: ``detail`` says which),
    ``operator_drives`` (teleop, or a take-over: the robot does not drive itself),
    ``estopped``, ``waiting_for_start``, ``trial_ended``, ``robot_fault``."""
    moves = await runtime.waypoints.set(caller, (body.cell[0], body.cell[1]))
    return _now(runtime, moves)


@router.delete("/waypoint", responses=responses(401, 403))
async def delete_waypoint(runtime: RuntimeDep, caller: ExperimenterRole) -> WaypointOut:
    """Forget the waypoint (experimenter): the robot goes on exploring by itself. With none
    set it does nothing."""
    await runtime.waypoints.clear(caller)
    return _now(runtime)
