"""The robot waits for Start in the viser console: the banner says so (one banner, the
driving state's, not a second one of the trial panel's) and the robot stays
still however long the loop turns; Start (clicked in the operator's tab) sets it going and
the trial clock running; End stops it and shows the summary, in every tab. Observers see
the banner and the summary, never the buttons.

The controller is the backend tests' scripted stand-in (it would turn on the spot for ever
if let); the runtime, the bus and the viser console are the real thing, served in-process.
"""

from __future__ import annotations

import re
from typing import Any

from playwright.sync_api import Browser, Page, expect

from server.deliberation.decisions import Mode
from server.runtime import Runtime, RuntimeConfig
from server.trial import TrialEndReason
from tests.hri_web.conftest import OBSERVER, OPERATOR, console_time_passes, shot, wait_for
from tests.hri_web.test_console import button, open_console
from tests.server.console_helpers import make_console
from tests.server.trial_helpers import spinning

WAITING = '[data-driving="waiting_for_start"]'
"""The driving banner while the trial waits (the only element saying WAITING FOR START)."""
WHO_ENDED = re.compile(r"ended by the operator: Operator\b")  # the client's human name


def loop_turns(runtime: Runtime, turns: int) -> None:
    """Wait until the runtime's loop has turned ``turns`` more times."""
    until = runtime.deliberation.turns + turns
    wait_for(f"{turns} turns of the loop", lambda: runtime.deliberation.turns >= until)


def test_the_console_waits_for_start_then_runs_and_ends_the_trial_with_its_summary(
    page: Page, browser: Browser, in_process_factory: Any
) -> None:
    console = make_console(
        mode=Mode.SEMI_AUTO,
        script=spinning(),
        autostart=False,
        move_seconds=0.1,
        config=RuntimeConfig(idle_s=0.02),
    )
    runtime = console.runtime
    served = in_process_factory(console)
    observer_context = browser.new_context(viewport={"width": 1440, "height": 900})
    observer = observer_context.new_page()
    try:
        open_console(page, served.console(OPERATOR))
        open_console(observer, served.console(OBSERVER))
        for tab in (page, observer):
            expect(tab.locator(WAITING)).to_be_visible()
            expect(tab.locator(WAITING)).to_contain_text("presses Start trial")
            # One banner: no second one (the trial panel had its own) says it again.
            banners = tab.locator("[role=status]", has_text="WAITING FOR START")
            assert banners.count() == 1, banners.all_inner_texts()
            expect(tab.get_by_text("Trial: WAITING FOR START")).to_be_visible()
            expect(tab.get_by_text("Trial time: 00:00")).to_be_visible()
        expect(button(page, "Start trial")).to_be_visible()
        expect(button(observer, "Start trial")).to_be_hidden()
        # Where it cannot be missed: at the top of the panel, above the controls.
        banner, start = page.locator(WAITING), button(page, "Start trial")
        estop = button(page, "E-STOP").bounding_box()
        assert estop is not None
        for above in (banner, start):
            box = above.bounding_box()
            assert box is not None and 0 <= box["y"] < estop["y"], (box, estop)
        loop_turns(runtime, 40)
        assert console.driver.moves == [], "the robot moved before Start"
        shot(page, "console-trial-waiting")

        button(page, "Start trial").click()
        wait_for("the robot to move", lambda: len(console.driver.moves) >= 3)
        for tab in (page, observer):
            expect(tab.locator(WAITING)).to_be_hidden()
            expect(tab.get_by_text("Trial: running")).to_be_visible()
        console_time_passes(page)  # the trial clock runs
        expect(button(page, "End trial")).to_be_visible()
        expect(button(observer, "End trial")).to_be_hidden()
        shot(page, "console-trial-running")

        button(page, "End trial").click()
        wait_for("the trial to end", lambda: runtime.trials.ended)
        assert runtime.trials.end_reason is TrialEndReason.OPERATOR
        summary = runtime.trials.summary
        assert summary is not None
        moves = len(console.driver.moves)
        for tab in (page, observer):
            expect(tab.get_by_role("heading", name="Trial ended")).to_be_visible()
            expect(tab.get_by_text(WHO_ENDED)).to_be_visible()
            expect(tab.get_by_text(f"Moves: {summary.moves} (the operator's: 0)")).to_be_visible()
            expect(tab.get_by_text("Collisions: 0 · handovers: 0")).to_be_visible()
            expect(tab.get_by_text("Trial: ended")).to_be_visible()
        expect(button(page, "End trial")).to_be_hidden()
        expect(button(page, "New trial (reset the scene)")).to_be_visible()
        loop_turns(runtime, 40)
        assert len(console.driver.moves) == moves == summary.moves, "a move after End"
        shot(page, "console-trial-summary")
        shot(observer, "console-trial-summary-observer")
    finally:
        observer_context.close()
