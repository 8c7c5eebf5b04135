"""A recorded item back as the typed event it was: the replay's way from the stored wire
JSON (``server.recording.rows``) to the ``server.events`` bodies the console renders.

A ``state`` item becomes the ``StateSnapshot`` it was encoded from, field for field (a
snapshot read back compares equal to the live one); a ``map_update`` its cells as
``CellBelief`` values; a ``prompt`` the ``Prompt`` with its thermal crop; every other event
message the body of its ``kind``, each field converted by the body's own annotations, so a
new event kind replays without a line here. Frames and video come back with the images
stored with them (or the last ones stored before, which the caller passes), since images
are sampled (``record_images_hz``).
"""

from __future__ import annotations

import dataclasses
import enum
import math
import types
import typing
from functools import cache
from typing import Any

import numpy as np

import server.events as events
from robot_bridge.types import Heading, LinkState, Odometry, Pose, SensorFrame, VideoFrame
from server import link_events, trial_events
from server.control import Role
from server.deliberation.cells import CellBelief
from server.deliberation.decisions import Mode, Prompt, PromptKind, PromptResponse
from server.driving import DrivingState
from server.events import EventBody, PromptClosed, StateSnapshot
from server.recording.errors import RecordingError
from server.recording.images import Blob, decode
from server.trial import TrialEndReason, TrialState, TrialStatus, TrialSummary

__all__ = [
    "BODY_KINDS",
    "DECODING_ERRORS",
    "Images",
    "body_of",
    "frame_of",
    "images_of",
    "map_cells_of",
    "pose_of",
    "prompt_of",
    "state_of",
    "unreadable",
    "video_of",
]

Images = dict[str, np.ndarray]
"""A stored item's images by blob name (``depth``, ``thermal``, ``front``, ``rear``,
``points``), decoded."""


@cache
def _bodies() -> dict[str, type[EventBody]]:
    found: dict[str, type[EventBody]] = {}
    for module in (events, trial_events, link_events):
        for name in module.__all__:
            value = getattr(module, name)
            if isinstance(value, type) and issubclass(value, EventBody) and value is not EventBody:
                found[value.kind] = value
    return found


BODY_KINDS: frozenset[str] = frozenset(_bodies())
"""Every kind of event the console publishes (an item's ``kind``)."""


def pose_of(value: Any) -> Pose | None:
    """A pose as the wire writes it (``{"x", "y", "heading": "N"}``), or ``None``."""
    if value is None:
        return None
    return Pose(int(value["x"]), int(value["y"]), Heading[value["heading"]])


def state_of(payload: dict[str, Any]) -> StateSnapshot:
    """The snapshot a ``state`` message was encoded from (``protocol.state_message``)."""
    control = payload["control"]
    utilities = payload["utilities"]
    return StateSnapshot(
        pose=pose_of(payload["pose"]),
        mode=Mode(payload["mode"]),
        holder=control["holder"],
        holder_role=None if control["role"] is None else Role(control["role"]),
        estop=bool(payload["estop"]),
        driver=payload["link"]["driver"],
        link=LinkState(payload["link"]["state"]),
        coverage=payload["coverage"],
        victims=tuple((int(x), int(y)) for x, y in payload["victims"]),
        counts=tuple((str(k), int(v)) for k, v in payload["counts"].items()),
        moving=bool(payload["moving"]),
        operator_driving=bool(payload["operator_driving"]),
        done=bool(payload["done"]),
        pending_prompt=payload["pending_prompt"],
        last_command_id=payload["last_command_id"],
        utilities=None if utilities is None else tuple((k, float(u)) for k, u in utilities.items()),
        direction=payload["direction"],
        faults=tuple((f["code"], f["text"], bool(f["latched"])) for f in payload["faults"]),
        waiting_for_operator=payload["waiting_for_operator"],
        trial=trial_of(payload.get("trial")),
        # Recordings made before the driving state existed lack these three.
        driving=DrivingState(payload.get("driving", DrivingState.ROBOT.value)),
        estop_by=payload.get("estop_by"),
        takeover_resolved=bool(payload.get("takeover_resolved", False)),
        waypoint=None if payload.get("waypoint") is None else tuple(payload["waypoint"]),
        ahead=payload.get("ahead", "clear"),
        ahead_reason=payload.get("ahead_reason", ""),
    )


def trial_of(value: dict[str, Any] | None) -> TrialStatus | None:
    """The trial a ``state`` message shows (``api.trial_models.trial_model``); ``None``
    for a recording made before trials existed."""
    if value is None:
        return None
    summary = value["summary"]
    reason = value["end_reason"]
    return TrialStatus(
        state=TrialState(value["state"]),
        elapsed_s=float(value["elapsed_s"]),
        started_at=value["started_at"],
        ended_at=value["ended_at"],
        time_limit_s=value["time_limit_s"],
        started_by=value["started_by"],
        ended_by=value["ended_by"],
        end_reason=None if reason is None else TrialEndReason(reason),
        handovers=int(value["handovers"]),
        summary=None if summary is None else TrialSummary(**summary),
    )


def map_cells_of(payload: dict[str, Any]) -> tuple[tuple[int, int, int], ...]:
    """A ``map_update``'s cells as ``(x, y, CellBelief value)``."""
    return tuple((int(x), int(y), int(CellBelief[name.upper()])) for x, y, name in payload["cells"])


def prompt_of(payload: dict[str, Any]) -> Prompt:
    """The prompt a ``prompt`` message asked, its thermal crop back as a kelvin array."""
    crop = payload["thermal_crop"]
    kelvin = None
    if crop is not None:
        kelvin = np.asarray(crop["kelvin"], dtype=np.float32).reshape(crop["height"], crop["width"])
    cell = payload["cell"]
    return Prompt(
        id=int(payload["prompt_id"]),
        kind=PromptKind(payload["kind"]),
        reason=payload["reason"],
        cell=None if cell is None else (int(cell[0]), int(cell[1])),
        p=payload["p"],
        thermal_crop=kelvin,
    )


def _convert(value: Any, hint: Any) -> Any:
    """``value`` (plain JSON, as ``protocol._plain`` wrote it) as the type ``hint`` names."""
    origin = typing.get_origin(hint)
    if origin in (types.UnionType, typing.Union):
        if value is None:
            return None
        options = [a for a in typing.get_args(hint) if a is not type(None)]
        return _convert(value, options[0])
    if origin is tuple:
        args = typing.get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0]) for v in value)
        return tuple(_convert(v, a) for v, a in zip(value, args, strict=True))
    if hint is Pose:
        return pose_of(value)
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        return hint(value)
    if hint in (int, float, bool, str):
        return hint(value)
    if hint is TrialSummary:
        return TrialSummary(**value)
    return value


def body_of(kind: str, payload: dict[str, Any]) -> EventBody | None:
    """The body of a stored non-telemetry item (``None``: a kind this software does not
    know, written by a newer one; it is shown on the timeline, not rendered)."""
    if kind == "map_changed":
        return events.MapChanged(map_cells_of(payload))
    if kind == "prompt_opened":
        return events.PromptOpened(prompt_of(payload))
    if kind == "prompt_closed":
        response = payload["response"]
        return PromptClosed(
            int(payload["prompt_id"]),
            None if response is None else PromptResponse(response),
            payload["by"],
            payload["reason"],
        )
    if kind == "state":
        return state_of(payload)
    body = _bodies().get(kind)
    if body is None:
        return None
    hints = typing.get_type_hints(body)
    data = payload["data"]
    fields = {
        f.name: _convert(data[f.name], hints[f.name])
        for f in dataclasses.fields(body)  # type: ignore[arg-type]
        if f.name in data
    }
    return body(**fields)


def images_of(blobs: list[Blob]) -> Images:
    """The stored images of one item, decoded (depth in mm, thermal in kelvin)."""
    return {b.name: decode(b.media_type, b.data, b.scale) for b in blobs}


_NO_IMAGE = np.zeros((24, 32), dtype=np.float32)


def frame_of(payload: dict[str, Any], images: Images) -> SensorFrame:
    """A ``frame`` item as a sensor frame: its own fields and ``images`` (the item's own,
    or the last stored before it: images are sampled; none stored: blank)."""
    odometry = payload["odometry"]
    return SensorFrame(
        time=float(payload["time"]),
        pose=pose_of(payload["pose"]),
        depth_mm=images.get("depth", _NO_IMAGE),
        ir_mm=np.array(
            [math.inf if v is None else float(v) for v in payload["ir_mm"]], dtype=np.float64
        ),
        thermal_k=images.get("thermal", _NO_IMAGE),
        odometry=None
        if odometry is None
        else Odometry(int(odometry["x_mm"]), int(odometry["y_mm"]), float(odometry["heading_deg"])),
        points=images.get("points"),
        front_camera=images.get("front"),
        rear_camera=images.get("rear"),
        moving=bool(payload["moving"]),
        estop=bool(payload["estop"]),
        battery_mv=payload["battery_mv"],
    )


def video_of(payload: dict[str, Any], images: Images) -> VideoFrame | None:
    """A ``video`` item with ``images`` (its own or the last stored before it); ``None``
    while no camera image was stored yet."""
    front = images.get("front")
    if front is None:
        return None
    place = payload["place"]
    return VideoFrame(
        time=float(payload["time"]),
        front=front,
        rear=images.get("rear"),
        thermal_k=images.get("thermal"),
        place=None if place is None else (float(place[0]), float(place[1]), float(place[2])),
        moving=bool(payload["moving"]),
    )


DECODING_ERRORS = (KeyError, ValueError, TypeError, IndexError, AttributeError)
"""What reading a payload of the wrong shape raises (turned into ``unreadable``)."""


def unreadable(
    path: object, session_id: int, seq: int, kind: str, error: Exception
) -> RecordingError:
    """The ``RecordingError`` of an item that cannot be read back, naming file, session and
    item."""
    return RecordingError(
        f"{path}: session {session_id}, item {seq} ({kind}) cannot be read back "
        f"({type(error).__name__}: {error}); the file was changed by another program or "
        "written by an incompatible version of the console",
        code="bad_item",
    )
