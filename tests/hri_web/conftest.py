"""Browser tests of the operator's console: a real ``hri-console serve`` (the simulator) or an
in-process app on free ports, driven by Debian's headless Chromium through Playwright.

Screenshots of every state go to ``test-artifacts/`` (git-ignored).
"""

from __future__ import annotations

import asyncio
import os
import re
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest
import uvicorn
from playwright.sync_api import Browser, Page, Playwright, sync_playwright

from hri_web import ViserConsole, console_url, pages
from server.api.app import create_app
from server.api.gate import FrontDoor
from server.runtime import Runtime
from tests.server.console_helpers import EXPERIMENTER, TOKENS, Console, settings
from tests.server.process_helpers import ROOT, free_port, serve_process

ARTIFACTS = ROOT / "test-artifacts"
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"]
OPERATOR, OBSERVER = TOKENS["operator_token"], TOKENS["observer_token"]


@dataclass
class Served:
    """A console being served: its HTTP and viser ports."""

    http_port: int
    viser_port: int

    def console(self, token: str | None) -> str:
        """The viser console's URL, logged in with ``token`` (or not)."""
        return console_url("127.0.0.1", self.viser_port, token)

    def view(self) -> str:
        """The view-only console (``/view``) the teleop page frames (its cookie lets it in)."""
        return self.console(None) + "view"

    def page(self, path: str) -> str:
        """A page of the FastAPI app."""
        return f"http://127.0.0.1:{self.http_port}{path}"

    def status(self) -> dict[str, Any]:
        """``GET /api/status`` as the experimenter."""
        reply = httpx.get(
            self.page("/api/status"),
            headers={"Authorization": f"Bearer {EXPERIMENTER}"},
            timeout=10,
        )
        reply.raise_for_status()
        data: dict[str, Any] = reply.json()
        return data

    def rest(self, method: str, path: str, body: dict[str, Any] | None = None) -> httpx.Response:
        """A REST call as the experimenter."""
        return httpx.request(
            method,
            self.page(path),
            json=body,
            headers={"Authorization": f"Bearer {EXPERIMENTER}"},
            timeout=10,
        )


def wait_for(what: str, check: Any, timeout: float = 10.0, every: float = 0.1) -> Any:
    """Poll ``check()`` until it returns something true; fail naming ``what``."""
    deadline = time.monotonic() + timeout
    last = None
    while time.monotonic() < deadline:
        last = check()
        if last:
            return last
        time.sleep(every)
    raise AssertionError(f"{what}: not within {timeout} s (last: {last!r})")


def console_time_passes(page: Page, seconds: int = 1) -> None:
    """Wait until the viser tab shows a trial time ``seconds`` later than it shows now: the
    console has gone on rendering its state for the tab that long since (what the tab sent
    before has been handled, what the console would do by itself it has done), however fast
    the machine. A sleep of the test's own proves nothing of the sort. The trial must be
    running (the consoles of these tests start it at once: ``--autostart``)."""
    timer = page.get_by_text("Trial time:").first

    def shown() -> int:
        found = re.search(r"(\d+):(\d+)", timer.inner_text())
        assert found is not None, timer.inner_text()
        return int(found[1]) * 60 + int(found[2])

    # The timer shows whole seconds: one more than asked is at least ``seconds`` later.
    since = shown()
    wait_for(f"{seconds} s more of the console's session time", lambda: shown() > since + seconds)


def teleop_page_hears_time_pass(page: Page, seconds: float) -> None:
    """Wait until the teleop page has heard a state the server stamped ``seconds`` after the
    newest one it had: the server and the page (its timers run between the messages it
    handles) have both gone on that long, however fast the machine."""
    since = page.evaluate("window.teleop.last.time")
    wait_for(
        f"the page to hear {seconds} s of the server's time",
        lambda: page.evaluate("window.teleop.last.time") >= since + seconds,
    )


def shot(page: Page, name: str) -> Path:
    """Save a screenshot of ``page`` as ``test-artifacts/NAME.png``."""
    ARTIFACTS.mkdir(exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    page.screenshot(path=str(path))
    return path


# Module scope: Playwright's sync API keeps an event loop on this thread while it runs,
# which later tests' asyncio.run() must not find.
@pytest.fixture(scope="module")
def playwright() -> Iterator[Playwright]:
    with sync_playwright() as driver:
        yield driver


@pytest.fixture(scope="module")
def browser(playwright: Playwright) -> Iterator[Browser]:
    if not Path(CHROMIUM).exists():
        pytest.fail(f"the browser tests need Debian's chromium at {CHROMIUM}: make chromium")
    launched = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
    yield launched
    launched.close()


@pytest.fixture
def page(browser: Browser) -> Iterator[Page]:
    context = browser.new_context(viewport={"width": 1440, "height": 900})
    opened = context.new_page()
    yield opened
    context.close()


@pytest.fixture(scope="module")
def served() -> Iterator[Served]:
    """``hri-console serve`` in teleop on scene A, a move taking 0.2 s."""
    http_port, viser_port = free_port(), free_port()
    env = {**os.environ, **{f"HRI_{k.upper()}": v for k, v in TOKENS.items()}}
    args = [
        *("--http-port", str(http_port), "--viser-port", str(viser_port)),
        *("--robot", "sim://A?speed=5", "--mode", "teleop", "--brain", "frontier"),
        "--autostart",
    ]
    with serve_process(args, env, timeout=30, drain=True) as serving_:
        # A token from the environment is never printed: the URL names its variable.
        printed = serving_.printed
        assert console_url("127.0.0.1", viser_port, "$HRI_OPERATOR_TOKEN") in printed, printed
        assert OPERATOR not in printed
        yield Served(http_port, viser_port)


@pytest.fixture
def in_process_factory() -> Iterator[Any]:
    """Serve a test ``Console`` (scripted controller) with the viser console, in a thread."""
    stops: list[Any] = []

    def serve(console: Console, **overrides: Any) -> Served:
        http_port, viser_port = free_port(), free_port()
        app_settings = settings(viser_port=viser_port, **overrides)

        def viser(runtime: Runtime, door: FrontDoor) -> ViserConsole:
            return ViserConsole(runtime, door, port=viser_port)

        app = create_app(
            app_settings, lambda: console.runtime, companions=[viser], routers=[pages.router]
        )
        config = uvicorn.Config(
            app, host="127.0.0.1", port=http_port, log_level="warning", lifespan="on"
        )
        server = uvicorn.Server(config)
        thread = threading.Thread(target=lambda: asyncio.run(server.serve()), daemon=True)
        thread.start()
        wait_for("the in-process console to start", lambda: server.started, timeout=20)

        def stop() -> None:
            server.should_exit = True
            thread.join(20)

        stops.append(stop)
        return Served(http_port, viser_port)

    yield serve
    for stop in stops:
        stop()
