"""The teleop page is one client: the 3-D console it embeds is the view-only console
(``/view``), which never asks for control, answers nothing and shows no control panel, so
the page shows exactly one "Take control" (its own), and it drives from semi_auto. In
Debian's Chromium, with the real console in the frame."""

from __future__ import annotations

import re
from typing import Any

import pytest
from playwright.sync_api import Page, expect

from hri_web.session import VIEW_NAME
from hri_web.tab_view import VIEW_ONLY_TEXT
from hri_web.viser_page import is_view_path
from server.control import Role
from server.deliberation.decisions import Mode, Prompt, PromptKind
from tests.hri_web.conftest import OPERATOR, shot, wait_for
from tests.server.console_helpers import make_console

pytestmark = pytest.mark.timeout(300)  # the page and its frame's software WebGL, 2 cores

SLOW_MS = 120_000
TAKE = re.compile(r"^\s*Take control")


def test_the_teleop_page_shows_one_take_control_and_drives_from_semi_auto(
    page: Page, in_process_factory: Any
) -> None:
    console = make_console(mode=Mode.SEMI_AUTO)
    served = in_process_factory(console)
    runtime = console.runtime
    page.goto(served.page(f"/teleop?token={OPERATOR}"))
    expect(page.locator("#console")).to_have_attribute("src", served.view())
    frame = page.frame_locator("#console")
    # The view is up: its sensors and map, and it says it is a view.
    expect(frame.get_by_text("Hottest in view:")).to_contain_text("°C", timeout=SLOW_MS)
    expect(frame.get_by_text("View only")).to_be_visible(timeout=SLOW_MS)
    assert VIEW_ONLY_TEXT.startswith("**View only**")
    expect(page.locator("#driving")).to_contain_text("ROBOT DRIVING (semi_auto)", timeout=SLOW_MS)

    # One take-control affordance: the page's. The frame has none, nor any other control.
    expect(page.get_by_role("button", name=TAKE)).to_have_count(1)
    expect(page.locator("#take")).to_be_visible()
    expect(frame.get_by_role("button", name=TAKE)).to_have_count(0)
    for name in ("E-STOP", "Reset e-stop", "Hand back to robot", "Send robot to a cell"):
        expect(frame.get_by_role("button", name=name, exact=True)).to_have_count(0)
    expect(frame.get_by_text("Mode", exact=True)).to_have_count(0)
    # In the runtime the view is an observer: it can neither hold nor ask for control.
    views = [c for c in runtime.clients if c.label == VIEW_NAME]
    assert len(views) == 1 and views[0].role is Role.OBSERVER, runtime.clients
    assert [c.role for c in runtime.clients if c.label != VIEW_NAME] == [Role.OPERATOR]
    shot(page, "teleop-page-with-view")

    # The page switches to teleop (taking control) and drives a step.
    page.locator("#mode").select_option("teleop")
    expect(page.locator("#driving")).to_contain_text("YOU ARE DRIVING", timeout=SLOW_MS)
    holder = runtime.control.holder
    assert holder is not None and holder.role is Role.OPERATOR and holder.label != VIEW_NAME
    before = runtime.snapshot().pose
    page.locator("#right").click(timeout=SLOW_MS)
    wait_for("the page's step", lambda: runtime.snapshot().pose != before, timeout=60)
    # The view shows who drives on the map's status, as an observer would, and still offers
    # no control.
    expect(frame.get_by_text(f"Control: {holder.label}")).to_be_visible(timeout=SLOW_MS)
    expect(frame.get_by_role("button", name=TAKE)).to_have_count(0)
    expect(page.get_by_role("button", name=TAKE)).to_have_count(1)
    shot(page, "teleop-page-driving-with-view")


def test_the_view_shows_a_takeover_question_without_any_answer(
    page: Page, in_process_factory: Any
) -> None:
    console = make_console(
        mode=Mode.SEMI_AUTO, script=[Prompt(4, PromptKind.TAKEOVER, "stuck: three moves failed")]
    )
    served = in_process_factory(console)
    page.goto(served.view() + f"?token={OPERATOR}")  # the link sets the cookie, then /view
    expect(page.get_by_text("The robot is stuck: take control?")).to_be_visible(timeout=SLOW_MS)
    assert page.url.startswith(served.view()) and "token=" not in page.url
    expect(page.get_by_text("View only")).to_be_visible()
    expect(page.get_by_role("button", name=TAKE)).to_have_count(0)
    expect(page.get_by_role("button", name="Let the robot retry")).to_have_count(0)
    assert console.runtime.open_prompt is not None and console.runtime.control.holder is None
    shot(page, "view-only-takeover")


def test_only_the_view_path_opens_a_view_only_tab() -> None:
    for path in ("/view", "/view/", "/view?token=abc", "/view/?x=1"):
        assert is_view_path(path), path
    for path in (None, "/", "/index.html", "/?view=1", "/viewer", "/hri-keepalive", "/x/view"):
        assert not is_view_path(path), path
