"""The replay console in a real browser: a scripted session recorded by the real recorder
into a real SQLite file, replayed by ``ReplayConsole`` behind its gate; the tab sees the
timeline, plays, seeks and steps, the panels follow, and nothing in it can drive."""

from __future__ import annotations

import asyncio
import re
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import numpy as np
import pytest
import uvicorn
from fastapi import FastAPI
from playwright.sync_api import Locator, Page, expect

from hri_web import pages
from hri_web.replay import ReplayConsole
from hri_web.replay_pages import desk_of
from robot_bridge.types import Action
from server.api.app import create_app
from server.api.gate import AuthLimiter, FrontDoor
from server.control import Role
from server.deliberation.cells import CellBelief
from server.deliberation.decisions import (
    ActionDecision,
    ExitScene,
    Mode,
    Prompt,
    PromptKind,
    PromptResponse,
    Tag,
)
from server.events import Event, StateSnapshot
from server.recording import Recorder, SessionInfo
from server.recording.replay import ReplaySource
from server.settings import resolve_tokens
from tests.hri_web.conftest import OBSERVER, OPERATOR, shot, wait_for
from tests.hri_web.test_console import button
from tests.security.token_helpers import FakeClock
from tests.server.console_helpers import make_console, run, settings
from tests.server.process_helpers import free_port

LOAD_MS = 30_000
SCRIPT = [
    ActionDecision(Action.FORWARD, "explore east"),
    Prompt(
        1,
        PromptKind.VICTIM,
        "warm patch ahead",
        cell=(3, 1),
        p=0.625,
        thermal_crop=np.full((3, 4), 305.0, dtype=np.float32),
    ),
    ActionDecision(Action.ROTATE_RIGHT, "face south"),
    ActionDecision(Action.ROTATE_LEFT, "face east"),
    Tag((4, 3), 0.875),
    ExitScene("all explored"),
]
DRIVING = ("E-STOP", "Take control", "Release control", "▲ Fwd", "■ Stop (Space)")


def record(path: Path) -> None:
    """A session of a few seconds (each move takes 0.2 s; the prompt is answered after
    it has stood open a while), recorded into ``path``."""
    console = make_console(mode=Mode.SEMI_AUTO, script=SCRIPT, move_seconds=0.2)
    runtime = console.runtime
    spec = runtime.map_spec

    def describe() -> SessionInfo:
        cells = tuple(c for c in runtime.map_cells() if c[2] != CellBelief.UNKNOWN)
        return SessionInfo(spec.width, spec.height, spec.cell_m, cells=cells)

    recorder = Recorder.open(path, describe=describe)
    heard: list[Event] = []
    runtime.bus.listeners.append(heard.append)

    async def main() -> None:
        runtime.add_recorder(recorder)
        await runtime.start()
        operator = runtime.connect("tester", Role.OPERATOR, keepalive=False)
        await runtime.commands.take_control(operator)
        while runtime.open_prompt is None:
            await asyncio.sleep(0.01)
        await asyncio.sleep(0.5)  # the prompt stands open a while
        await runtime.commands.answer(operator, 1, PromptResponse.TAG)
        # Until every viewer was shown the end (a state saying so went out), then a moment.
        while not any(isinstance(e.body, StateSnapshot) and e.body.done for e in heard):
            await asyncio.sleep(0.01)
        await asyncio.sleep(0.2)
        await runtime.commands.release_control(operator)
        await runtime.close()

    # On a thread of its own: Playwright's sync API holds an event loop on this one.
    failed: list[BaseException] = []

    def on_its_own_loop() -> None:
        try:
            run(main())
        except BaseException as error:
            failed.append(error)

    thread = threading.Thread(target=on_its_own_loop)
    thread.start()
    thread.join(60)
    assert not thread.is_alive(), "the recorded session did not end"
    if failed:
        raise failed[0]


@dataclass
class Replay:
    console: ReplayConsole
    clock: FakeClock
    database: Path


@pytest.fixture(scope="module")
def replay(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Replay]:
    path = tmp_path_factory.mktemp("replay") / "console.sqlite"
    record(path)
    port = free_port()
    app_settings = settings(viser_port=port)
    door = FrontDoor(
        app_settings, resolve_tokens(app_settings), AuthLimiter.from_settings(app_settings)
    )
    clock = FakeClock()
    console = ReplayConsole(ReplaySource.open(path, 1), door, port=port, clock=clock)
    console.start()
    yield Replay(console, clock, path)
    console.close()


def seen(locator: Locator) -> None:
    """``locator`` is shown (as long as a page load may take: a loaded machine's software
    WebGL can hold the tab for seconds)."""
    expect(locator).to_be_visible(timeout=LOAD_MS)


def url(console: ReplayConsole, token: str | None) -> str:
    base = f"http://127.0.0.1:{console.port}/"
    return base if token is None else f"{base}?token={token}"


def timeline(page: Page) -> str:
    return page.get_by_text(re.compile(r"^t = ")).first.inner_text()


def open_replay(page: Page, console: ReplayConsole, token: str) -> None:
    page.goto(url(console, token))
    expect(page.get_by_text("Timeline", exact=True)).to_be_visible(timeout=LOAD_MS)
    expect(page.get_by_text(re.compile(r"^t = "))).to_be_visible(timeout=LOAD_MS)


def last_event(page: Page) -> str:
    return page.get_by_text("Last event: #", exact=False).inner_text()


def test_the_replay_plays_seeks_and_steps_and_nothing_in_it_drives(
    page: Page, replay: Replay
) -> None:
    console, clock = replay.console, replay.clock
    console.pause()
    console.seek(0.0)
    open_replay(page, console, OPERATOR)  # even the operator's token only watches
    total = re.search(r"/ (\d\d:\d\d\.\d)", timeline(page))
    assert total is not None and total[1] != "00:00.0", timeline(page)
    seen(page.get_by_text("paused", exact=False).first)
    seen(page.get_by_text("Waiting for the robot"))  # nothing was sent at t = 0 yet
    for name in DRIVING:
        expect(button(page, name)).to_have_count(0)
    for text in ("Front camera", "Thermal (°C)", "IR proximity", "Status", "Session"):
        seen(page.get_by_text(text, exact=True).first)
    shot(page, "replay-start")

    page.get_by_role("combobox", name="Speed").click()
    page.get_by_role("option", name="0.5×").click()
    button(page, "▶ Play").click()
    seen(page.get_by_text("playing at 0.5×", exact=False))
    clock.advance(1.0)  # half a second of the session at 0.5×
    seen(page.get_by_text(re.compile(r"^t = 00:00\.5 / ")))
    seen(page.get_by_text("Mode: semi_auto"))
    button(page, "‖ Pause").click()
    seen(page.get_by_text("paused", exact=False).first)
    clock.advance(5.0)
    turns = console.turns
    wait_for("the player to turn a few times", lambda: console.turns > turns + 3)
    assert timeline(page).startswith("t = 00:00.5 / "), timeline(page)  # paused: it stays
    shot(page, "replay-paused")

    slider = page.get_by_role("slider").first
    slider.focus()
    slider.press("End")
    seen(page.get_by_text("at the end", exact=False))
    seen(page.get_by_text("Scene explored: the robot left it."))
    seen(page.get_by_text("Victims found: 2", exact=False))
    assert timeline(page).startswith(f"t = {total[1]}"), timeline(page)
    shot(page, "replay-end")

    slider.press("Home")
    seen(page.get_by_text("Waiting for the robot"))
    expect(page.get_by_text("Scene explored")).to_have_count(0)
    # Step by event up to the victim prompt: it shows as it did live, its answers disabled.
    prompt = page.get_by_text("Possible victim: tag or reject?")
    for _ in range(20):
        before = last_event(page)
        button(page, "Next event ▶").click()
        wait_for("a step to the next event", lambda b=before: last_event(page) != b, LOAD_MS)
        if prompt.count():
            break
    seen(prompt)
    assert "prompt_opened" in last_event(page), last_event(page)
    seen(page.get_by_text("Victims found: 0", exact=False))
    expect(button(page, "Tag victim")).to_be_disabled()
    expect(button(page, "Reject")).to_be_disabled()
    for name in DRIVING:
        expect(button(page, name)).to_have_count(0)
    shot(page, "replay-stepped-to-prompt")
    button(page, "◀ Previous event").click()
    expect(prompt).to_have_count(0, timeout=LOAD_MS)


def test_the_replay_asks_for_a_token_and_takes_the_observers(page: Page, replay: Replay) -> None:
    page.goto(url(replay.console, None))
    expect(page.get_by_text("Token needed")).to_be_visible(timeout=LOAD_MS)
    expect(page.get_by_text("Timeline", exact=True)).to_have_count(0)
    page.get_by_role("textbox").first.fill(OBSERVER)
    button(page, "Enter").click()
    seen(page.get_by_text("Timeline", exact=True))
    for name in DRIVING:
        expect(button(page, name)).to_have_count(0)


@pytest.fixture
def landing(replay: Replay) -> Iterator[tuple[str, FastAPI]]:
    """A live console (teleop, nothing scripted) whose database holds the recording,
    served in-process with its pages; yields its address and app."""
    console = make_console()
    app = create_app(
        settings(database=replay.database), lambda: console.runtime, routers=[pages.router]
    )
    port = free_port()
    server = uvicorn.Server(
        uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning", lifespan="on")
    )
    thread = threading.Thread(target=lambda: asyncio.run(server.serve()), daemon=True)
    thread.start()
    wait_for("the live console to start", lambda: server.started, timeout=20)
    try:
        yield f"http://127.0.0.1:{port}", app
    finally:
        desk_of(app).close()
        server.should_exit = True
        thread.join(20)


def test_the_landing_pages_replay_entry_lists_the_sessions_and_opens_one(
    page: Page, landing: tuple[str, FastAPI]
) -> None:
    base, app = landing
    assert httpx.get(f"{base}/replay", timeout=10).status_code == 401  # no token, no list
    # A session that is not there: its error, escaped, and no replay started.
    cookie = {"hri_token": OBSERVER}
    missing = httpx.post(f"{base}/replay/99", cookies=cookie, timeout=10)
    assert missing.status_code == 404 and "no session 99" in missing.text
    assert desk_of(app).console is None

    page.goto(f"{base}/?token={OBSERVER}")
    page.locator("#replay-link").click()
    seen(page.get_by_text("Recorded sessions"))
    expect(page.locator("#sessions tr")).to_have_count(2)  # the heading and session 1
    expect(page.locator("#sessions")).to_contain_text("ended")
    shot(page, "replay-sessions-page")
    page.locator("#replay-1").click()
    seen(page.locator("#replay-console-link"))
    replaying = desk_of(app).console
    assert replaying is not None and replaying.source.session.id == 1
    page.locator("#replay-console-link").click()  # the landing page's cookie lets it in
    seen(page.get_by_text("Timeline", exact=True))
    seen(page.get_by_text("watching a replay of session 1", exact=False))
    for name in DRIVING:
        expect(button(page, name)).to_have_count(0)
