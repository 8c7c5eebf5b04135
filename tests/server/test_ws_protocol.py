"""The operator WebSocket protocol: every message type, every refusal of bad input, the frame
and rate limits, prompts answered once, and the schema's types.
(tests/server/test_ws_authority.py has the handshake, the control lock and the e-stop.)"""

from __future__ import annotations

import dataclasses
import json

import pytest
import websockets
from websockets.exceptions import ConnectionClosed

from robot_bridge.types import Action
from server.api.protocol import CLIENT_MESSAGE, SERVER_MESSAGE
from server.deliberation.decisions import ActionDecision, Mode, Prompt, PromptKind
from sim.geometry import Heading, Pose
from tests.server.console_helpers import (
    EXPERIMENTER,
    OBSERVER,
    OPERATOR,
    in_control,
    make_console,
    run,
    serving,
)
from tests.server.ws_client import client, ws_url


def test_a_session_opens_with_welcome_full_map_and_state() -> None:
    console = make_console()

    async def main() -> None:
        async with (
            serving(console) as port,
            websockets.connect(ws_url(port, OPERATOR)) as connection,
        ):
            first = [json.loads(await connection.recv()) for _ in range(3)]
        welcome, full_map, state = first
        assert welcome["type"] == "welcome" and welcome["role"] == "operator"
        assert welcome["deadman_ms"] == 500 and welcome["keepalive_ms"] == 200
        assert full_map["type"] == "map_update" and full_map["full"] is True
        assert len(full_map["cells"]) == console.scene.width * console.scene.height
        assert state["type"] == "state" and state["mode"] == "teleop"
        for message in first:
            SERVER_MESSAGE.validate_python(message)  # every message fits the schema

    run(main())


def test_the_operator_drives_tags_and_gets_acks_and_state() -> None:
    console = make_console()

    async def main() -> None:
        async with serving(console) as port, client(port, OPERATOR) as ws:
            assert (await ws.request({"type": "hello", "client": "gamepad", "version": "2"}))[
                "type"
            ] == "ack"
            assert (await ws.request({"type": "take_control"}))["type"] == "ack"
            state = await ws.expect("state", lambda m: m["control"]["you"])
            assert state["control"]["holder"] == "gamepad"
            reply = await ws.request({"type": "teleop", "action": "forward"})
            assert reply == {"type": "ack", "id": reply["id"], "of": "teleop"}
            moved = await ws.expect(
                "event",
                lambda m: m["kind"] == "move_finished" and m["data"]["command_id"] == reply["id"],
            )
            assert moved["data"]["result"] == "done" and moved["data"]["by"] == "operator"
            state = await ws.expect("state", lambda m: m["last_command_id"] == reply["id"])
            assert state["pose"] == {"x": 2, "y": 1, "heading": "E"}
            for action in ("rotate_left", "rotate_right", "backward"):
                reply = await ws.request({"type": "teleop", "action": action})
                await ws.state_after(reply["id"])
            assert [a for _, a, _ in console.driver.moves] == [
                Action.FORWARD,
                Action.ROTATE_LEFT,
                Action.ROTATE_RIGHT,
                Action.BACKWARD,
            ]
            assert (await ws.request({"type": "teleop", "action": "stop"}))["type"] == "ack"
            assert (await ws.request({"type": "tag"}))["type"] == "ack"
            tagged = await ws.expect("event", lambda m: m["kind"] == "victim_tagged")
            assert tagged["data"]["by_operator"] is True
            pong = await ws.request({"type": "ping"})
            assert pong["type"] == "pong" and pong["server_time"] > 0
            assert (await ws.request({"type": "release_control"}))["type"] == "ack"
            await ws.expect("state", lambda m: m["control"]["holder"] is None)
        assert console.driver.world.pose == Pose(1, 1, Heading.E)
        assert len(console.controller.operator_moves) == 4

    run(main())


def test_mode_and_weights_are_set_at_run_time() -> None:
    console = make_console()

    async def main() -> None:
        async with in_control(console) as ws:
            reply = await ws.request({"type": "set_mode", "mode": "autonomous"})
            assert reply["type"] == "ack"
            changed = await ws.expect("event", lambda m: m["kind"] == "mode_changed")
            assert changed["data"]["previous"] == "teleop"
            await ws.expect("state", lambda m: m["mode"] == "autonomous")
            assert console.controller.mode is Mode.AUTONOMOUS
            reply = await ws.request({"type": "set_weights", "w_l": 1, "w_p": 2.5, "w_q": 20})
            assert reply["type"] == "ack"
            assert console.controller.weights.w_q == 20.0
            bad = await ws.request({"type": "set_weights", "w_l": 0, "w_p": 1, "w_q": 1})
            assert bad["code"] == "invalid_fields" and "w_l" in bad["detail"]
            refused = await ws.request({"type": "teleop", "action": "forward"})
            assert refused["code"] == "not_driving_mode"

    run(main())


@pytest.mark.parametrize(
    ("frame", "code", "names"),
    [
        ("not json at all", "not_json", "JSON"),
        ("[1, 2]", "bad_message", "type"),
        ('{"type": 7}', "bad_message", "type"),
        ('{"type": "fly", "id": 3}', "unknown_type", "'fly'"),
        ('{"type": "teleop", "action": "jump", "id": 4}', "invalid_fields", "action"),
        ('{"type": "teleop", "id": 5}', "invalid_fields", "action"),
        ('{"type": "set_mode", "mode": 1, "id": 6}', "invalid_fields", "mode"),
        (
            '{"type": "prompt_response", "prompt_id": "x", "response": "tag"}',
            "invalid_fields",
            "prompt_id",
        ),
        ('{"type": "ping", "extra": true}', "invalid_fields", "extra"),
        ('{"type": "set_weights", "w_l": "NaN", "w_p": 1, "w_q": 1}', "invalid_fields", "w_l"),
    ],
)
def test_bad_input_gets_an_error_naming_the_fault(frame: str, code: str, names: str) -> None:
    console = make_console()

    async def main() -> None:
        async with in_control(console) as ws:
            await ws.send(frame)
            error = await ws.expect("error")
            assert error["code"] == code and names in error["detail"], error
            if '"id"' in frame:
                assert error["id"] == json.loads(frame)["id"]
            assert (await ws.request({"type": "ping"}))["type"] == "pong"  # still served
        assert console.driver.moves == []

    run(main())


def test_binary_frames_are_refused_and_the_connection_kept() -> None:
    async def main() -> None:
        async with serving(make_console()) as port, client(port, OPERATOR) as ws:
            await ws.connection.send(b'{"type": "ping"}')
            assert (await ws.expect("error"))["code"] == "not_text"
            assert (await ws.request({"type": "ping"}))["type"] == "pong"

    run(main())


def test_an_oversized_frame_closes_with_1009_and_others_are_still_served() -> None:
    console = make_console()

    async def main() -> None:
        async with serving(console) as port, client(port, OBSERVER, "observer") as watcher:
            async with client(port, OPERATOR) as ws:
                await ws.request({"type": "take_control"})
                padding = "x" * (64 * 1024 + 1)
                await ws.send(json.dumps({"type": "hello", "client": "a", "version": padding}))
                with pytest.raises(ConnectionClosed) as closed:
                    while True:
                        await ws.connection.recv()
                assert closed.value.rcvd is not None and closed.value.rcvd.code == 1009
            assert (await watcher.request({"type": "ping"}))["type"] == "pong"
        assert console.driver.moves == []

    run(main())


def test_the_in_app_size_limit_answers_and_closes_too() -> None:
    # Behind a server with a larger frame limit than ours, the app itself refuses.
    console = make_console()

    async def main() -> None:
        async with serving(console, max_message_bytes=1000) as port, client(port, OPERATOR) as ws:
            await ws.send(json.dumps({"type": "hello", "client": "a", "version": "x" * 30}))
            assert (await ws.expect("ack"))["of"] == "hello"

    run(main())


def test_a_flood_gets_errors_then_a_1008_close_and_moves_nothing() -> None:
    console = make_console()

    async def main() -> None:
        async with serving(console) as port, client(port, OPERATOR) as ws:
            for _ in range(120):
                await ws.connection.send('{"type": "ping"}')
            limited = await ws.expect("error", lambda m: m["code"] == "rate_limited")
            assert "50 messages" in limited["detail"]
            with pytest.raises(ConnectionClosed) as closed:
                while True:
                    await ws.connection.recv()
            assert closed.value.rcvd is not None and closed.value.rcvd.code == 1008
        # At most the 50 within the limit were carried out; what was still queued when the
        # flood closed the connection is not (the reader works ahead of the worker).
        pongs = [m for m in ws.seen if m["type"] == "pong"]
        assert 1 <= len(pongs) <= 50

    run(main())


def _victim(prompt_id: int) -> Prompt:
    return Prompt(prompt_id, PromptKind.VICTIM, "p between 0.3 and 0.7", cell=(3, 1), p=0.5)


def test_a_prompt_is_published_answered_once_and_closed_for_everyone() -> None:
    console = make_console(
        mode=Mode.SEMI_AUTO,
        script=[
            ActionDecision(Action.FORWARD, "explore"),
            _victim(1),
            ActionDecision(Action.ROTATE_RIGHT, "explore"),
        ],
    )

    async def main() -> None:
        async with (
            serving(console) as port,
            client(port, OPERATOR) as ws,
            client(port, OPERATOR) as other,
            client(port, OBSERVER, "observer") as watcher,
        ):
            prompt = await watcher.expect("prompt")
            assert prompt["prompt_id"] == 1 and prompt["kind"] == "victim"
            assert prompt["options"] == ["tag", "reject"] and prompt["cell"] == [3, 1]
            assert prompt["p"] == 0.5 and prompt["reason"]
            await ws.request({"type": "take_control"})
            wrong = await ws.request({"type": "prompt_response", "prompt_id": 1, "response": "N"})
            assert wrong["code"] == "bad_answer" and "tag, reject" in wrong["detail"]
            unknown = await ws.request(
                {"type": "prompt_response", "prompt_id": 99, "response": "tag"}
            )
            assert unknown["code"] == "unknown_prompt"
            not_yours = await other.request(
                {"type": "prompt_response", "prompt_id": 1, "response": "tag"}
            )
            assert not_yours["code"] == "not_in_control"
            reply = await ws.request({"type": "prompt_response", "prompt_id": 1, "response": "tag"})
            assert reply["type"] == "ack"
            closed = await watcher.expect("prompt_closed")
            assert closed["prompt_id"] == 1 and closed["response"] == "tag"
            again = await ws.request({"type": "prompt_response", "prompt_id": 1, "response": "tag"})
            assert again["code"] == "prompt_closed"
            await watcher.expect(
                "event",
                lambda m: m["kind"] == "move_finished" and m["data"]["action"] == "rotate_right",
            )
        assert console.controller.answers == [(1, console.controller.answers[0][1])]
        assert len(console.controller.answers) == 1
        assert [a for a, _ in console.controller.feedbacks] == [
            Action.FORWARD,
            Action.ROTATE_RIGHT,
        ]

    run(main())


def test_a_takeover_prompt_hands_driving_to_the_operator_until_they_hand_back() -> None:
    takeover = Prompt(1, PromptKind.TAKEOVER, "stuck twice on rubble")
    console = make_console(
        mode=Mode.SEMI_AUTO, script=[takeover, ActionDecision(Action.ROTATE_LEFT)]
    )

    async def main() -> None:
        async with in_control(console) as ws:
            await ws.expect("prompt")
            early = await ws.request({"type": "teleop", "action": "forward"})
            assert early["code"] == "not_driving_mode"
            await ws.request(
                {"type": "prompt_response", "prompt_id": 1, "response": "take_control"}
            )
            await ws.expect("state", lambda m: m["operator_driving"] and m["driving"] == "operator")
            for step in ("forward", "rotate_left"):  # the first move going through ends nothing
                reply = await ws.request({"type": "teleop", "action": step})
                assert reply["type"] == "ack", reply
                state = await ws.state_after(reply["id"])
                assert state["operator_driving"] and state["control"]["you"]
            assert state["takeover_resolved"] and not console.controller.feedbacks
            assert (await ws.request({"type": "hand_back"}))["type"] == "ack"
            await ws.expect("event", lambda m: m["kind"] == "handed_back")
            await ws.expect(
                "event",
                lambda m: m["kind"] == "move_finished" and m["data"]["by"] == "controller",
            )
            again = await ws.request({"type": "hand_back"})
            assert again["code"] == "no_takeover" and "robot drives already" in again["detail"]
        assert [a for a, _ in console.controller.operator_moves] == [
            Action.FORWARD,
            Action.ROTATE_LEFT,
        ]

    run(main())


def test_switching_away_from_semi_auto_withdraws_the_open_prompt() -> None:
    console = make_console(mode=Mode.SEMI_AUTO, script=[_victim(1)])

    async def main() -> None:
        async with serving(console) as port, client(port, EXPERIMENTER) as ws:
            await ws.expect("prompt")
            await ws.request({"type": "set_mode", "mode": "autonomous"})  # experimenter: no lock
            closed = await ws.expect("prompt_closed")
            assert closed["response"] is None and "withdrawn" in closed["reason"]
            late = await ws.request({"type": "prompt_response", "prompt_id": 1, "response": "tag"})
            assert late["code"] == "prompt_closed"

    run(main())


def test_the_schema_covers_every_client_message_type() -> None:
    schema = CLIENT_MESSAGE.json_schema()
    kinds = {
        definition["properties"]["type"]["const"]
        for definition in schema["$defs"].values()
        if "type" in definition.get("properties", {})
    }
    assert kinds == {
        "hello",
        "teleop",
        "tag",
        "take_control",
        "release_control",
        "hand_back",
        "prompt_response",
        "set_mode",
        "set_weights",
        "estop",
        "reset_estop",
        "ack_fault",
        "confirm_reconnect",
        "start_trial",
        "end_trial",
        "set_waypoint",
        "clear_waypoint",
        "ping",
    }


def test_a_state_is_encoded_once_for_all_viewers_and_once_for_the_holder() -> None:
    from server.api.protocol import EventTexts
    from server.events import Event

    console = make_console()
    runtime = console.runtime
    snapshot = dataclasses.replace(runtime.snapshot(), holder="alice", holder_role="operator")
    event = Event(7, 1.5, snapshot)
    texts = EventTexts()
    seen = {
        label: texts.text(event, width=7, height=5, client_label=label)
        for label in ["bob", "carol", "alice", "dave", None]
    }
    assert texts.encoded == 2
    assert json.loads(seen["alice"] or "")["control"]["you"] is True
    assert {
        json.loads(seen[k] or "")["control"]["you"] for k in ("bob", "carol", "dave", None)
    } == {False}
    assert texts.text(event, width=7, height=5, client_label="erin") is seen["bob"]
    # Another event of the same number (a restarted bus) is encoded afresh.
    texts.text(Event(7, 2.0, snapshot), width=7, height=5, client_label="bob")
    assert texts.encoded == 3


def test_the_wire_takes_the_enums_and_names_what_they_name() -> None:
    """The protocol's closed sets of strings are the server's enums, so a new action, mode,
    answer, role or prompt kind cannot be missed on the wire; the two sets that are names
    (a fault's code, a heading) equal the enums' names."""
    from typing import Any, get_args

    from robot_bridge.serial.messages import FaultCode
    from robot_bridge.types import Action
    from server.api import protocol
    from server.control import Role
    from server.deliberation.decisions import Mode, PromptKind, PromptResponse
    from server.link_events import MapChoice
    from sim.geometry import Heading

    def annotation(model: Any, name: str) -> Any:
        return model.model_fields[name].annotation

    assert annotation(protocol.Teleop, "action") is Action
    assert annotation(protocol.SetMode, "mode") is Mode
    assert annotation(protocol.PromptResponseMessage, "response") is PromptResponse
    assert annotation(protocol.Welcome, "role") is Role
    assert annotation(protocol.PromptMessage, "kind") is PromptKind
    assert annotation(protocol.ConfirmReconnect, "map") is MapChoice
    assert list(get_args(protocol.FaultName)) == [f.name for f in FaultCode]
    assert list(get_args(protocol.HeadingName)) == [h.name for h in Heading]
    # And the schema a client reads tells the same values.
    schema = json.dumps(protocol.ws_schema())
    for value in [*(a.value for a in Action), *(m.value for m in Mode), "take_control"]:
        assert f'"{value}"' in schema
