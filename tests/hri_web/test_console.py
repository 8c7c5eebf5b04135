"""The viser console in a real browser against ``hri-console serve`` (the simulator): tokens,
panels, take control and drive with the keys, E-STOP, an observer, a tab that goes away."""

from __future__ import annotations

import time

from playwright.sync_api import Locator, Page, expect

from tests.hri_web.conftest import (
    OBSERVER,
    OPERATOR,
    Served,
    console_time_passes,
    shot,
    wait_for,
)

LOAD_MS = 30_000


def button(page: Page, name: str) -> Locator:
    return page.get_by_role("button", name=name, exact=True)


def open_console(page: Page, url: str) -> None:
    page.goto(url)
    expect(button(page, "E-STOP")).to_be_visible(timeout=LOAD_MS)
    # The tab is a runtime client once its panels are up; the first frames follow.
    expect(page.get_by_text("Hottest in view:")).to_contain_text("°C", timeout=LOAD_MS)


def pose(served: Served) -> tuple[int, int, str]:
    p = served.status()["pose"]
    return (p["x"], p["y"], p["heading"])


def press(page: Page, key: str) -> None:
    page.mouse.click(700, 450)  # focus the 3-D view (hotkeys ignore text fields)
    page.keyboard.press(key)


def test_a_browser_without_a_token_sees_only_the_token_prompt(page: Page, served: Served) -> None:
    page.goto(served.console(None))
    expect(page.get_by_text("Token needed")).to_be_visible(timeout=LOAD_MS)
    expect(page.get_by_role("textbox").first).to_be_visible()
    shot(page, "console-token-prompt")

    page.get_by_role("textbox").first.fill("not-a-token")
    button(page, "Enter").click()
    expect(page.get_by_text("Wrong token")).to_be_visible()
    # The console has answered the tab twice now (the prompt, then the wrong token), and
    # shows it nothing more.
    for hidden in ("E-STOP", "Take control"):
        expect(button(page, hidden)).to_have_count(0)
    for text in ("Front camera", "IR proximity", "Map legend", "Status"):
        expect(page.get_by_text(text, exact=True)).to_have_count(0)
    assert served.status()["clients"] == 0  # not a client of the runtime either

    page.get_by_role("textbox").first.fill(OBSERVER)
    button(page, "Enter").click()
    expect(button(page, "E-STOP")).to_be_visible(timeout=LOAD_MS)
    expect(page.get_by_text("Token needed")).to_have_count(0)
    wait_for("the tab to join the runtime", lambda: served.status()["clients"] == 1)


def test_the_console_loads_with_every_panel(page: Page, served: Served) -> None:
    open_console(page, served.console(OPERATOR))
    for text in (
        "Front camera",
        "Rear camera",
        "Thermal (°C)",
        "IR proximity",
        "Status",
        "Session",
        "Control",
        "Map legend",
    ):
        expect(page.get_by_text(text, exact=True).first).to_be_visible()
    expect(page.get_by_text("Depth D_xy", exact=False)).to_be_visible()
    for element in ("#thermal-scale", "#ir-proximity", "#map-legend"):
        expect(page.locator(element)).to_be_visible()
    expect(page.locator("#ir-proximity .ir-beam")).to_have_count(5)
    expect(page.locator("#thermal-scale")).to_contain_text("°C")
    expect(page.get_by_text("Mode: teleop")).to_be_visible()
    expect(page.get_by_text("Bridge: sim · link connected")).to_be_visible()
    expect(page.get_by_text("Coverage:")).to_be_visible()
    for name in ("E-STOP", "Take control", "Reset e-stop", "■ Stop (Space)"):
        expect(button(page, name)).to_be_enabled()
    expect(button(page, "▲ Fwd")).to_be_disabled()  # on only while this tab drives
    for slider in ("w_l (terrain)", "w_p (neighbours)", "w_q (travel)"):
        expect(page.get_by_text(slider)).to_be_visible()
    assert page.locator("canvas").count() >= 1
    time.sleep(1.0)  # let the 3-D view draw
    shot(page, "console-loaded")


def test_take_control_then_keys_move_the_robot_and_estop_stops_it(
    page: Page, served: Served
) -> None:
    open_console(page, served.console(OPERATOR))
    start = pose(served)
    button(page, "Take control").click()
    # Software WebGL can hold the tab's main thread for seconds on a busy 2-core machine:
    # wait as long as for the page itself (the server's answer is checked just below).
    expect(button(page, "Release control")).to_be_visible(timeout=LOAD_MS)
    expect(page.get_by_text("— you")).to_be_visible(timeout=LOAD_MS)
    assert served.status()["holder"] == "Operator"

    press(page, "d")  # turn right
    wait_for("the robot to turn", lambda: pose(served)[2] != start[2])
    moved = None
    for _ in range(4):  # forward; where a wall is in the way, turn and try again
        before = pose(served)
        press(page, "w")
        try:
            moved = wait_for("a step", lambda b=before: (p := pose(served))[:2] != b[:2] and p, 2)
            break
        except AssertionError:
            press(page, "ArrowRight")
            wait_for("a turn", lambda b=before: pose(served)[2] != b[2])
    assert moved is not None, "the robot never moved forward"
    press(page, "ArrowUp")
    time.sleep(0.5)
    shot(page, "console-driving")
    assert served.status()["counts"]["operator_moves"] >= 2

    button(page, "E-STOP").click()
    wait_for("the e-stop to latch", lambda: served.status()["estop"])
    expect(page.get_by_text("LATCHED", exact=True).first).to_be_visible()
    stopped = pose(served)
    for key in ("w", "w", "a"):
        press(page, key)
    # Every key is answered (refused) before the robot is looked at.
    expect(page.get_by_text("Moving forward refused", exact=True)).to_have_count(2)
    expect(page.get_by_text("Turning left refused", exact=True)).to_be_visible()
    assert pose(served) == stopped, "the robot moved with the e-stop latched"
    shot(page, "console-estop")
    assert moved != start

    button(page, "Reset e-stop").click()
    wait_for("the e-stop to clear", lambda: not served.status()["estop"])
    button(page, "Release control").click()
    wait_for("control to be free", lambda: served.status()["holder"] is None)


def test_an_observer_cannot_drive(page: Page, served: Served) -> None:
    open_console(page, served.console(OBSERVER))
    expect(page.get_by_text("You are an observer", exact=False)).to_be_visible()
    for name in ("Take control", "■ Stop (Space)", "Tag victim ahead (T)"):
        expect(button(page, name)).to_be_disabled()
    expect(button(page, "▲ Fwd")).to_be_disabled()
    expect(button(page, "Reset e-stop")).to_have_count(0)
    expect(button(page, "E-STOP")).to_be_enabled()  # anyone may stop the robot
    before = pose(served)
    moves = served.status()["counts"]["operator_moves"]
    for key in ("w", "ArrowUp", "d"):
        press(page, key)
    button(page, "Take control").click(force=True)
    console_time_passes(page)  # the tab is disabled, nothing is answered: the console goes on
    status = served.status()
    assert status["holder"] is None
    assert pose(served) == before
    assert status["counts"]["operator_moves"] == moves
    shot(page, "console-observer")


def test_a_tab_that_goes_away_while_driving_frees_control(page: Page, served: Served) -> None:
    open_console(page, served.console(OPERATOR))
    button(page, "Take control").click()
    wait_for("the tab to hold control", lambda: served.status()["holder"] is not None)
    stops = served.status()["counts"]["deadman_stops"]
    press(page, "w")
    wait_for("the step to be taken", lambda: served.status()["counts"]["operator_moves"] > 0)
    page.close()
    status = wait_for(
        "control to be dropped", lambda: (s := served.status())["holder"] is None and s
    )
    assert status["clients"] == 0
    # The step had finished: the deadman stood down, there was nothing to stop (a tab that
    # goes away mid-step: tests/server/test_deadman.py).
    assert status["counts"]["deadman_stops"] == stops
