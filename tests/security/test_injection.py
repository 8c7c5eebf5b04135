"""Issue 11, point 1: text from outside (a client's name, a prompt's reason, a scene's name)
reaches every viewer's page as text, never as markup.

The payloads are the ones that ran script in every tab before: a ``<script>``, an
``<iframe srcdoc=…>`` (same origin, so it reached the parent page), a ``<style>`` that hid
every E-STOP button, a markdown link to ``javascript:`` and an ``<img onerror>``. They are
shown in viser (its markdown passes raw HTML through) and in the teleop page, in Chromium;
each page is then checked for what the payload would have done.
"""

from __future__ import annotations

import asyncio
import html
import re
from typing import Any

import httpx
from hypothesis import given
from hypothesis import strategies as st
from playwright.sync_api import Page, expect

import sim
from hri_web.panels.prompts import prompt_text
from hri_web.panels.session import status_text
from hri_web.text import markdown_text
from robot_bridge.types import LinkState
from server.control import Role
from server.deliberation.decisions import Mode, Prompt, PromptKind
from server.events import StateSnapshot
from tests.hri_web.conftest import EXPERIMENTER, OPERATOR, Served, shot, wait_for
from tests.hri_web.test_console import button, open_console
from tests.server.console_helpers import COURSE, make_console, run, serving
from tests.server.ws_client import client

PAYLOADS = (
    "<script>window.__pwned='script'</script>",
    "<iframe srcdoc=\"<script>parent.__pwned='iframe'</script>\"></iframe>",
    "<style>button{display:none !important}</style>",
    "[click me](javascript:window.__pwned='link')",
    "<img src=x onerror=\"window.__pwned='img'\">",
)
HOSTILE = " ".join(PAYLOADS)

# The page has been hurt if any of these is found.
HARM = """() => ({
  pwned: window.__pwned === undefined ? null : String(window.__pwned),
  iframes: document.querySelectorAll('iframe[srcdoc]').length,
  injectedStyles: [...document.querySelectorAll('style')]
      .filter((s) => s.textContent.includes('display:none !important')).length,
  scripts: [...document.querySelectorAll('script')]
      .filter((s) => s.textContent.includes('__pwned')).length,
  jsLinks: document.querySelectorAll('a[href^="javascript"]').length,
  images: document.querySelectorAll('img[onerror]').length,
})"""
UNHARMED = {
    "pwned": None,
    "iframes": 0,
    "injectedStyles": 0,
    "scripts": 0,
    "jsLinks": 0,
    "images": 0,
}


def _unescape_markdown(text: str) -> str:
    """What a reader sees of ``markdown_text``'s output: backslash escapes and entities
    undone (CommonMark's rules for both)."""
    return html.unescape(re.sub(r"\\([!-/:-@\[-`{-~])", r"\1", text))


@given(st.text(max_size=300))
def test_markdown_text_shows_exactly_the_text_and_opens_no_markup(text: str) -> None:
    escaped = markdown_text(text)
    assert "<" not in escaped and "\n" not in escaped
    # Every punctuation character is escaped (so no link, emphasis or code can start) …
    assert not re.search(r"(?<!\\)[\[\]()*_`!|{}#]", re.sub(r"\\\\", "", escaped))
    # … and the reader sees the original, with line breaks as spaces.
    assert _unescape_markdown(escaped) == re.sub(r"[\r\n\t\v\f\u2028\u2029]+", " ", text)


def test_markdown_text_cuts_long_text_with_an_ellipsis() -> None:
    assert _unescape_markdown(markdown_text("x" * 900, max_length=40)) == "x" * 39 + "…"


def test_every_label_in_the_status_and_prompt_markdown_is_escaped() -> None:
    snapshot = StateSnapshot(
        pose=None, mode=Mode.TELEOP, holder=HOSTILE, holder_role=Role.OPERATOR, estop=False,
        driver=HOSTILE, link=LinkState.CONNECTED, coverage=0.0, victims=(), counts=(),
        moving=False, operator_driving=False, done=False, pending_prompt=None,
        last_command_id=None, utilities=None, direction=None,
    )  # fmt: skip
    for text in (
        status_text(snapshot, None, ""),
        prompt_text(Prompt(3, PromptKind.TAKEOVER, HOSTILE)),
    ):
        assert "<" not in text and "](" not in text
        assert "script" in text  # shown, as text


def test_a_client_name_with_markup_is_refused_at_hello_and_the_label_stays() -> None:
    console = make_console()

    async def main() -> None:
        async with serving(console) as port, client(port, OPERATOR) as ws:
            for name in (*PAYLOADS, "x" * 41, " leading space", "tab\tname", "ünïcode"):
                reply = await ws.request({"type": "hello", "client": name})
                assert reply["type"] == "error" and reply["code"] == "invalid_fields", reply
                assert "client name" in reply["detail"] and "letters, digits" in reply["detail"]
            assert (await ws.request({"type": "hello", "client": "gamepad 2.0_a-b"}))[
                "type"
            ] == "ack"
            assert (await ws.request({"type": "take_control"}))["type"] == "ack"
            state = await ws.expect("state", lambda m: m["control"]["you"])
            assert state["control"]["holder"] == "gamepad 2.0_a-b"

    run(main())


def _hostile_console() -> Any:
    """A console on a scene named with the payloads, a takeover prompt whose reason is
    them, and a client labelled with them holding control (as if a name had got past
    hello): every place outside text reaches a page."""
    scene = sim.parse_scene(COURSE.replace("# scene: course", f"# scene: {HOSTILE}"))
    return make_console(
        mode=Mode.SEMI_AUTO, scene=scene, script=[Prompt(1, PromptKind.TAKEOVER, HOSTILE)]
    )


def _hostile_holder(console: Any) -> None:
    runtime = console.runtime
    intruder = runtime.connect(HOSTILE, Role.EXPERIMENTER, keepalive=False)
    assert runtime.loop is not None
    asyncio.run_coroutine_threadsafe(runtime.commands.take_control(intruder), runtime.loop).result(
        10
    )


def test_the_viser_console_shows_hostile_labels_as_text(
    page: Page, in_process_factory: Any
) -> None:
    console = _hostile_console()
    served: Served = in_process_factory(console)
    _hostile_holder(console)
    open_console(page, served.console(OPERATOR))
    expect(page.get_by_text("The robot is stuck: take control?")).to_be_visible()
    # The payloads are on the page, as the characters they are …
    expect(page.get_by_text("<script>window.__pwned='script'</script>").first).to_be_visible()
    expect(page.get_by_text("[click me](javascript:", exact=False).first).to_be_visible()
    expect(page.get_by_text("<iframe srcdoc=", exact=False).first).to_be_visible()
    # … and did nothing: the E-STOP is still there for everyone.
    expect(button(page, "E-STOP")).to_be_visible()
    assert page.evaluate(HARM) == UNHARMED
    shot(page, "security-viser-hostile-labels")


def test_the_teleop_page_shows_hostile_labels_as_text(page: Page, in_process_factory: Any) -> None:
    console = _hostile_console()
    served: Served = in_process_factory(console)
    _hostile_holder(console)
    page.goto(served.page(f"/teleop?token={EXPERIMENTER}"))
    expect(page.locator("#status")).to_contain_text("<script>window.__pwned", timeout=15_000)
    expect(page.locator("#prompt")).to_contain_text("<iframe srcdoc=")
    expect(page.locator("#estop")).to_be_visible()
    assert page.evaluate(HARM) == UNHARMED
    # Only the page's own elements: text nodes, bold runs and line breaks.
    tags = page.evaluate(
        "() => [...document.querySelectorAll('#status *, #prompt *')].map((e) => e.tagName)"
    )
    assert set(tags) <= {"B", "BR", "SPAN", "DIV", "BUTTON"}, tags
    shot(page, "security-teleop-hostile-labels")


def test_every_page_of_the_http_port_has_a_content_security_policy(
    in_process_factory: Any,
) -> None:
    served: Served = in_process_factory(make_console())
    for path in ("/", f"/?token={OPERATOR}", "/teleop", "/docs", "/api/status", "/nope"):
        reply = httpx.get(served.page(path), timeout=10)
        policy = reply.headers.get("content-security-policy", "")
        assert "default-src 'none'" in policy, (path, policy)
        assert "unsafe-inline" not in policy.split("style-src")[0], (path, policy)
        assert "frame-ancestors" in policy, (path, policy)
        assert reply.headers["referrer-policy"] == "no-referrer"
        assert reply.headers["x-content-type-options"] == "nosniff"


def test_the_teleop_pages_policy_runs_no_inline_script(page: Page, in_process_factory: Any) -> None:
    served: Served = in_process_factory(make_console())
    page.goto(served.page(f"/teleop?token={OPERATOR}"))
    expect(page.locator("#status")).to_contain_text("Mode teleop", timeout=15_000)
    ran = page.evaluate(
        """() => { const s = document.createElement('script');
                   s.textContent = 'window.__inline = 1'; document.head.appendChild(s);
                   return window.__inline === 1; }"""
    )
    assert ran is False
    # The page's own script and style still work under it: the status came, styled.
    color = page.evaluate("() => getComputedStyle(document.getElementById('estop')).color")
    assert color == "rgb(255, 255, 255)"
    wait_for(
        "the viser console in the frame", lambda: page.locator("#console").get_attribute("src")
    )
