"""The operator's WebSocket commands, carried out: one ``ClientMessage`` in, the runtime's
command called, the reply out."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ValidationError

from robot_bridge.types import Action
from server.api.protocol import CLIENT_MESSAGE, CLIENT_TYPES, Pong
from server.control import Client
from server.deliberation.decisions import Mode, PromptResponse
from server.deliberation.exploration import ExplorationWeights
from server.errors import ConsoleError
from server.runtime import Runtime

__all__ = ["MessageError", "dispatch", "validate"]


class MessageError(ConsoleError):
    """A frame that is no valid ``ClientMessage``: ``code`` and a text that names the field."""

    code = "invalid_fields"


def validate(raw: dict[str, Any]) -> Any:
    """The ``ClientMessage`` in the JSON object ``raw``; ``MessageError`` names what is wrong
    (an unknown type, or up to five fields with their bad values)."""
    kind = raw["type"]
    if kind not in CLIENT_TYPES:
        raise MessageError(
            f"unknown message type {kind!r}; the types are: {', '.join(CLIENT_TYPES)}",
            code="unknown_type",
        )
    try:
        return CLIENT_MESSAGE.validate_python(raw)
    except ValidationError as error:
        faults = "; ".join(
            f"{'.'.join(str(p) for p in e['loc'][1:]) or 'message'}: {e['msg']}"
            f" (got {e.get('input')!r})"
            for e in error.errors()[:5]
        )
        raise MessageError(f"{kind}: {faults}") from None


async def dispatch(runtime: Runtime, client: Client, message: Any) -> BaseModel | None:
    """Carry out a valid ``ClientMessage`` of ``client``; the reply, if not a plain ``ack``.
    A refusal raises ``ConsoleError`` (or ``ValueError`` for a bad value)."""
    kind = message.type
    if kind == "ping":
        return Pong(id=message.id, server_time=runtime.clock())
    if kind == "hello":
        runtime.rename(client, message.client)
    elif kind == "teleop":
        await runtime.commands.teleop(client, Action(message.action), message.id)
    elif kind == "tag":
        await runtime.commands.operator_tag(client)
    elif kind == "take_control":
        await runtime.commands.take_control(client)
    elif kind == "release_control":
        await runtime.commands.release_control(client)
    elif kind == "hand_back":
        await runtime.commands.hand_back(client)
    elif kind == "prompt_response":
        await runtime.commands.answer(client, message.prompt_id, PromptResponse(message.response))
    elif kind == "set_mode":
        await runtime.commands.set_mode(client, Mode(message.mode))
    elif kind == "set_weights":
        weights = ExplorationWeights(message.w_l, message.w_p, message.w_q)
        await runtime.commands.set_weights(client, weights)
    elif kind == "estop":
        await runtime.commands.engage_estop(client)
    elif kind == "reset_estop":
        await runtime.commands.reset_estop(client)
    elif kind == "ack_fault":
        await runtime.commands.acknowledge_fault(client, message.code)
    elif kind == "confirm_reconnect":
        await runtime.commands.confirm_reconnect(client, message.map)
    elif kind == "start_trial":
        await runtime.trials.start(client)
    elif kind == "end_trial":
        await runtime.trials.end(client)
    elif kind == "set_waypoint":
        await runtime.waypoints.set(client, (message.cell[0], message.cell[1]))
    elif kind == "clear_waypoint":
        await runtime.waypoints.clear(client)
    return None
