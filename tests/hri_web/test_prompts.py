"""Prompts in the viser console: a victim prompt reaches every viewer; Tag, clicked in one
tab, reaches the backend once, tags the victim and closes the prompt in every tab.

The controller is the backend tests' scripted stand-in, so the prompt comes at once and
for certain; the rest (runtime, bus, viser console) is the real thing, served in-process.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from playwright.sync_api import Browser, Page, expect

from server.deliberation.decisions import Mode, Prompt, PromptKind, PromptResponse
from tests.hri_web.conftest import OBSERVER, OPERATOR, shot, wait_for
from tests.hri_web.test_console import button, open_console
from tests.server.console_helpers import make_console


def _crop() -> np.ndarray:
    kelvin = np.full((12, 16), 293.0, dtype=np.float32)
    kelvin[4:9, 5:11] = 309.0  # a warm body-sized blob
    return kelvin


def test_a_victim_prompt_is_tagged_once_and_closes_for_every_viewer(
    page: Page, browser: Browser, in_process_factory: Any
) -> None:
    prompt = Prompt(
        7, PromptKind.VICTIM, "warm region ahead, not sure", cell=(3, 1), p=0.62,
        thermal_crop=_crop(),
    )  # fmt: skip
    console = make_console(mode=Mode.SEMI_AUTO, script=[prompt])
    served = in_process_factory(console)
    observer_context = browser.new_context(viewport={"width": 1440, "height": 900})
    observer = observer_context.new_page()
    try:
        open_console(page, served.console(OPERATOR))
        open_console(observer, served.console(OBSERVER))
        for tab in (page, observer):
            expect(tab.get_by_text("Possible victim: tag or reject?")).to_be_visible()
            expect(tab.get_by_text("p = 0.62")).to_be_visible()
            expect(tab.get_by_text("(3, 1)", exact=False).first).to_be_visible()
            expect(tab.get_by_text("Thermal crop")).to_be_visible()
        expect(button(observer, "Tag victim")).to_be_disabled()
        expect(button(observer, "Reject")).to_be_disabled()
        shot(page, "console-victim-prompt")
        shot(observer, "console-victim-prompt-observer")

        button(observer, "Tag victim").click(force=True)  # disabled: nothing is sent
        button(page, "Tag victim").click()
        wait_for("the answer to reach the controller", lambda: console.controller.answers)
        assert console.controller.answers == [(7, PromptResponse.TAG)]
        assert [t.cell for t in console.controller.tagged] == [(3, 1)]
        for tab in (page, observer):
            expect(tab.get_by_text("Possible victim: tag or reject?")).to_have_count(0)
            expect(tab.get_by_text("Victims found: 1")).to_be_visible()
        assert console.runtime.counts["answers"] == 1
        assert console.runtime.open_prompt is None
        shot(page, "console-victim-tagged")
    finally:
        observer_context.close()
