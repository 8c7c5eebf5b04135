"""The robot's questions cannot be missed: a box over the 3-D map with a banner (the question,
its age ticking, how many more wait, WAITING FOR OPERATOR while the robot stands), flashing
and told again once unanswered past the escalation time (1 s here), a tone if the operator
turned the sound on; and the controls never move when a question opens or closes.

The controller is the backend tests' scripted stand-in (the questions come at once and for
certain); runtime, bus and viser console are the real thing, served in-process.
"""

from __future__ import annotations

import re
from typing import Any

from playwright.sync_api import Page, expect

from server.deliberation.decisions import Mode, Prompt, PromptKind
from server.runtime import RuntimeConfig
from tests.hri_web.conftest import OPERATOR, shot, wait_for
from tests.hri_web.test_console import button, open_console
from tests.server.console_helpers import make_console


def _box(page: Page, name: str) -> tuple[float, float]:
    found = page.get_by_text(name, exact=True).first.bounding_box()
    assert found is not None, name
    return (round(found["x"]), round(found["y"]))


def test_a_question_escalates_shows_its_age_and_queue_and_never_moves_the_controls(
    page: Page, in_process_factory: Any
) -> None:
    victim = Prompt(1, PromptKind.VICTIM, "warm region ahead", cell=(3, 1), p=0.55, parked=True)
    console = make_console(
        mode=Mode.SEMI_AUTO, script=[victim], config=RuntimeConfig(prompt_escalate_s=1.0)
    )
    served = in_process_factory(console)
    page.set_viewport_size({"width": 1280, "height": 760})
    open_console(page, served.console(OPERATOR))
    banner = page.locator(".hri-prompt-banner")
    expect(banner).to_contain_text("QUESTION 1: possible victim", timeout=30_000)
    expect(banner).to_contain_text("goes on exploring")  # parked: the robot does not wait
    # The age ticks on the runtime's clock.
    ages = set()

    def two_ages() -> bool:
        found = re.search(r"open (\d+:\d\d)", banner.inner_text())
        if found:
            ages.add(found[1])
        return len(ages) >= 2

    wait_for("the question's age to tick", two_ages, timeout=30)
    # Unanswered past 1 s: it flashes and the operator is told again.
    expect(banner).to_have_attribute("data-escalated", "1", timeout=30_000)
    colours: set[str] = set()

    def flashes() -> bool:
        colours.add(banner.evaluate("e => e.style.background"))
        return len(colours) >= 2

    wait_for("the escalated banner to flash", flashes, timeout=30, every=0.05)
    expect(page.get_by_text("Question 1 still waiting").first).to_be_visible(timeout=30_000)
    # The sound, off by default, on: the next escalation sounds.
    sound = page.get_by_role("checkbox", name="Sound for new questions")
    expect(sound).not_to_be_checked()
    sound.check()
    wait_for(
        "a tone at the next escalation",
        lambda: page.evaluate("window.hriPromptBeeps || 0") > 0,
        timeout=30,
    )
    # A second question that the robot waits for: the queue, and WAITING FOR OPERATOR.
    takeover = Prompt(2, PromptKind.TAKEOVER, "stuck: the last 2 moves did not succeed")
    runtime = console.runtime
    assert runtime.loop is not None
    runtime.loop.call_soon_threadsafe(console.controller.desk.open, takeover)
    runtime.loop.call_soon_threadsafe(runtime.wake)
    expect(banner).to_have_attribute("data-queue", "2", timeout=30_000)
    expect(banner).to_contain_text("1 more waiting")
    expect(banner).to_contain_text("WAITING FOR OPERATOR: the robot has stood still")
    expect(page.get_by_text("2 questions waiting")).to_be_visible()
    shot(page, "console-prompt-escalated-queue")

    # The controls stay put as the questions close, with the cursor over a slider.
    controls = ["w_p (neighbours)", "Mode", "Take control"]
    page.get_by_text("w_p (neighbours)", exact=True).hover()  # scrolls the panel to it
    before = {name: _box(page, name) for name in controls}
    button(page, "Tag victim").click()
    expect(banner).to_contain_text("QUESTION 2: the robot is stuck", timeout=30_000)
    assert {name: _box(page, name) for name in controls if name != "Take control"} == {
        name: before[name] for name in controls if name != "Take control"
    }
    button(page, "Let the robot retry").click()
    expect(banner).to_have_count(0, timeout=30_000)
    expect(page.get_by_text("No question waiting.")).to_be_visible()
    after = {name: _box(page, name) for name in ("w_p (neighbours)", "Mode")}
    assert after == {name: before[name] for name in ("w_p (neighbours)", "Mode")}
    assert [a[0] for a in console.controller.answers] == [1, 2]
    shot(page, "console-prompt-closed-controls-in-place")
