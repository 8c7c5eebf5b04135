"""The operator's waypoint on the wire: ``set_waypoint`` / ``clear_waypoint`` on the
WebSocket and ``/api/waypoint`` over REST, each refusal with its code and its reason in
plain words (no driving control, an observer, the operator driving, a cell the robot
cannot reach); the ``waypoint_set`` / ``waypoint_ended`` events and the state's
``waypoint``; and ``/api/status`` with the way ahead, the waypoint and the trial's state."""

from __future__ import annotations

from typing import Any

import httpx

from robot_bridge.types import Action
from server.api.protocol import CLIENT_MESSAGE, CLIENT_TYPES
from server.control import Role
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
from tests.server.trial_helpers import until

REACHABLE, UNMAPPED = (2, 1), (5, 1)
"""On the test course after the first look: a known open cell, and one not yet mapped."""


def _auth(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


def test_the_websocket_sets_and_clears_a_waypoint_with_the_consoles_authority() -> None:
    console = make_console(mode=Mode.SEMI_AUTO)

    async def main() -> None:
        async with operator_and_observer(console) as (_port, ws, watcher):
            runtime = console.runtime
            await until("the first look", lambda: runtime.controller.belief.pose is not None)
            first = await ws.expect("state")
            assert first["waypoint"] is None

            refused = await ws.request({"type": "set_waypoint", "cell": list(REACHABLE)})
            assert refused["code"] == "not_in_control", refused
            assert "send the robot to a cell needs driving control" in refused["detail"]
            assert "press Take control first" in refused["detail"]
            watched = await watcher.request({"type": "set_waypoint", "cell": list(REACHABLE)})
            assert watched["code"] == "observer_cannot_drive", watched

            assert (await ws.request({"type": "take_control"}))["type"] == "ack"
            unmapped = await ws.request({"type": "set_waypoint", "cell": list(UNMAPPED)})
            assert unmapped["code"] == "waypoint_refused", unmapped
            assert unmapped["detail"].startswith("The robot cannot go there: ")
            assert "not mapped yet" in unmapped["detail"]
            outside = await ws.request({"type": "set_waypoint", "cell": [900, 900]})
            assert outside["code"] == "waypoint_refused" and "(900, 900)" in outside["detail"]
            bad = await ws.request({"type": "set_waypoint", "cell": [-1, 2]})
            assert bad["code"] == "invalid_fields" and "cell" in bad["detail"], bad
            assert runtime.waypoints.cell is None

            sent = await ws.request({"type": "set_waypoint", "cell": list(REACHABLE)})
            assert sent["type"] == "ack" and sent["of"] == "set_waypoint", sent
            event = await watcher.expect("event", lambda m: m["kind"] == "waypoint_set")
            assert event["data"]["cell"] == list(REACHABLE) and event["data"]["by"] == "Operator"
            assert event["data"]["moves"] >= 1
            state = await watcher.expect("state", lambda m: m["waypoint"] is not None)
            assert state["waypoint"] == list(REACHABLE)

            cleared = await ws.request({"type": "clear_waypoint"})
            assert cleared["type"] == "ack", cleared
            ended = await watcher.expect("event", lambda m: m["kind"] == "waypoint_ended")
            assert ended["data"]["cell"] == list(REACHABLE)
            assert ended["data"]["reason"] == "cleared by Operator"
            await watcher.expect("state", lambda m: m["waypoint"] is None)
            assert (await ws.request({"type": "clear_waypoint"}))["type"] == "ack"  # none: fine

            await ws.request({"type": "set_mode", "mode": "teleop"})
            driving = await ws.request({"type": "set_waypoint", "cell": list(REACHABLE)})
            assert driving["code"] == "operator_drives", driving
            assert "You are driving" in driving["detail"]

    run(main())


def test_rest_reads_sets_and_clears_the_waypoint_the_experimenters_as_for_the_mode() -> None:
    console = make_console(mode=Mode.SEMI_AUTO)

    async def main() -> None:
        async with serving(console) as port:
            runtime = console.runtime
            await until("the first look", lambda: runtime.controller.belief.pose is not None)
            async with httpx.AsyncClient(base_url=f"http://127.0.0.1:{port}") as api:
                none = await api.get("/api/waypoint", headers=_auth(OBSERVER))
                assert none.status_code == 200 and none.json()["cell"] is None
                assert (await api.get("/api/waypoint")).status_code == 401

                body: dict[str, Any] = {"cell": list(REACHABLE)}
                for token in (OPERATOR, OBSERVER):
                    refused = await api.put("/api/waypoint", json=body, headers=_auth(token))
                    assert refused.status_code == 403, refused.text
                    assert "experimenter's token" in refused.json()["detail"]
                    gone = await api.delete("/api/waypoint", headers=_auth(token))
                    assert gone.status_code == 403
                unmapped = await api.put(
                    "/api/waypoint", json={"cell": list(UNMAPPED)}, headers=_auth(EXPERIMENTER)
                )
                assert unmapped.status_code == 409, unmapped.text
                assert unmapped.json()["code"] == "waypoint_refused"
                assert "not mapped yet" in unmapped.json()["detail"]
                for wrong in ({"cell": [1]}, {"cell": [True, 1]}, {"cell": [1, 1], "x": 1}):
                    answer = await api.put("/api/waypoint", json=wrong, headers=_auth(EXPERIMENTER))
                    assert answer.status_code == 422, (wrong, answer.text)
                assert runtime.waypoints.cell is None

                sent = await api.put("/api/waypoint", json=body, headers=_auth(EXPERIMENTER))
                assert sent.status_code == 200, sent.text
                assert sent.json()["cell"] == list(REACHABLE) and sent.json()["moves"] >= 1
                assert runtime.waypoints.cell == REACHABLE
                status = (await api.get("/api/status", headers=_auth(OBSERVER))).json()
                assert status["waypoint"] == list(REACHABLE)
                gone = await api.delete("/api/waypoint", headers=_auth(EXPERIMENTER))
                assert gone.status_code == 200 and gone.json()["cell"] is None
                assert runtime.waypoints.cell is None

                await runtime.commands.engage_estop(
                    runtime.connect("op", Role.OPERATOR, keepalive=False)
                )
                estopped = await api.put("/api/waypoint", json=body, headers=_auth(EXPERIMENTER))
                assert estopped.status_code == 409 and estopped.json()["code"] == "estopped"

    run(main())


def test_the_status_tells_the_way_ahead_the_waypoint_and_the_trials_state() -> None:
    console = make_console(mode=Mode.TELEOP, autostart=False)

    async def main() -> None:
        async with serving(console) as port:
            runtime = console.runtime
            async with httpx.AsyncClient(base_url=f"http://127.0.0.1:{port}") as api:

                async def status() -> dict[str, Any]:
                    reply = await api.get("/api/status", headers=_auth(OBSERVER))
                    assert reply.status_code == 200, reply.text
                    data: dict[str, Any] = reply.json()
                    return data

                waiting = await status()
                assert waiting["trial_state"] == "waiting_for_start"
                assert waiting["waypoint"] is None
                assert waiting["ahead"] in ("clear", "caution", "blocked")
                assert isinstance(waiting["ahead_reason"], str)
                await api.post("/api/trial/start", headers=_auth(OPERATOR))
                assert (await status())["trial_state"] == "running"
                await until("the first look", lambda: runtime.controller.belief.pose is not None)
                operator = runtime.connect("op", Role.OPERATOR, keepalive=False)
                await runtime.commands.take_control(operator)
                for _ in range(2):  # face west, the wall of the course
                    moves = runtime.counts["moves"]
                    await runtime.commands.teleop(operator, Action.ROTATE_LEFT)
                    await until("the turn", lambda m=moves: runtime.counts["moves"] > m)
                await until("the wall is seen", lambda: runtime.ahead().blocked)
                blocked = await status()
                assert blocked["ahead"] == "blocked" and blocked["ahead_reason"], blocked
                await api.post("/api/trial/end", headers=_auth(OPERATOR))
                assert (await status())["trial_state"] == "ended"

    run(main())


def test_the_waypoint_messages_are_in_the_protocol_and_its_schema() -> None:
    assert {"set_waypoint", "clear_waypoint"} <= set(CLIENT_TYPES)
    message = CLIENT_MESSAGE.validate_python({"type": "set_waypoint", "cell": [3, 4], "id": 1})
    assert message.cell == (3, 4)
