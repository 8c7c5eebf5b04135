"""The rest of the console's controls in a real browser: the direction and take-over prompts,
the mode switch and the exploration weights (refused to an observer), and the gamepad's A
and B on the teleop page answering victim prompts.

The controller is the backend tests' scripted stand-in, so each prompt comes at once and for
certain; the runtime, the bus, the viser console and the teleop page are the real thing,
served in-process.
"""

from __future__ import annotations

from typing import Any

from playwright.sync_api import Browser, Locator, Page, expect

from server.deliberation.decisions import Mode, Prompt, PromptKind, PromptResponse
from server.deliberation.exploration import ExplorationWeights
from tests.hri_web.conftest import OBSERVER, OPERATOR, console_time_passes, shot, wait_for
from tests.hri_web.test_console import button, open_console, press
from tests.hri_web.test_teleop import FAKE_PAD
from tests.server.console_helpers import make_console

A, B = 0, 1


def row(page: Page, label: str) -> Locator:
    """The row of the GUI input labelled ``label``."""
    return page.get_by_text(label, exact=True).locator(
        "xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]"
    )


def test_a_direction_prompt_then_a_takeover_prompt(page: Page, in_process_factory: Any) -> None:
    console = make_console(
        mode=Mode.SEMI_AUTO,
        script=[
            Prompt(3, PromptKind.DIRECTION, "two regions are worth the same"),
            Prompt(4, PromptKind.TAKEOVER, "stuck: three moves failed"),
        ],
    )
    served = in_process_factory(console)
    open_console(page, served.console(OPERATOR))

    expect(page.get_by_text("Which way should the robot search?")).to_be_visible()
    for heading in "NESW":
        expect(button(page, heading)).to_be_enabled()
    shot(page, "console-direction-prompt")
    button(page, "E").click()
    wait_for("the direction to reach the controller", lambda: console.controller.answers)
    assert console.controller.answers == [(3, PromptResponse.E)]

    expect(page.get_by_text("The robot is stuck: take control?")).to_be_visible()
    expect(page.get_by_text("Which way should the robot search?")).to_have_count(0)
    shot(page, "console-takeover-prompt")
    # The prompt's answer, not the Control panel's Take control (driving control alone).
    button(page, "Take control (you drive)").click()
    wait_for("the take-over", lambda: len(console.controller.answers) == 2)
    assert console.controller.answers[1] == (4, PromptResponse.TAKE_CONTROL)
    holder = console.runtime.control.holder
    assert holder is not None and holder.label == "Operator"
    assert console.runtime.operator_may_drive
    expect(button(page, "Release control")).to_be_visible()

    press(page, "w")  # the operator drives until they hand back
    wait_for("the operator's step", lambda: console.controller.operator_moves)
    assert console.runtime.operator_may_drive
    button(page, "Hand back to robot").click()
    wait_for("control back to the robot", lambda: not console.runtime.operator_may_drive)
    assert console.runtime.counts["answers"] == 2
    shot(page, "console-after-takeover")


def test_the_mode_and_the_weights_change_for_the_operator_and_not_for_an_observer(
    page: Page, browser: Browser, in_process_factory: Any
) -> None:
    console = make_console(mode=Mode.TELEOP)
    served = in_process_factory(console)
    observer_context = browser.new_context(viewport={"width": 1440, "height": 900})
    observer = observer_context.new_page()
    try:
        open_console(observer, served.console(OBSERVER))
        expect(row(observer, "Mode").locator("input[role=combobox]")).to_be_disabled()
        for label in ("w_l (terrain)", "w_p (neighbours)", "w_q (travel)"):
            expect(row(observer, label).locator("[role=slider]")).to_have_attribute(
                "aria-disabled", "true"
            )
        shot(observer, "console-controls-observer")

        open_console(page, served.console(OPERATOR))
        button(page, "Take control").click()
        wait_for("the tab to hold control", lambda: console.runtime.control.holder is not None)

        row(page, "Mode").locator("input[role=combobox]").click()
        page.get_by_role("option", name="autonomous", exact=True).click()
        wait_for("autonomous mode", lambda: console.runtime.mode is Mode.AUTONOMOUS)
        # Every viewer follows the switch.
        expect(row(observer, "Mode").locator("input[role=combobox]")).to_have_value("autonomous")

        travel = row(page, "w_q (travel)").locator("input.mantine-NumberInput-input")
        travel.fill("20")
        travel.press("Enter")
        wait_for("the travel weight", lambda: console.runtime.weights.w_q == 20.0)
        assert console.runtime.weights == ExplorationWeights(1.0, 1.0, 20.0)
        assert console.controller.weights == ExplorationWeights(1.0, 1.0, 20.0)
        expect(row(observer, "w_q (travel)").locator("[role=slider]")).to_have_attribute(
            "aria-valuenow", "20"
        )
        shot(page, "console-controls-operator")

        # The observer's inputs are disabled in the page; forced, nothing reaches the robot.
        observer_travel = row(observer, "w_q (travel)").locator("input.mantine-NumberInput-input")
        observer_travel.fill("3", force=True)
        observer_travel.press("Enter")
        console_time_passes(observer)
        assert console.runtime.weights.w_q == 20.0
        assert console.runtime.mode is Mode.AUTONOMOUS
    finally:
        observer_context.close()


def test_the_gamepads_a_tags_and_b_rejects_on_the_teleop_page(
    page: Page, in_process_factory: Any
) -> None:
    crop = None
    console = make_console(
        mode=Mode.SEMI_AUTO,
        script=[
            Prompt(5, PromptKind.VICTIM, "warm, not sure", cell=(3, 1), p=0.55, thermal_crop=crop),
            Prompt(6, PromptKind.VICTIM, "warm, smaller", cell=(5, 3), p=0.41, thermal_crop=crop),
        ],
    )
    served = in_process_factory(console)
    page.add_init_script(FAKE_PAD)
    page.goto(served.page(f"/teleop?token={OPERATOR}"))
    expect(page.locator("#prompt")).to_contain_text("Prompt 5: a possible victim", timeout=15_000)
    expect(page.locator("#pad")).to_contain_text("hold a bumper", timeout=5_000)
    shot(page, "teleop-victim-prompt")

    page.evaluate(f"window.__press({A}, true)")
    wait_for("A to tag", lambda: console.controller.answers)
    assert console.controller.answers == [(5, PromptResponse.TAG)]
    assert [t.cell for t in console.controller.tagged] == [(3, 1)]
    page.evaluate(f"window.__press({A}, false)")

    expect(page.locator("#prompt")).to_contain_text("Prompt 6: a possible victim")
    page.evaluate(f"window.__press({B}, true)")
    wait_for("B to reject", lambda: len(console.controller.answers) == 2)
    assert console.controller.answers[1] == (6, PromptResponse.REJECT)
    assert [t.cell for t in console.controller.tagged] == [(3, 1)]
    page.evaluate(f"window.__press({B}, false)")
    expect(page.locator("#prompt")).not_to_contain_text("Prompt 6")
    assert console.runtime.counts["answers"] == 2
    shot(page, "teleop-after-a-and-b")
