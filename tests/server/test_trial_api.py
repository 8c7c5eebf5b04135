"""Trials over the wire: ``start_trial`` / ``end_trial`` on the WebSocket and ``/api/trial``
over REST, each refusal with its code; the state's ``trial``; the ``trial_started`` and
``trial_ended`` events with the summary; and ``hri-console serve`` itself waiting for Start
(without ``--autostart``) and ending a trial at ``--trial-time-limit-s``."""

from __future__ import annotations

import asyncio
import os
from typing import Any

import httpx

from server.deliberation.decisions import Mode
from tests.server.console_helpers import (
    EXPERIMENTER,
    OBSERVER,
    OPERATOR,
    TOKENS,
    make_console,
    operator_and_observer,
    run,
    serving,
)
from tests.server.process_helpers import free_port, serve_process
from tests.server.trial_helpers import FAST, spinning
from tests.server.ws_client import client


def _trial(state: dict[str, Any]) -> dict[str, Any]:
    trial: dict[str, Any] = state["trial"]
    return trial


def test_the_websocket_starts_and_ends_a_trial_and_refuses_what_is_not_allowed() -> None:
    console = make_console(mode=Mode.SEMI_AUTO, script=spinning(), autostart=False, config=FAST)

    async def main() -> None:
        async with operator_and_observer(console) as (_port, ws, watcher):
            waiting = await ws.expect("state")
            assert _trial(waiting)["state"] == "waiting_for_start"
            assert _trial(waiting)["elapsed_s"] == 0 and _trial(waiting)["summary"] is None
            assert (await ws.request({"type": "take_control"}))["type"] == "ack"
            await ws.request({"type": "set_mode", "mode": "teleop"})  # set up before Start
            refused = await ws.request({"type": "teleop", "action": "forward"})
            assert refused["code"] == "waiting_for_start"
            assert "press Start to begin the trial" in refused["detail"]
            ended_early = await ws.request({"type": "end_trial"})
            assert ended_early["code"] == "trial_not_started"
            for kind in ("start_trial", "end_trial"):
                observer = await watcher.request({"type": kind})
                assert observer["code"] == "observer_cannot_run_trials", observer
            assert console.driver.moves == []

            assert (await ws.request({"type": "start_trial"}))["type"] == "ack"
            started = await ws.expect("event", lambda m: m["kind"] == "trial_started")
            assert started["data"]["by"] == "Operator"
            assert started["data"]["mode"] == "teleop"
            running = await ws.expect("state", lambda m: _trial(m)["state"] == "running")
            assert _trial(running)["started_at"] == started["time"]
            again = await ws.request({"type": "start_trial"})
            assert again["code"] == "trial_running"
            step = await ws.request({"type": "teleop", "action": "rotate_left"})
            assert step["type"] == "ack"
            await ws.state_after(step["id"])
            await watcher.server_time_passes(0.2)  # the clock runs from Start

            assert (await ws.request({"type": "end_trial"}))["type"] == "ack"
            ended = await watcher.expect("event", lambda m: m["kind"] == "trial_ended")
            summary = ended["data"]["summary"]
            assert ended["data"]["reason"] == "operator"
            assert ended["data"]["by"] == "Operator"
            assert summary["moves"] == 1 and summary["operator_moves"] == 1
            assert summary["elapsed_s"] >= 0.2
            assert summary["victims_in_scene"] == 0 and summary["false_tags"] == 0
            state = await watcher.expect("state", lambda m: _trial(m)["state"] == "ended")
            assert _trial(state)["summary"] == summary
            assert _trial(state)["elapsed_s"] == summary["elapsed_s"]
            after = await ws.request({"type": "teleop", "action": "forward"})
            assert after["code"] == "trial_ended"
            for kind in ("start_trial", "end_trial"):
                assert (await ws.request({"type": kind}))["code"] == "trial_ended"

    run(main())
    assert len(console.driver.moves) == 1


def test_rest_reads_starts_and_ends_the_trial_with_the_same_refusals() -> None:
    console = make_console(mode=Mode.SEMI_AUTO, script=spinning(), autostart=False, config=FAST)

    async def main() -> None:
        async with (
            serving(console) as port,
            httpx.AsyncClient(base_url=f"http://127.0.0.1:{port}") as api,
        ):

            async def call(method: str, path: str, token: str | None) -> httpx.Response:
                headers = {"Authorization": f"Bearer {token}"} if token else {}
                return await api.request(method, path, headers=headers)

            assert (await call("GET", "/api/trial", None)).status_code == 401
            waiting = (await call("GET", "/api/trial", OBSERVER)).json()
            assert waiting["state"] == "waiting_for_start" and waiting["time_limit_s"] is None
            refused = await call("POST", "/api/trial/start", OBSERVER)
            assert refused.status_code == 403
            assert refused.json()["code"] == "observer_cannot_run_trials"
            early = await call("POST", "/api/trial/end", OPERATOR)
            assert early.status_code == 409 and early.json()["code"] == "trial_not_started"

            started = await call("POST", "/api/trial/start", OPERATOR)
            assert started.status_code == 200 and started.json()["state"] == "running"
            assert started.json()["started_by"] == "Operator (REST)"
            twice = await call("POST", "/api/trial/start", EXPERIMENTER)
            assert twice.status_code == 409 and twice.json()["code"] == "trial_running"
            while not console.driver.moves:
                await asyncio.sleep(0.01)

            ended = await call("POST", "/api/trial/end", EXPERIMENTER)
            assert ended.status_code == 200
            body = ended.json()
            assert body["state"] == "ended" and body["end_reason"] == "experimenter"
            assert body["summary"]["moves"] == console.runtime.counts["moves"] >= 1
            assert (await call("GET", "/api/trial", OPERATOR)).json() == body
            again = await call("POST", "/api/trial/end", OPERATOR)
            assert again.status_code == 409 and again.json()["code"] == "trial_ended"
            restart = await call("POST", "/api/trial/start", OPERATOR)
            assert restart.status_code == 409 and restart.json()["code"] == "trial_ended"
            assert "reset the scene" in restart.json()["detail"]

            # A new session (the experimenter resets the scene) waits for Start again.
            reset = await call("POST", "/api/scene/reset", EXPERIMENTER)
            assert reset.status_code == 200
            fresh = (await call("GET", "/api/trial", OBSERVER)).json()
            assert fresh["state"] == "waiting_for_start" and fresh["summary"] is None

    run(main())


def test_serve_waits_for_start_and_ends_the_trial_at_its_time_limit() -> None:
    port, viser = free_port(), free_port()
    env = {**os.environ, **{f"HRI_{k.upper()}": v for k, v in TOKENS.items()}}
    args = [
        *("--http-port", str(port), "--viser-port", str(viser)),
        *("--robot", "sim://A?speed=max", "--mode", "autonomous", "--brain", "frontier"),
        *("--trial-time-limit-s", "1.5"),
    ]

    async def main() -> None:
        async with client(port, OPERATOR) as ws:
            waiting = await ws.expect("state")
            assert _trial(waiting)["state"] == "waiting_for_start"
            assert _trial(waiting)["time_limit_s"] == 1.5
            still = await ws.server_time_passes(1.0)
            assert still["counts"]["moves"] == 0 and _trial(still)["state"] == "waiting_for_start"
            assert (await ws.request({"type": "start_trial"}))["type"] == "ack"
            ended = await ws.expect("event", lambda m: m["kind"] == "trial_ended", timeout=30)
            assert ended["data"]["reason"] == "time_limit" and ended["data"]["by"] is None
            summary = ended["data"]["summary"]
            assert summary["elapsed_s"] == 1.5  # exactly its limit, however late it was seen
            assert 0 < summary["coverage"] <= 1 and summary["victims_in_scene"] > 0
            frozen = await ws.expect("state", lambda m: _trial(m)["state"] == "ended")
            later = await ws.server_time_passes(0.5)
            assert later["counts"]["moves"] == frozen["counts"]["moves"] == summary["moves"]

    with serve_process(args, env, timeout=30, drain=True, autostart=False):
        run(main())
