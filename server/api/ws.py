"""The WebSocket endpoints ``/ws/operator`` and ``/ws/observer``.

Before any message is read, the handshake is checked (``server.api.gate.admit_websocket``): a
foreign ``Origin`` is refused (HTTP 403), a missing or wrong ``?token=`` or cookie too (HTTP
401, 429 after too many from one address), an observer's token on the operator endpoint as
well (403). Then each text frame is parsed as one ``ClientMessage``; whatever is
wrong with it gets an ``error`` reply naming the fault, and the connection keeps serving.
Frames over ``max_message_bytes`` close the connection (1009), frames nested over
``MAX_DEPTH`` get ``too_deep`` before the parser sees them, floods over
``max_messages_per_s`` get ``error`` replies and, at twice the rate, a close (1008). A stop
(``estop``, ``teleop`` ``stop``) is never refused for the rate and never waits: the reader
carries it out as it arrives, while every other command waits its turn in the connection's
worker (a move sent before a stop that overtook it is dropped). A viewer too slow to keep
up with the events it may not lose is closed with 1013 (reconnect).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import time
from typing import Any

from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from pydantic import BaseModel
from starlette.websockets import WebSocketState

from server.api import frames
from server.api.budget import Budget, Charge, Seats, TokenBudgets
from server.api.dispatch import MessageError, dispatch, validate
from server.api.frames import (
    CLOSE_FLOOD,
    CLOSE_TOO_BIG,
    CLOSE_TOO_SLOW,
    MAX_DEPTH,
    QUEUED_COMMANDS,
    REFUSAL_EVERY_S,
    STOP_BYTES,
    frame_size,
    is_stop,
    nesting_depth,
    request_id,
    stop_in,
)
from server.api.gate import admit_websocket, refuse_handshake
from server.api.protocol import (
    PROTOCOL_VERSION,
    Ack,
    ErrorMessage,
    EventTexts,
    Welcome,
    map_message,
    prompt_message,
    state_message,
)
from server.bus import SubscriptionOverflowError
from server.control import Client, Role
from server.errors import ConsoleError
from server.events import CommandDropped, Event
from server.runtime import Runtime
from server.settings import Settings

__all__ = ["router"]

router = APIRouter()
log = logging.getLogger(__name__)


@router.websocket("/ws/operator")
async def operator_endpoint(websocket: WebSocket) -> None:
    """Operators and experimenters: drive, answer prompts, set the mode; see everything."""
    await _serve(websocket, operator=True)


@router.websocket("/ws/observer")
async def observer_endpoint(websocket: WebSocket) -> None:
    """Observers (any role's token): see everything, drive nothing, may e-stop."""
    await _serve(websocket, operator=False)


async def _serve(websocket: WebSocket, *, operator: bool) -> None:
    app = websocket.app
    settings: Settings = app.state.settings
    runtime: Runtime = app.state.runtime
    role = await admit_websocket(websocket, operator=operator)
    if role is None:
        return
    budgets: TokenBudgets = app.state.token_budgets
    kind = "operator" if operator else "observer"
    open_seats: Seats = app.state.seats
    refusal: tuple[int, str, str] | None = None
    if not budgets.may_connect(role):
        refusal = (
            429,
            f"over {settings.max_connects_per_token_s} connections a second with this token: "
            "wait a second and connect again",
            "1",
        )
    elif not open_seats.take(kind):
        refusal = (
            503,
            f"all {open_seats.caps[kind]} {kind} connections of this console are taken: "
            "try again later",
            "5",
        )
    if refusal is not None:
        status, detail, retry_after = refusal
        await refuse_handshake(websocket, status, detail, {"Retry-After": retry_after})
        return
    try:
        shared = budgets.traffic(role)
        if not operator:
            role = Role.OBSERVER
        await websocket.accept()
        client = runtime.connect(None, role)
        texts: EventTexts = app.state.event_texts
        connection = _Connection(websocket, client, runtime, settings, shared, texts)
        try:
            await connection.run()
        finally:
            await runtime.disconnect(client)
    finally:
        open_seats.give_back(kind)


class _Connection:
    """One client's session: a sender task draining the bus, a receiver dispatching."""

    def __init__(
        self,
        websocket: WebSocket,
        client: Client,
        runtime: Runtime,
        settings: Settings,
        shared: Budget,
        texts: EventTexts,
    ) -> None:
        self.websocket = websocket
        self.client = client
        self.runtime = runtime
        self.settings = settings
        self._send_lock = asyncio.Lock()
        self._budget = Budget(settings.max_messages_per_s, settings.max_bytes_per_s)
        self._shared = shared
        self._texts = texts
        self._refused = 0
        self._told_at = -REFUSAL_EVERY_S
        self._closed = False
        self._queue: asyncio.Queue[tuple[int, dict[str, Any]]] = asyncio.Queue(QUEUED_COMMANDS)
        self._stops = 0
        """Stops carried out so far: a queued move from before the latest one is dropped."""

    async def send(self, message: BaseModel) -> None:
        """Send one message (serialised, one sender at a time)."""
        await self.send_text(message.model_dump_json())

    async def send_text(self, text: str) -> None:
        """Send one message's JSON text (one sender at a time)."""
        async with self._send_lock:
            if self._closed:
                return
            try:
                await self.websocket.send_text(text)
            except (WebSocketDisconnect, RuntimeError, OSError):
                self._closed = True  # the client went away; the receiver ends the session

    async def close(self, code: int, reason: str) -> None:
        """Close the connection with ``code``."""
        async with self._send_lock:
            if self._closed:
                return
            self._closed = True
            if self.websocket.application_state is WebSocketState.CONNECTED:
                with contextlib.suppress(RuntimeError, WebSocketDisconnect):
                    await self.websocket.close(code=code, reason=reason[:120])

    async def error(self, code: str, detail: str, *, id: int | None = None, of: str | None = None):
        await self.send(ErrorMessage(code=code, detail=detail, id=id, of=of))

    async def run(self) -> None:
        runtime = self.runtime
        subscription = runtime.subscribe()
        settings = self.settings
        await self.send(
            Welcome(
                protocol=PROTOCOL_VERSION,
                client_id=self.client.id,
                role=self.client.role,
                mode=runtime.mode,
                deadman_ms=round(settings.deadman_s * 1000),
                keepalive_ms=round(settings.keepalive_s * 1000),
                command_max_age_ms=round(settings.command_max_age_s * 1000),
                max_message_bytes=settings.max_message_bytes,
                max_messages_per_s=settings.max_messages_per_s,
            )
        )
        seq = runtime.bus.seq
        scene = runtime.map_spec
        await self.send(map_message(seq, scene.width, scene.height, runtime.map_cells(), full=True))
        snapshot = Event(seq, runtime.clock(), runtime.snapshot())
        await self.send(state_message(snapshot, runtime.snapshot(), self.client.label))
        if runtime.open_prompt is not None:
            await self.send(prompt_message(seq, runtime.open_prompt))
        sender = asyncio.create_task(self._send_events(subscription), name="ws-sender")
        try:
            await self._receive()
        finally:
            subscription.close()
            sender.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await sender
            self._closed = True

    async def _send_events(self, subscription: Any) -> None:
        try:
            async for event in subscription:
                scene = self.runtime.map_spec
                text = self._texts.text(
                    event, width=scene.width, height=scene.height, client_label=self.client.label
                )
                if text is None:
                    continue
                body = event.body
                if isinstance(body, CommandDropped) and body.client == self.client.label:
                    await self.error(
                        "command_dropped",
                        f"teleop {body.action.value} dropped: {body.reason}",
                        id=body.command_id,
                        of="teleop",
                    )
                await self.send_text(text)
        except SubscriptionOverflowError as error:
            await self.close(CLOSE_TOO_SLOW, str(error))
        except (WebSocketDisconnect, RuntimeError, OSError):
            pass  # the receiver sees the disconnect and cleans up

    async def _refuse(self, why: str) -> None:
        """A frame over a budget is ignored; the sender hears of it once a second."""
        self._refused += 1
        now = time.monotonic()
        if now - self._told_at < REFUSAL_EVERY_S:
            return
        self._told_at = now
        count, self._refused = self._refused, 0
        await self.error(
            "rate_limited",
            f"{why}: {count} message{'s' if count != 1 else ''} ignored; slow down "
            "(a stop is never ignored)",
        )

    async def _receive(self) -> None:
        """Read frames; stops are carried out here and now, everything else in order by the
        connection's worker, so no command, however slow, holds up a stop behind it."""
        worker = asyncio.create_task(self._work(), name="ws-worker")
        try:
            await self._read_frames()
        finally:
            worker.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await worker

    async def _read_frames(self) -> None:
        settings = self.settings
        limit = settings.max_message_bytes
        while not self._closed:
            try:
                message = await self.websocket.receive()
            except (WebSocketDisconnect, RuntimeError):
                return
            if message["type"] == "websocket.disconnect":
                return
            text = message.get("text")
            data = message.get("bytes")
            size = frame_size(text, data, limit)
            if size > limit:
                await self.error(
                    "too_big", f"frame of {size} bytes is over the limit of {limit} bytes"
                )
                await self.close(CLOSE_TOO_BIG, f"frame over {limit} bytes")
                return
            # Charged before it is parsed: a flood costs the loop no parsing. A stop is never
            # refused (it still counts, so a client flooding with stops is closed, not served
            # forever).
            own = self._budget.charge(size)
            shared = self._shared.charge(size)
            over = own is not Charge.WITHIN or shared is not Charge.WITHIN
            if over:
                raw = stop_in(text) if size <= STOP_BYTES else None
            else:
                raw = await self._parse(text) if text is not None else None
            stop = raw is not None and is_stop(raw)
            if own is Charge.OVER_TWICE:
                await self.close(
                    CLOSE_FLOOD,
                    f"over {2 * settings.max_messages_per_s} messages or "
                    f"{2 * settings.max_bytes_per_s} bytes in one second",
                )
                if stop and raw is not None:
                    await self._handle(raw)  # the last word of a flooding client, if a stop
                return
            if stop and raw is not None:
                self._stops += 1
                await self._handle(raw)
                continue
            if over:
                await self._refuse(
                    f"over {settings.max_messages_per_s} messages or "
                    f"{settings.max_bytes_per_s} bytes in one second"
                    if own is not Charge.WITHIN
                    else f"this token's connections together sent over "
                    f"{settings.max_messages_per_token_s} messages or "
                    f"{settings.max_bytes_per_token_s} bytes in one second"
                )
                continue
            if text is None:
                await self.error("not_text", "binary frames are not accepted: send JSON text")
                continue
            if raw is None:
                continue  # not a message; its error is sent
            if self._queue.full():
                await self.error(
                    "busy",
                    f"{self._queue.maxsize} commands are waiting to be carried out: this one "
                    "was ignored; wait for their replies",
                    id=request_id(raw),
                    of=str(raw["type"]),
                )
                continue
            self.runtime.heard(self.client)  # alive, even while its commands wait
            self._queue.put_nowait((self._stops, raw))

    async def _work(self) -> None:
        """Carry out the queued commands in order; a move sent before a stop that overtook
        it is dropped, never carried out after the stop."""
        while True:
            stops_then, raw = await self._queue.get()
            if stops_then != self._stops and raw["type"] == "teleop":
                await self.error(
                    "command_dropped",
                    "teleop dropped: a stop sent after it was carried out first",
                    id=request_id(raw),
                    of="teleop",
                )
                continue
            await self._handle(raw)

    async def _parse(self, text: str) -> dict[str, Any] | None:
        """The frame as a message object, or ``None`` (the client is told what is wrong).
        Nesting is limited before the parser sees the frame, so no frame can exhaust the
        parser's stack."""
        depth = nesting_depth(text, MAX_DEPTH)
        if depth > MAX_DEPTH:
            await self.error(
                "too_deep",
                f"the frame nests objects and arrays over {MAX_DEPTH} deep; messages are "
                f"flat (see /api/ws-schema)",
            )
            return None
        try:
            raw = json.loads(text)
        except ValueError as error:
            await self.error("not_json", f"the frame is not JSON: {error}")
            return None
        if not isinstance(raw, dict) or not isinstance(raw.get("type"), str):
            await self.error(
                "bad_message", 'every message is a JSON object with a string "type" field'
            )
            return None
        return raw

    async def _handle(self, raw: dict[str, Any]) -> None:
        kind = raw["type"]
        request_id = frames.request_id(raw)
        try:
            message = validate(raw)
        except MessageError as error:
            await self.error(error.code, str(error), id=request_id, of=kind)
            return
        self.runtime.heard(self.client)
        try:
            reply = await dispatch(self.runtime, self.client, message)
        except ConsoleError as error:
            await self.error(error.code, str(error), id=request_id, of=kind)
            return
        except ValueError as error:
            await self.error("invalid_fields", f"{kind}: {error}", id=request_id, of=kind)
            return
        await self.send(reply or Ack(id=request_id, of=kind))
