"""The teleop page's trial box: WAITING FOR START with a Start button, the trial's clock
while it runs, End, and the summary after it (the runtime and the page are real; the
controller is the backend tests' scripted stand-in, turning on the spot once let)."""

from __future__ import annotations

from typing import Any

from playwright.sync_api import Page, expect

from server.deliberation.decisions import Mode
from server.runtime import RuntimeConfig
from tests.hri_web.conftest import OPERATOR, shot, wait_for
from tests.hri_web.test_teleop import without_console
from tests.server.console_helpers import make_console
from tests.server.trial_helpers import spinning


def test_the_teleop_page_starts_and_ends_the_trial_and_shows_its_summary(
    page: Page, in_process_factory: Any
) -> None:
    console = make_console(
        mode=Mode.SEMI_AUTO,
        script=spinning(),
        autostart=False,
        move_seconds=0.1,
        config=RuntimeConfig(idle_s=0.02),
    )
    served = in_process_factory(console)
    without_console(page, served)
    page.goto(served.page(f"/teleop?token={OPERATOR}"))
    trial = page.locator("#trial")
    expect(trial).to_contain_text("Press Start trial when you are ready.")
    # The state itself is said once, by the page's driving banner.
    expect(page.get_by_text("WAITING FOR START", exact=True)).to_have_count(1)
    expect(trial).to_have_attribute("data-state", "waiting_for_start")
    expect(page.locator("#trial-end")).to_be_hidden()
    assert console.driver.moves == []
    shot(page, "teleop-trial-waiting")

    page.locator("#trial-start").click()
    expect(trial).to_have_attribute("data-state", "running")
    expect(trial).to_contain_text("Trial running · 00:0")
    wait_for("the robot to move", lambda: len(console.driver.moves) >= 2)
    expect(page.locator("#trial-start")).to_be_hidden()

    page.locator("#trial-end").click()
    expect(trial).to_have_attribute("data-state", "ended")
    summary = console.runtime.trials.summary
    assert summary is not None
    expect(trial).to_contain_text("Trial ended: ended by the operator")
    expect(trial).to_contain_text(f"Collisions 0 · handovers 0 · moves {summary.moves}")
    expect(trial).to_contain_text("Victims found 0 of 0 · false tags 0")
    expect(page.locator("#trial-end")).to_be_hidden()
    assert len(console.driver.moves) == summary.moves
    shot(page, "teleop-trial-ended")
