"""End to end: ``hri-console serve`` in a subprocess on free ports; a client drives in
teleop, switches modes, and in semi_auto answers every prompt while the robot explores
scene A; Ctrl-C stops the console cleanly."""

from __future__ import annotations

import asyncio
import os
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from server.recording import SessionStore, open_for_reading
from tests.server.console_helpers import EXPERIMENTER, TOKENS
from tests.server.process_helpers import free_port, serve_process
from tests.server.ws_client import WsClient, client


@pytest.fixture
def served() -> Iterator[tuple[int, subprocess.Popen[str]]]:
    port, viser = free_port(), free_port()
    env = {**os.environ, **{f"HRI_{k.upper()}": v for k, v in TOKENS.items()}}
    args = [
        *("--http-port", str(port), "--viser-port", str(viser)),
        *("--robot", "sim://A?speed=max", "--mode", "teleop", "--brain", "maxq"),
    ]
    with serve_process(args, env, timeout=30) as serving_:
        text = serving_.printed
        # Tokens from the environment are never printed; their URLs name the variable.
        assert f"ws://127.0.0.1:{port}/ws/operator?token=$HRI_OPERATOR_TOKEN" in text
        assert TOKENS["operator_token"] not in text
        assert f"http://127.0.0.1:{port}/docs" in text
        yield port, serving_.process


async def _drive_until_free(ws: WsClient) -> None:
    """After a takeover: drive (turning, then forward) until a move went through, then hand
    back to the robot (the take-over lasts until then)."""
    for step in range(40):
        action = "forward" if step % 2 else "rotate_left"
        reply = await ws.request({"type": "teleop", "action": action})
        state = await ws.state_after(reply["id"])
        assert state["operator_driving"], "the robot took the driving back by itself"
        if state["takeover_resolved"]:
            assert (await ws.request({"type": "hand_back"}))["type"] == "ack"
            await ws.expect("state", lambda m: not m["operator_driving"])
            return
    raise AssertionError("no move of the take-over went through")


async def _answer(ws: WsClient, prompt: dict[str, Any]) -> str:
    """A scripted operator: tag likely victims, follow the robot's direction, take over."""
    if prompt["kind"] == "victim":
        answer = "tag" if (prompt["p"] or 0) >= 0.5 else "reject"
    elif prompt["kind"] == "direction":
        answer = "N"
    else:
        answer = "take_control"
    reply = await ws.request(
        {"type": "prompt_response", "prompt_id": prompt["prompt_id"], "response": answer}
    )
    assert reply["type"] == "ack", reply
    again = await ws.request(
        {"type": "prompt_response", "prompt_id": prompt["prompt_id"], "response": answer}
    )
    assert again["code"] == "prompt_closed"
    if answer == "take_control":
        await _drive_until_free(ws)
    return answer


def test_serve_drives_switches_modes_and_explores_scene_a_answering_prompts(
    served: tuple[int, subprocess.Popen[str]],
) -> None:
    port, process = served

    async def main() -> dict[str, Any]:
        async with client(port, TOKENS["operator_token"]) as ws:
            await ws.request({"type": "hello", "client": "e2e", "version": "1"})
            assert (await ws.request({"type": "take_control"}))["type"] == "ack"
            start = (await ws.expect("state"))["pose"]
            for action in ("rotate_left", "rotate_left", "forward", "rotate_right"):
                reply = await ws.request({"type": "teleop", "action": action})
                assert reply["type"] == "ack", reply
                teleop_state = await ws.state_after(reply["id"])
            assert teleop_state["counts"]["operator_moves"] == 4
            assert teleop_state["pose"] != start
            await ws.request({"type": "set_mode", "mode": "autonomous"})
            await ws.expect("state", lambda m: m["mode"] == "autonomous")
            await ws.request({"type": "set_mode", "mode": "semi_auto"})
            await ws.expect("state", lambda m: m["mode"] == "semi_auto")
            answers: list[str] = []
            deadline = time.monotonic() + 90
            state = teleop_state
            while time.monotonic() < deadline:
                prompt = next((m for m in ws._unread if m["type"] == "prompt"), None)
                if prompt is not None:
                    ws._unread.remove(prompt)
                    answers.append(await _answer(ws, prompt))
                    continue
                ws._unread[:] = [m for m in ws._unread if m["type"] != "state"]
                state = await ws.expect("state")
                if state["done"]:
                    break
            ws.drain()
            return {"answers": answers, "state": state, "teleop": teleop_state}

    result = asyncio.run(main())
    state, teleop = result["state"], result["teleop"]
    assert state["counts"]["moves"] > teleop["counts"]["moves"] + 20  # the controller drove
    # The MAXQ controller (the shipped policy) explored all of scene A and left it.
    assert state["done"] and state["coverage"] == 1.0, state
    assert state["coverage"] > teleop["coverage"]
    with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=10) as rest:
        status = rest.get("/api/status", headers={"Authorization": f"Bearer {EXPERIMENTER}"})
        assert status.json()["mode"] == "semi_auto"
    recording = status.json()["recording"]
    assert recording["error"] is None and recording["written"] > 100, recording
    process.send_signal(signal.SIGINT)
    out, _ = process.communicate(timeout=20)
    assert process.returncode == 0, out
    assert "stopped: the robot first" in out
    # The whole session is on disk, ended by the shutdown.
    database = Path(recording["database"])
    with open_for_reading(database) as connection:
        (session,) = SessionStore(database, connection).sessions()
        kinds = [item.kind for item in SessionStore(database, connection).items(session.id)]
    assert session.status == "ended" and session.scene == "A"
    assert kinds.count("mode_changed") == 2 and kinds[-1] == "session_ended"
    assert len(kinds) >= recording["written"]
