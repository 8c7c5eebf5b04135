"""Who drives, in the browser (Debian's Chromium): a take-over kept until "Hand back to
robot", the driving banner in a second tab, the e-stop's red banner in a tab that did not
press it, and the teleop page switching to teleop and driving from semi_auto. Plus the
banner's words for every state, without a browser."""

from __future__ import annotations

from typing import Any

import pytest
from playwright.sync_api import Browser, Page, expect

from hri_web.panels.driving import banner_html, banner_of
from robot_bridge.types import Action, LinkState
from server.deliberation.decisions import ActionDecision, Mode, Prompt, PromptKind
from server.driving import DrivingState
from server.events import StateSnapshot
from tests.hri_web.conftest import OBSERVER, OPERATOR, shot, wait_for
from tests.hri_web.test_console import button, open_console, press
from tests.hri_web.test_teleop import without_console
from tests.server.console_helpers import make_console

TAKEOVER = Prompt(4, PromptKind.TAKEOVER, "stuck: three moves failed")


pytestmark = pytest.mark.timeout(300)  # two tabs of software WebGL on a shared machine

SLOW_MS = 120_000
"""A second tab on a busy 2-core machine: software WebGL in two tabs takes its time."""


def banner(page: Page) -> Any:
    return page.locator("[data-driving]").first


def open_tab(page: Page, url: str) -> None:
    """``open_console``, as long as a second tab may take to come up."""
    page.goto(url)
    expect(button(page, "E-STOP")).to_be_visible(timeout=SLOW_MS)
    expect(banner(page)).to_be_visible(timeout=SLOW_MS)


def test_a_takeover_is_kept_until_hand_back_and_a_second_tab_sees_who_drives(
    page: Page, browser: Browser, in_process_factory: Any
) -> None:
    console = make_console(
        mode=Mode.SEMI_AUTO, script=[TAKEOVER, ActionDecision(Action.ROTATE_LEFT, "go on")]
    )
    served = in_process_factory(console)
    open_console(page, served.console(OPERATOR))
    watcher = browser.new_context(viewport={"width": 1440, "height": 900}).new_page()
    open_tab(watcher, served.console(OBSERVER))
    expect(banner(watcher)).to_contain_text("ROBOT DRIVING (semi_auto)")

    expect(page.get_by_text("The robot is stuck: take control?")).to_be_visible()
    button(page, "Take control (you drive)").click(timeout=SLOW_MS)  # the prompt's answer
    expect(banner(page)).to_contain_text("YOU ARE DRIVING", timeout=SLOW_MS)
    expect(banner(watcher)).to_contain_text("OPERATOR IS DRIVING")
    expect(watcher.get_by_text("Control: Operator")).to_be_visible()
    for step in (1, 2):  # moves that go through keep the driving with the operator
        press(page, "d")
        wait_for("the operator's step", lambda n=step: len(console.controller.operator_moves) == n)
    expect(banner(page)).to_contain_text("your move went through")
    expect(page.get_by_text("— you drive")).to_be_visible()
    assert console.runtime.operator_may_drive and console.controller.feedbacks == []
    shot(page, "driving-takeover-kept")
    shot(watcher, "driving-second-tab")

    button(page, "Hand back to robot").click(timeout=SLOW_MS)
    wait_for("the robot's own move", lambda: console.controller.feedbacks)
    expect(banner(page)).to_contain_text("ROBOT DRIVING (semi_auto)")
    expect(banner(watcher)).to_contain_text("ROBOT DRIVING (semi_auto)")
    expect(button(page, "Hand back to robot")).to_have_count(0)
    press(page, "d")  # refused, in plain words
    expect(page.get_by_text("the robot drives itself (semi-autonomous mode)")).to_be_visible()
    assert len(console.controller.operator_moves) == 2
    watcher.context.close()


def test_the_estop_shows_a_red_banner_in_a_tab_that_did_not_press_it(
    page: Page, browser: Browser, in_process_factory: Any
) -> None:
    console = make_console(mode=Mode.TELEOP)
    served = in_process_factory(console)
    open_console(page, served.console(OPERATOR))
    other = browser.new_context(viewport={"width": 1440, "height": 900}).new_page()
    open_tab(other, served.console(OPERATOR))
    button(page, "Take control").click(timeout=SLOW_MS)
    expect(banner(page)).to_contain_text("YOU ARE DRIVING", timeout=SLOW_MS)
    expect(button(page, "▲ Fwd")).to_be_enabled()
    expect(banner(other)).to_contain_text("OPERATOR IS DRIVING")
    expect(button(other, "▲ Fwd")).to_be_disabled()  # not this tab's turn

    button(other, "E-STOP").click(timeout=SLOW_MS)
    wait_for("the e-stop to latch", lambda: console.runtime.estop.latched)
    for tab in (page, other):
        expect(banner(tab)).to_contain_text("E-STOPPED by Operator 2")
        expect(banner(tab)).to_have_attribute("data-driving", "estopped")
        expect(button(tab, "▲ Fwd")).to_be_disabled()
        expect(tab.get_by_text("LATCHED").first).to_be_visible()
    # Full width and red, in the tab that did not press it.
    box = banner(page).bounding_box()
    assert box is not None and box["width"] >= 300
    colour = banner(page).evaluate("e => getComputedStyle(e).backgroundColor")
    assert colour == "rgb(198, 40, 40)", colour
    shot(page, "driving-estop-other-tab")
    button(page, "Reset e-stop").click()
    expect(banner(page)).to_contain_text("YOU ARE DRIVING")
    expect(banner(other)).to_contain_text("OPERATOR IS DRIVING")
    other.context.close()


def test_the_teleop_page_switches_to_teleop_and_drives_from_semi_auto(
    page: Page, in_process_factory: Any
) -> None:
    console = make_console(mode=Mode.SEMI_AUTO)
    served = in_process_factory(console)
    without_console(page, served)
    page.goto(served.page("/teleop"))
    page.locator("#token-input").fill(OPERATOR)
    page.locator("#name-input").fill("Ann")
    page.get_by_role("button", name="Connect").click()
    expect(page.locator("#driving")).to_contain_text("ROBOT DRIVING (semi_auto)", timeout=15_000)
    expect(page.locator("#fwd")).to_be_disabled()
    page.keyboard.press("d")  # refused here, with the reason shown
    expect(page.locator("#log")).to_contain_text("your keys are refused")
    assert console.controller.operator_moves == []

    page.locator("#mode").select_option("teleop")
    expect(page.locator("#driving")).to_contain_text("YOU ARE DRIVING")
    expect(page.locator("#status")).to_contain_text("Ann — you")
    assert console.runtime.mode is Mode.TELEOP and console.runtime.control.holder is not None
    assert console.runtime.control.holder.label == "Ann"
    heading = console.runtime.snapshot().pose
    page.locator("#right").click()
    wait_for("the page's step", lambda: console.runtime.snapshot().pose != heading)
    expect(page.locator("#fwd")).to_be_enabled()
    shot(page, "driving-teleop-page")

    page.locator("#estop").click()
    expect(page.locator("#driving")).to_contain_text("E-STOPPED by Ann")
    expect(page.locator("#driving")).to_have_attribute("data-driving", "estopped")
    expect(page.locator("#fwd")).to_be_disabled()
    page.locator("#reset").click()
    expect(page.locator("#driving")).to_contain_text("YOU ARE DRIVING")


def _snapshot(**given: Any) -> StateSnapshot:
    facts: dict[str, Any] = {
        "pose": None, "mode": Mode.SEMI_AUTO, "holder": None, "holder_role": None,
        "estop": False, "driver": "sim", "link": LinkState.CONNECTED, "coverage": None,
        "victims": (), "counts": (), "moving": False, "operator_driving": False,
        "done": False, "pending_prompt": None, "last_command_id": None,
    }  # fmt: skip
    facts.update(given)
    return StateSnapshot(**facts)


def test_the_banner_says_who_drives_for_every_state_and_escapes_names() -> None:
    said = {
        DrivingState.ROBOT: "ROBOT DRIVING (semi_auto)",
        DrivingState.WAITING_FOR_START: "WAITING FOR START",
        DrivingState.TRIAL_ENDED: "TRIAL ENDED",
        DrivingState.NOBODY: "NOBODY IS DRIVING",
    }
    for state, headline in said.items():
        shown = banner_of(_snapshot(driving=state), "Ann")
        assert shown is not None and shown.headline == headline
    you = banner_of(_snapshot(driving=DrivingState.OPERATOR, holder="Ann"), "Ann")
    assert you is not None and you.headline == "YOU ARE DRIVING" and you.colour == "green"
    other = banner_of(_snapshot(driving=DrivingState.OPERATOR, holder="<b>Bo"), "Ann")
    assert other is not None and other.headline == "<B>BO IS DRIVING"
    assert "&lt;B&gt;BO IS DRIVING" in banner_html(other) and "<B>" not in banner_html(other)
    stopped = banner_of(_snapshot(driving=DrivingState.ESTOPPED, estop_by="Observer 2"), "Ann")
    assert stopped is not None and stopped.headline == "E-STOPPED by Observer 2"
    assert stopped.colour == "red"
    for text in (banner_html(banner_of(_snapshot(driving=s), "Ann")) for s in DrivingState):
        assert all(ord(c) < 0x2190 for c in text), text  # no symbol Debian's fonts lack
    assert banner_of(None, "Ann") is None and banner_html(None) == ""
