"""The "blocked ahead" indicator in a real browser: before a forward move would run into a
wall it says so (and the map marks the cell), a press of forward is held for a second
press (``--into-obstacle confirm``, the default) and never reaches the robot, and the
indicator clears when the robot faces a cell it can drive into.

``hri-console serve`` on scene A (teleop, start 0: cell (0, 18) facing south, a wall in
the cell ahead and the map's edge to the west; climbable rubble to the north).
"""

from __future__ import annotations

import pytest
from playwright.sync_api import Page, expect

from tests.hri_web.conftest import OPERATOR, Served, shot, wait_for
from tests.hri_web.test_console import button, open_console, pose, press

pytestmark = pytest.mark.timeout(300)  # software WebGL on a busy machine
SLOW_MS = 60_000
"""Software WebGL on a busy 2-core machine can hold a tab for tens of seconds."""


def test_blocked_ahead_is_shown_before_a_wall_and_forward_is_held(
    page: Page, served: Served
) -> None:
    page.set_default_timeout(SLOW_MS)
    open_console(page, served.console(OPERATOR))
    indicator = page.locator("#ahead-indicator")
    start = pose(served)
    assert start == (0, 18, "S")
    expect(indicator).to_have_attribute("data-level", "blocked", timeout=SLOW_MS)
    expect(indicator).to_contain_text("BLOCKED AHEAD: the cell ahead is rubble or a wall")
    shot(page, "blocked-ahead")

    button(page, "Take control").click()
    wait_for("the tab to hold control", lambda: served.status()["holder"] is not None, 30)
    press(page, "w")
    expect(page.get_by_text("Blocked ahead", exact=True)).to_be_visible(timeout=SLOW_MS)
    expect(page.get_by_text("Press forward again within 3 s", exact=False)).to_be_visible()
    status = served.status()
    assert status["counts"]["collisions"] == 0 and status["counts"]["moves"] == 0
    assert pose(served) == start
    shot(page, "blocked-ahead-held")

    press(page, "ArrowRight")  # west: the map's edge
    wait_for("the turn west", lambda: pose(served)[2] == "W", 30)
    expect(indicator).to_contain_text("edge of the map", timeout=SLOW_MS)
    press(page, "ArrowRight")  # north: climbable rubble, a cell it can drive into
    wait_for("the turn north", lambda: pose(served)[2] == "N", 30)
    expect(indicator).to_have_attribute("data-level", "clear", timeout=SLOW_MS)
    expect(indicator).to_have_text("Ahead: clear")
    assert served.status()["counts"]["collisions"] == 0
    button(page, "Release control").click()
