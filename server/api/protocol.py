"""The operator WebSocket protocol (``/ws/operator``, ``/ws/observer``): every message a
pydantic model, client and server messages each a union discriminated by ``type``.

JSON text frames only. Every client message may carry an ``id`` (an integer the client
picks); the server's ``ack``, ``error`` and ``pong`` replies echo it. The JSON Schema of both
directions is served at ``/api/ws-schema``; ``docs/operator-protocol.md`` explains it.
"""

from __future__ import annotations

import dataclasses
import enum
import re
from collections import OrderedDict
from typing import Annotated, Any, Literal, get_args

import numpy as np
from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field, TypeAdapter

from robot_bridge.types import Action, Pose
from server.api.trial_models import TrialModel, trial_model
from server.control import Role
from server.deliberation.ahead import AheadLevel
from server.deliberation.cells import CellBelief
from server.deliberation.decisions import Mode, Prompt, PromptKind, PromptResponse
from server.driving import DrivingState
from server.events import (
    Event,
    FrameSensed,
    MapChanged,
    PromptClosed,
    PromptOpened,
    StateSnapshot,
    VideoCaptured,
)
from server.link_events import MapChoice

__all__ = [
    "CLIENT_MESSAGE",
    "PROTOCOL_VERSION",
    "SERVER_MESSAGE",
    "ClientMessage",
    "Count",
    "EventTexts",
    "MapIndex",
    "Number",
    "ServerMessage",
    "encode_event",
    "map_message",
    "prompt_message",
    "ws_schema",
]

PROTOCOL_VERSION = 1

# The closed sets of strings on the wire are the server's enums (their values), so a new
# action, mode or answer cannot be missed here. Two are names, not values: a fault's code
# (FaultCode numbers them on the serial link) and a heading (Heading numbers them).
FaultName = Literal["WATCHDOG", "MOTOR", "SENSOR", "LOW_BATTERY"]
HeadingName = Literal["N", "E", "S", "W"]


def _not_bool(value: Any) -> Any:
    # JSON true/false are not numbers, though pydantic's lax mode would read them as 1/0.
    if isinstance(value, bool):
        raise ValueError(f"{value!r} is a boolean, not a number")
    return value


Number = Annotated[float, BeforeValidator(_not_bool)]
"""A JSON number (an integer written 3.0 is fine; ``true`` is not)."""
Count = Annotated[int, BeforeValidator(_not_bool)]
"""A JSON integer (``3.0`` is fine; ``true`` is not)."""
Weight = Annotated[Number, Field(gt=0, allow_inf_nan=False, le=1e6)]


class _Message(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class _Request(_Message):
    id: Count | None = Field(
        None, ge=0, le=2**53, description="Chosen by the client; echoed in ack/error/pong."
    )


# -- client → server ------------------------------------------------------------------------
CLIENT_NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9 ._-]{0,39}$"
"""A client's name: 1 to 40 letters, digits, spaces, ``.``, ``_`` or ``-``, starting with a
letter or digit. Names are shown in every viewer's page; nothing in them can be markup."""


def _client_name(value: Any) -> Any:
    if isinstance(value, str) and not re.fullmatch(CLIENT_NAME_PATTERN, value):
        raise ValueError(
            f"client name {value[:60]!r} is not allowed: use 1 to 40 letters, digits, "
            "spaces, '.', '_' or '-', starting with a letter or digit (e.g. 'teleop page')"
        )
    return value


class Hello(_Request):
    """Introduce the client (shown to the other operators and in the session log)."""

    type: Literal["hello"]
    client: Annotated[str, AfterValidator(_client_name)] = Field(
        json_schema_extra={"pattern": CLIENT_NAME_PATTERN}
    )
    version: str = Field("", max_length=40, pattern=r"^[A-Za-z0-9._+-]*$")


class Teleop(_Request):
    """Drive one step (a cell forward or back, a 90° turn) or ``stop`` now. Needs control."""

    type: Literal["teleop"]
    action: Action


class TagVictim(_Request):
    """Tag a victim in the cell the robot faces (teleop, or while driving after a takeover)."""

    type: Literal["tag"]


class TakeControl(_Request):
    """Take driving control (refused while another operator holds it, unless experimenter)."""

    type: Literal["take_control"]


class ReleaseControl(_Request):
    """Let go of driving control (a step under way stops)."""

    type: Literal["release_control"]


class HandBack(_Request):
    """After accepting a take-over: give the driving back to the robot ("Hand back to
    robot"). Needs control (or the experimenter role); refused when no take-over is under
    way (``no_takeover``)."""

    type: Literal["hand_back"]


class PromptResponseMessage(_Request):
    """Answer an open prompt once: ``tag``/``reject`` (victim), ``N``/``E``/``S``/``W``
    (direction), ``take_control``/``reject`` (takeover)."""

    type: Literal["prompt_response"]
    prompt_id: Count = Field(ge=0, le=2**53)
    response: PromptResponse


class SetMode(_Request):
    """Switch the mode (needs control, or the experimenter role)."""

    type: Literal["set_mode"]
    mode: Mode


class SetWeights(_Request):
    """Set the exploration weights w_l (terrain, eq. 8), w_p (neighbours, eq. 9), w_q (travel,
    eq. 10); each positive and finite."""

    type: Literal["set_weights"]
    w_l: Weight
    w_p: Weight
    w_q: Weight


class EStop(_Request):
    """Emergency stop: latched until an operator or experimenter resets it. Any client."""

    type: Literal["estop"]


class ResetEStop(_Request):
    """Clear the e-stop latch (operator or experimenter)."""

    type: Literal["reset_estop"]


class AckFault(_Request):
    """Acknowledge the robot's fault ``code`` (omitted: every active one); moves are allowed
    and the controller goes on once none is left. Operator or experimenter, no control
    needed; observers may not."""

    type: Literal["ack_fault"]
    code: FaultName | None = None


class ConfirmReconnect(_Request):
    """After the robot's link came back: ``keep`` the belief map (the robot's pose is taken
    as it reports it now) or ``clear`` it (a fresh map). Until then nothing moves. Operator
    or experimenter, no control needed; observers may not."""

    type: Literal["confirm_reconnect"]
    map: MapChoice


class StartTrial(_Request):
    """Press Start: the robot may move and the trial clock runs. Operator or experimenter, no
    control needed; refused while it runs, once it ended, or while the e-stop is latched."""

    type: Literal["start_trial"]


class EndTrial(_Request):
    """Press End: the robot stops, the counts are frozen and the summary goes out (the
    ``trial_ended`` event, the state's ``trial.summary``). Operator or experimenter."""

    type: Literal["end_trial"]


MapIndex = Annotated[int, Field(ge=0, le=100_000), BeforeValidator(_not_bool)]
"""A column or row of the map (whether it is inside this map is the runtime's check)."""


class SetWaypoint(_Request):
    """Send the robot to the known cell ``cell`` [x, y] next (the console's map click).
    Needs control (or the experimenter role); refused ``waypoint_refused`` (not reachable,
    not mapped yet, outside the map, the robot is there) or ``operator_drives``."""

    type: Literal["set_waypoint"]
    cell: tuple[MapIndex, MapIndex]


class ClearWaypoint(_Request):
    """Forget the waypoint: the robot goes on exploring by itself. Needs control (or the
    experimenter role); with no waypoint it does nothing."""

    type: Literal["clear_waypoint"]


class Ping(_Request):
    """Keep the link alive (the driving client: at least every 200 ms while a step runs)."""

    type: Literal["ping"]


ClientMessage = Annotated[
    Hello
    | Teleop
    | TagVictim
    | TakeControl
    | ReleaseControl
    | HandBack
    | PromptResponseMessage
    | SetMode
    | SetWeights
    | EStop
    | ResetEStop
    | AckFault
    | ConfirmReconnect
    | StartTrial
    | EndTrial
    | SetWaypoint
    | ClearWaypoint
    | Ping,
    Field(discriminator="type"),
]
CLIENT_MESSAGE: TypeAdapter[Any] = TypeAdapter(ClientMessage)
CLIENT_TYPES: tuple[str, ...] = tuple(
    get_args(model.model_fields["type"].annotation)[0]
    for model in get_args(get_args(ClientMessage)[0])
)
"""Every client message's ``type``, in the order of ``ClientMessage`` (taken from it)."""


# -- server → client ------------------------------------------------------------------------
class PoseModel(_Message):
    """The robot's cell (column ``x`` east, row ``y`` south) and heading."""

    x: int
    y: int
    heading: HeadingName


class Welcome(_Message):
    """First message after the handshake: who the server thinks you are, and its limits."""

    type: Literal["welcome"] = "welcome"
    protocol: int
    client_id: int
    role: Role
    mode: Mode
    deadman_ms: int
    keepalive_ms: int
    command_max_age_ms: int
    max_message_bytes: int
    max_messages_per_s: int


class ControlState(_Message):
    """Who drives: the holder's label and role, and whether it is you."""

    holder: str | None
    role: Role | None
    you: bool


class FaultModel(_Message):
    """A robot fault nobody has acknowledged yet."""

    code: FaultName
    text: str = Field(description="The robot's own words: show them as text, never as markup.")
    latched: bool = Field(description="Every move is refused until it is acknowledged.")


class State(_Message):
    """The console's state (at ``state_hz``, and at once after each of your commands)."""

    type: Literal["state"] = "state"
    seq: int
    time: float
    pose: PoseModel | None
    mode: Mode
    control: ControlState
    estop: bool
    link: dict[str, str]
    coverage: float | None = Field(
        description="Share of the scene explored, 0…1 (SCENES.md); a simulated robot's only "
        "(ground truth), null for a real robot."
    )
    victims: list[tuple[int, int]]
    counts: dict[str, int]
    moving: bool
    operator_driving: bool
    done: bool
    pending_prompt: int | None
    last_command_id: int | None
    utilities: dict[str, float] | None
    direction: str | None
    faults: list[FaultModel] = Field(
        description="The robot's unacknowledged faults, oldest first (show a banner)."
    )
    waiting_for_operator: Literal["fault", "reconnect"] | None = Field(
        description="What holds the robot: ack_fault or confirm_reconnect is due; null: none."
    )
    trial: TrialModel | None = Field(
        None, description="The session's trial: the robot moves only while it runs."
    )
    driving: DrivingState = Field(
        DrivingState.ROBOT,
        description="Who drives now: estopped, waiting_for_start, trial_ended, operator (the "
        "control holder), nobody (an operator's turn, nobody holds control), robot.",
    )
    estop_by: str | None = Field(None, description="Who latched the e-stop, while latched.")
    takeover_resolved: bool = Field(
        False,
        description="During a take-over: one of the operator's moves went through; they may "
        "hand back when they choose.",
    )
    waypoint: tuple[int, int] | None = Field(
        None, description="The operator's waypoint the robot drives to next (null: none)."
    )
    ahead: AheadLevel = Field(
        AheadLevel.CLEAR,
        description="The way ahead: blocked means a forward move would collide.",
    )
    ahead_reason: str = Field("", description="Why, in plain words (show it as text).")


class MapUpdate(_Message):
    """Cells of the belief map whose category changed (``full``: every cell)."""

    type: Literal["map_update"] = "map_update"
    seq: int
    width: int
    height: int
    full: bool
    cells: list[tuple[int, int, str]]


class ThermalCrop(_Message):
    """The thermal image the robot judged by, kelvin, row-major."""

    width: int
    height: int
    kelvin: list[float]


class PromptMessage(_Message):
    """An HC request: answer it with ``prompt_response`` (once)."""

    type: Literal["prompt"] = "prompt"
    seq: int
    prompt_id: int
    kind: PromptKind
    reason: str
    cell: tuple[int, int] | None
    p: float | None
    options: list[str]
    thermal_crop: ThermalCrop | None


class PromptClosedMessage(_Message):
    """A prompt was answered (``response``) or withdrawn (``response`` null)."""

    type: Literal["prompt_closed"] = "prompt_closed"
    seq: int
    prompt_id: int
    response: str | None
    by: str
    reason: str


class EventMessage(_Message):
    """Anything else that happened (``kind``: ``move_finished``, ``mode_changed``, …)."""

    type: Literal["event"] = "event"
    seq: int
    time: float
    kind: str
    data: dict[str, Any]


class Ack(_Message):
    """Your message ``of`` type was accepted."""

    type: Literal["ack"] = "ack"
    id: int | None
    of: str


class ErrorMessage(_Message):
    """Your message was refused: ``code`` (stable), ``detail`` (what and where)."""

    type: Literal["error"] = "error"
    code: str
    detail: str
    id: int | None = None
    of: str | None = None


class Pong(_Message):
    """Reply to ``ping``."""

    type: Literal["pong"] = "pong"
    id: int | None
    server_time: float


ServerMessage = Annotated[
    Welcome
    | State
    | MapUpdate
    | PromptMessage
    | PromptClosedMessage
    | EventMessage
    | Ack
    | ErrorMessage
    | Pong,
    Field(discriminator="type"),
]
SERVER_MESSAGE: TypeAdapter[Any] = TypeAdapter(ServerMessage)


def ws_schema() -> dict[str, Any]:
    """The JSON Schema of both directions (served at ``/api/ws-schema``)."""
    return {
        "protocol": PROTOCOL_VERSION,
        "client_to_server": CLIENT_MESSAGE.json_schema(),
        "server_to_client": SERVER_MESSAGE.json_schema(),
    }


# -- events → messages ----------------------------------------------------------------------
def _pose(pose: Pose | None) -> PoseModel | None:
    if pose is None:
        return None
    return PoseModel(x=pose.x, y=pose.y, heading=pose.heading.name)  # type: ignore[arg-type]


def _plain(value: Any) -> Any:
    """A JSON-ready copy of an event field."""
    if isinstance(value, Pose):
        return {"x": value.x, "y": value.y, "heading": value.heading.name}
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return None
    if dataclasses.is_dataclass(value) and not isinstance(value, type):  # a trial's summary
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    return value


def prompt_message(seq: int, prompt: Prompt) -> PromptMessage:
    """The ``prompt`` message of ``prompt``."""
    crop = None
    if prompt.thermal_crop is not None:
        image = np.asarray(prompt.thermal_crop, dtype=np.float32)
        crop = ThermalCrop(
            width=int(image.shape[1]) if image.ndim == 2 else int(image.size),
            height=int(image.shape[0]) if image.ndim == 2 else 1,
            kelvin=[round(float(k), 2) for k in image.ravel()],
        )
    return PromptMessage(
        seq=seq,
        prompt_id=prompt.id,
        kind=prompt.kind,
        reason=prompt.reason,
        cell=prompt.cell,
        p=prompt.p,
        options=[o.value for o in prompt.options],
        thermal_crop=crop,
    )


def map_message(
    seq: int, width: int, height: int, cells: tuple[tuple[int, int, int], ...], *, full: bool
) -> MapUpdate:
    """A ``map_update`` naming each cell's category (``open_visited``, ``victim``, …)."""
    return MapUpdate(
        seq=seq,
        width=width,
        height=height,
        full=full,
        cells=[(x, y, CellBelief(c).name.lower()) for x, y, c in cells],
    )


def state_message(event: Event, body: StateSnapshot, client_label: str | None) -> State:
    """The ``state`` message of a snapshot, as seen by the client ``client_label``."""
    return State(
        seq=event.seq,
        time=event.time,
        pose=_pose(body.pose),
        mode=body.mode,
        control=ControlState(
            holder=body.holder,
            role=body.holder_role,
            you=body.holder is not None and body.holder == client_label,
        ),
        estop=body.estop,
        link={"driver": body.driver, "state": body.link.value},
        coverage=body.coverage,
        victims=list(body.victims),
        counts=dict(body.counts),
        moving=body.moving,
        operator_driving=body.operator_driving,
        done=body.done,
        pending_prompt=body.pending_prompt,
        last_command_id=body.last_command_id,
        utilities=dict(body.utilities) if body.utilities is not None else None,
        direction=body.direction,
        faults=[
            FaultModel(code=code, text=text, latched=latched)  # type: ignore[arg-type]
            for code, text, latched in body.faults
        ],
        waiting_for_operator=body.waiting_for_operator,  # type: ignore[arg-type]
        trial=None if body.trial is None else trial_model(body.trial),
        driving=body.driving,
        estop_by=body.estop_by,
        takeover_resolved=body.takeover_resolved,
        waypoint=body.waypoint,
        ahead=AheadLevel(body.ahead),
        ahead_reason=body.ahead_reason,
    )


def encode_event(
    event: Event, *, width: int, height: int, client_label: str | None
) -> BaseModel | None:
    """The message a WebSocket client gets for ``event`` (``None``: not sent, e.g. frames)."""
    body = event.body
    if isinstance(body, StateSnapshot):
        return state_message(event, body, client_label)
    if isinstance(body, MapChanged):
        return map_message(event.seq, width, height, body.cells, full=False)
    if isinstance(body, PromptOpened):
        return prompt_message(event.seq, body.prompt)
    if isinstance(body, PromptClosed):
        return PromptClosedMessage(
            seq=event.seq,
            prompt_id=body.prompt_id,
            response=body.response.value if body.response is not None else None,
            by=body.by,
            reason=body.reason,
        )
    if isinstance(body, FrameSensed | VideoCaptured):
        return None
    assert dataclasses.is_dataclass(body)
    data = {f.name: _plain(getattr(body, f.name)) for f in dataclasses.fields(body)}
    return EventMessage(seq=event.seq, time=event.time, kind=body.kind, data=data)


class EventTexts:
    """Each event's JSON text, encoded once for all viewers of one app: a ``state`` twice
    at most, as its control holder sees it (``control.you``) and as everyone else does.
    Keeps the last ``keep`` events' texts (every viewer reads the same recent events); a
    viewer far behind gets its text encoded again."""

    def __init__(self, keep: int = 256) -> None:
        self.keep = keep
        self.encoded = 0
        """Texts encoded so far (for the tests: one per event and kind of viewer)."""
        self._texts: OrderedDict[tuple[int, bool], tuple[Event, str | None]] = OrderedDict()

    def text(
        self, event: Event, *, width: int, height: int, client_label: str | None
    ) -> str | None:
        """What the client ``client_label`` gets for ``event`` (``None``: nothing)."""
        body = event.body
        you = (
            isinstance(body, StateSnapshot)
            and body.holder is not None
            and body.holder == client_label
        )
        key = (id(event), you)
        cached = self._texts.get(key)
        if cached is not None and cached[0] is event:
            return cached[1]
        message = encode_event(
            event, width=width, height=height, client_label=client_label if you else None
        )
        text = None if message is None else message.model_dump_json()
        self.encoded += 1
        self._texts[key] = (event, text)
        while len(self._texts) > self.keep:
            self._texts.popitem(last=False)
        return text
