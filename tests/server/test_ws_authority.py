"""Who may connect and who may drive over the operator WebSocket: the handshake's token and
origin checks, one driver at a time (the experimenter takes from anyone), observers who see
everything and drive nothing, and the e-stop latch only an operator resets.
(tests/server/test_ws_protocol.py has the messages themselves.)"""

from __future__ import annotations

import pytest
import websockets
from websockets.exceptions import InvalidStatus

from server.deliberation.decisions import Mode
from tests.server.console_helpers import (
    EXPERIMENTER,
    OBSERVER,
    OPERATOR,
    make_console,
    operator_and_observer,
    run,
    serving,
)
from tests.server.ws_client import client, ws_url


@pytest.mark.parametrize(
    ("token", "endpoint", "origin", "status"),
    [
        (None, "operator", None, 401),
        ("wrong", "operator", None, 401),
        ("", "observer", None, 401),
        (OBSERVER, "operator", None, 403),
        (OPERATOR, "operator", "http://evil.example", 403),
        (OPERATOR, "observer", "http://127.0.0.1:9", 403),
        (OPERATOR, "operator", "null", 403),
    ],
)
def test_the_handshake_is_refused_before_any_message(
    token: str | None, endpoint: str, origin: str | None, status: int
) -> None:
    console = make_console()

    async def main() -> None:
        async with serving(console) as port:
            headers = {"Origin": origin} if origin else {}
            with pytest.raises(InvalidStatus) as refused:
                async with websockets.connect(
                    ws_url(port, token, endpoint), additional_headers=headers
                ):
                    pass
            assert refused.value.response.status_code == status
            assert console.runtime.clients == []

    run(main())


def test_the_consoles_own_origins_are_allowed() -> None:
    async def main() -> None:
        async with serving(make_console()) as port:
            for origin in (f"http://127.0.0.1:{port}", "http://127.0.0.1:8080"):
                async with client(port, OPERATOR, additional_headers={"Origin": origin}) as ws:
                    assert (await ws.request({"type": "ping"}))["type"] == "pong"

    run(main())


def test_one_driver_at_a_time_and_the_experimenter_takes_from_anyone() -> None:
    console = make_console()

    async def main() -> None:
        async with (
            serving(console) as port,
            client(port, OPERATOR) as first,
            client(port, OPERATOR) as second,
            client(port, EXPERIMENTER) as boss,
        ):
            assert (await first.request({"type": "take_control"}))["type"] == "ack"
            held = await second.request({"type": "take_control"})
            assert held["code"] == "control_held" and "release it first" in held["detail"]
            drive = await second.request({"type": "teleop", "action": "forward"})
            assert drive["code"] == "not_in_control"
            release = await second.request({"type": "release_control"})
            assert release["code"] == "not_in_control"
            assert (await first.request({"type": "teleop", "action": "rotate_left"}))["type"] == (
                "ack"
            )
            assert (await boss.request({"type": "take_control"}))["type"] == "ack"
            taken = await first.expect(
                "event",
                lambda m: m["kind"] == "control_changed" and m["data"]["role"] == "experimenter",
            )
            assert taken["data"]["previous"] == "Operator"
            state = await first.expect("state", lambda m: m["control"]["role"] == "experimenter")
            assert state["control"]["you"] is False
            late = await first.request({"type": "teleop", "action": "forward"})
            assert late["code"] == "not_in_control"
            # The experimenter lets go; now the second operator may take it.
            await boss.request({"type": "release_control"})
            assert (await second.request({"type": "take_control"}))["type"] == "ack"

    run(main())


def test_observers_see_everything_and_drive_nothing() -> None:
    console = make_console()

    async def main() -> None:
        # An experimenter's token on the observer endpoint: observer rights.
        observed = operator_and_observer(console, observer_token=EXPERIMENTER)
        async with observed as (_, driver, watcher):
            welcome = next(m for m in watcher.seen if m["type"] == "welcome")
            assert welcome["role"] == "observer"  # any token, observer rights
            for message in (
                {"type": "take_control"},
                {"type": "teleop", "action": "forward"},
                {"type": "teleop", "action": "stop"},
                {"type": "set_mode", "mode": "semi_auto"},
                {"type": "set_weights", "w_l": 1, "w_p": 1, "w_q": 1},
                {"type": "prompt_response", "prompt_id": 1, "response": "tag"},
                {"type": "reset_estop"},
            ):
                reply = await watcher.request(message)
                assert reply["type"] == "error", (message, reply)
                assert reply["code"].startswith("observer_"), reply
            await driver.request({"type": "take_control"})
            await driver.request({"type": "teleop", "action": "forward"})
            moved = await watcher.expect("event", lambda m: m["kind"] == "move_finished")
            assert moved["data"]["by"] == "operator"
        assert console.runtime.mode is Mode.TELEOP

    run(main())


def test_the_estop_latches_until_an_operator_resets_it() -> None:
    console = make_console()

    async def main() -> None:
        async with operator_and_observer(console) as (_, ws, watcher):
            await ws.request({"type": "take_control"})
            assert (await watcher.request({"type": "estop"}))["type"] == "ack"
            await ws.expect("event", lambda m: m["kind"] == "estop_changed")
            await ws.expect("state", lambda m: m["estop"])
            refused = await ws.request({"type": "teleop", "action": "forward"})
            assert refused["code"] == "estopped" and "Reset e-stop" in refused["detail"]
            assert (await watcher.request({"type": "reset_estop"}))["code"] == (
                "observer_cannot_reset"
            )
            await ws.server_time_passes(0.1)
            assert console.driver.moves == []
            assert (await ws.request({"type": "reset_estop"}))["type"] == "ack"
            await ws.expect("state", lambda m: not m["estop"])
            assert console.driver.moves == []  # nothing resumed by itself
            await ws.request({"type": "teleop", "action": "forward"})
            await ws.expect("event", lambda m: m["kind"] == "move_finished")

    run(main())
