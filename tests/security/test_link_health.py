"""Link health (issue 11, point 9): the counters in ``/api/status``, a link problem published
once and not at every retry, and a deadman that stands down when its step is over."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import httpx

from server.deliberation.decisions import Mode
from server.events import Event
from server.link_events import LinkProblem
from tests.security.robot_link_helpers import serial_console, wait_for
from tests.server.console_helpers import OPERATOR, make_console, run, serving
from tests.server.ws_client import client


def test_status_carries_the_links_counters(tmp_path: Path) -> None:
    console, robot = serial_console(tmp_path / "robot", mode=Mode.TELEOP)

    async def main() -> dict[str, Any]:
        async with serving(console) as port:
            await wait_for(
                "a few packets",
                lambda: console.runtime.bridge.driver.health().packets_received > 20,
            )
            async with httpx.AsyncClient(base_url=f"http://127.0.0.1:{port}") as api:
                reply = await api.get(
                    "/api/status", headers={"Authorization": f"Bearer {OPERATOR}"}
                )
            assert reply.status_code == 200
            return dict(reply.json()["link_health"])

    try:
        health = run(main())
    finally:
        robot.stop()
    assert health["state"] == "connected"
    assert health["packets_received"] > 20 and health["packets_sent"] > 0
    for counter in ("crc_errors", "framing_errors", "lost_packets", "resyncs", "reconnects"):
        assert health[counter] == 0, counter  # a clean pseudo-terminal
    assert 0 <= health["last_heard_s"] < 1.0


def test_a_link_down_is_published_once_not_at_every_retry(tmp_path: Path) -> None:
    console, robot = serial_console(tmp_path / "robot", mode=Mode.TELEOP)
    runtime = console.runtime
    problems: list[Event] = []
    failed_looks = 0

    async def main() -> None:
        nonlocal failed_looks
        sense = runtime.bridge.sense

        async def counted() -> Any:
            nonlocal failed_looks
            try:
                return await sense()
            except Exception:
                failed_looks += 1
                raise

        runtime.bridge.sense = counted  # type: ignore[method-assign]
        runtime.bus.listeners.append(
            lambda e: problems.append(e) if isinstance(e.body, LinkProblem) else None
        )
        async with serving(console):
            await wait_for("a first look", lambda: runtime.snapshot().pose is not None)
            robot.stop()  # unplugged for good: the driver keeps trying to reconnect
            await wait_for("four failed looks", lambda: failed_looks >= 4, timeout=10)

    run(main())
    assert len(problems) == 1, [e.body for e in problems]


def test_a_finished_step_disarms_the_deadman_and_counts_no_stop() -> None:
    console = make_console()  # the simulator at full speed

    async def main() -> None:
        async with serving(console) as port:
            async with client(port, OPERATOR) as ws:
                await ws.request({"type": "take_control"})
                step = await ws.request({"type": "teleop", "action": "rotate_left"})
                await ws.state_after(step["id"])
                assert not console.runtime.deadman.armed
            # The client went away with nothing under way: no deadman stop to count.
            await wait_for("the runtime heard", lambda: not console.runtime.clients)

    run(main())
    assert console.runtime.counts["deadman_stops"] == 0
    assert len(console.driver.moves) == 1
