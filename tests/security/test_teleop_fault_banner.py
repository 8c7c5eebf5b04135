"""Point 2 in the teleop page, in Chromium: a FAULT the emulated robot raises on a real
pseudo-terminal shows as a banner with its code and the robot's text (as text: the markup in
it stays inert), refuses the page's moves, and goes when the operator acknowledges it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from playwright.sync_api import Page, expect

from robot_bridge.serial import messages as m
from server.deliberation.decisions import Mode
from tests.hri_web.conftest import Served, shot, wait_for
from tests.hri_web.test_teleop import without_console
from tests.security.robot_link_helpers import moves_of, serial_console
from tests.server.console_helpers import OPERATOR

HOSTILE = "<img src=x onerror=window.__pwned=1> left motor over-current"


def test_the_teleop_page_shows_a_robot_fault_refuses_moves_and_clears_on_acknowledge(
    page: Page, in_process_factory: Any, tmp_path: Path
) -> None:
    console, robot = serial_console(tmp_path / "robot", mode=Mode.TELEOP)
    served: Served = in_process_factory(console)
    without_console(page, served)
    page.goto(served.page(f"/teleop?token={OPERATOR}"))
    expect(page.locator("#status")).to_contain_text("Mode teleop", timeout=15_000)
    expect(page.locator("#alert")).to_be_hidden()
    page.locator("#take").click()
    expect(page.locator("#status")).to_contain_text("— you", timeout=5_000)

    robot.inject_fault(m.FaultCode.MOTOR, HOSTILE)
    alert = page.locator("#alert")
    expect(alert).to_be_visible(timeout=5_000)
    expect(alert).to_contain_text(f"ROBOT FAULT MOTOR: {HOSTILE}")
    expect(alert).to_contain_text("Every move is refused")
    assert page.evaluate("window.__pwned") is None
    assert page.locator("#alert img").count() == 0
    shot(page, "teleop-fault-banner")

    held = moves_of(robot)
    page.keyboard.press("w")
    wait_for("the refusal", lambda: page.evaluate("window.teleop.errors.length") >= 1)
    codes = page.evaluate("window.teleop.errors.map((e) => e.code)")
    assert "robot_fault" in codes, codes
    assert moves_of(robot) == held

    page.locator("#ack-fault").click()
    expect(alert).to_be_hidden(timeout=5_000)
    wait_for("the fault acknowledged", lambda: not console.runtime.faults.active)
    page.keyboard.press("d")
    wait_for("a move after the ack", lambda: moves_of(robot) > held)
