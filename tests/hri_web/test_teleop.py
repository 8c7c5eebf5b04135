"""The landing page and the teleop page against ``hri-console serve``: keyboard driving, and
a gamepad simulated through the Gamepad API in the page (held bumper = deadman)."""

from __future__ import annotations

from playwright.sync_api import Page, expect

from tests.hri_web.conftest import (
    OBSERVER,
    OPERATOR,
    Served,
    shot,
    teleop_page_hears_time_pass,
    wait_for,
)

# A pad the test holds in the page: navigator.getGamepads() returns it while connected.
FAKE_PAD = """
window.__pad = { id: "Simulated Xbox pad (STANDARD GAMEPAD)", index: 0, connected: true,
  mapping: "standard", timestamp: 0, axes: [0, 0, 0, 0],
  buttons: Array.from({ length: 17 }, () => ({ pressed: false, touched: false, value: 0 })) };
navigator.getGamepads = () => [window.__pad.connected ? window.__pad : null, null, null, null];
window.__press = (index, down) => {
  window.__pad.buttons[index] = { pressed: down, touched: down, value: down ? 1 : 0 };
  window.__pad.timestamp += 1;
};
"""
LB, RB, A, START, UP = 4, 5, 0, 9, 12


def pose(served: Served) -> tuple[int, int, str]:
    p = served.status()["pose"]
    return (p["x"], p["y"], p["heading"])


def without_console(page: Page, served: Served) -> None:
    """Serve a blank page for the 3-D console the teleop page frames.

    Chromium puts a same-site frame on the page's own main thread, and here (no GPU) the
    console's software WebGL holds that thread for seconds: the page's timers, its pings and
    its held-key steps, wait on the renderer, and the test measures the machine. The driving
    tests are about the keyboard and the pad; the console has its own browser tests."""
    page.route(
        f"http://127.0.0.1:{served.viser_port}/**",
        lambda route: route.fulfill(body="<p>console</p>", content_type="text/html"),
    )


def take_control(page: Page, served: Served) -> None:
    without_console(page, served)
    page.goto(served.page(f"/teleop?token={OPERATOR}"))
    expect(page.locator("#status")).to_contain_text("Mode teleop", timeout=15_000)
    for _ in range(3):
        page.locator("#take").click()
        try:
            expect(page.locator("#status")).to_contain_text("— you", timeout=3_000)
            break
        except AssertionError:
            continue
    expect(page.locator("#status")).to_contain_text("— you", timeout=1_000)
    expect(page.locator("#console")).to_have_attribute("src", served.view())


def test_the_landing_page_links_everything_and_says_what_the_token_allows(
    page: Page, served: Served
) -> None:
    page.goto(served.page("/"))
    expect(page.locator("#role")).to_contain_text("A token was not presented")
    page.get_by_label("token").fill(OBSERVER)
    page.get_by_role("button", name="Enter").click()
    expect(page.locator("#role")).to_contain_text("observer")
    expect(page.locator("#role")).to_contain_text("drive nothing")
    # The token left the address bar for an HttpOnly cookie; the links need it no more (the
    # console's port is on the same host, so the cookie lets it in too).
    expect(page.locator("#console-link")).to_have_attribute("href", served.console(None))
    assert "token=" not in page.url
    expect(page.locator("#teleop-link")).to_have_attribute("href", "/teleop")
    expect(page.locator("#docs-link")).to_have_attribute("href", "/docs")
    shot(page, "landing-observer")


def test_the_teleop_page_drives_with_the_keyboard(page: Page, served: Served) -> None:
    take_control(page, served)
    start = pose(served)
    page.keyboard.press("d")
    wait_for("a turn", lambda: pose(served)[2] != start[2])
    moves = served.status()["counts"]["operator_moves"]
    page.keyboard.down("w")  # held: one step after another
    wait_for(
        "steps while the key is held",
        lambda: served.status()["counts"]["operator_moves"] >= moves + 2,
    )
    page.keyboard.up("w")
    teleop_page_hears_time_pass(page, 0.6)  # the step under way ends
    held = served.status()["counts"]["operator_moves"]
    sent = page.evaluate("window.teleop.sent.teleop")
    teleop_page_hears_time_pass(page, 0.8)  # the page's clock turns on: no step follows
    assert page.evaluate("window.teleop.sent.teleop") == sent, "it kept driving"
    assert served.status()["counts"]["operator_moves"] <= held + 1, "it kept driving"
    page.keyboard.press(" ")
    wait_for("the stop", lambda: page.evaluate("window.teleop.sent.stop") >= 1)
    shot(page, "teleop-keyboard")
    page.locator("#release").click()
    wait_for("control to be free", lambda: served.status()["holder"] is None)


def test_the_teleop_page_drives_with_a_gamepad_and_stops_when_the_deadman_is_let_go(
    page: Page, served: Served
) -> None:
    page.add_init_script(FAKE_PAD)
    take_control(page, served)
    expect(page.locator("#pad")).to_contain_text("hold a bumper", timeout=5_000)
    moves = served.status()["counts"]["operator_moves"]
    sent = page.evaluate("window.teleop.sent.teleop")
    page.evaluate(f"window.__press({UP}, true)")  # d-pad without the deadman: nothing
    teleop_page_hears_time_pass(page, 0.8)  # the page polls the pad all the while
    assert page.evaluate("window.teleop.sent.teleop") == sent
    assert served.status()["counts"]["operator_moves"] == moves

    page.evaluate(f"window.__press({RB}, true)")
    expect(page.locator("#pad")).to_contain_text("deadman held · forward")
    page.evaluate("window.__pad.buttons[12] = {pressed: false, touched: false, value: 0}")
    page.evaluate("window.__pad.axes[0] = 1")  # the stick, right: turn right
    wait_for("the pad to drive", lambda: served.status()["counts"]["operator_moves"] > moves)
    shot(page, "teleop-gamepad")
    stops = page.evaluate("window.teleop.sent.stop")
    page.evaluate(f"window.__press({RB}, false)")  # let go of the deadman
    wait_for("an explicit stop", lambda: page.evaluate("window.teleop.sent.stop") == stops + 1)
    teleop_page_hears_time_pass(page, 0.6)  # the stop, and the step it cut short, are done
    after = served.status()["counts"]["operator_moves"]
    sent = page.evaluate("window.teleop.sent.teleop")
    teleop_page_hears_time_pass(page, 0.8)
    assert page.evaluate("window.teleop.sent.teleop") == sent, "it drove without the deadman"
    assert served.status()["counts"]["operator_moves"] == after, "it drove without the deadman"

    page.evaluate(f"window.__press({LB}, true)")  # the other bumper will do
    wait_for("driving again", lambda: served.status()["counts"]["operator_moves"] > after)
    page.evaluate("window.__pad.connected = false")  # the pad goes away while driving
    wait_for("a stop on disconnect", lambda: page.evaluate("window.teleop.sent.stop") >= stops + 2)
    expect(page.locator("#pad")).to_contain_text("disconnected")

    page.evaluate("window.__pad.connected = true; window.__pad.axes[0] = 0")
    page.evaluate(f"window.__press({LB}, false); window.__press({START}, true)")
    wait_for("the e-stop from Start", lambda: served.status()["estop"])
    reply = served.rest("POST", "/api/estop/reset")
    assert reply.status_code == 200, reply.text
    page.locator("#release").click()
    wait_for("control to be free", lambda: served.status()["holder"] is None)
