"""The prompt area of one viser client: the robot's questions (HC requests) and their answers.

The area is a window of its own floating over the 3-D map, always in the same place and of
the same size, so a question that opens or closes never moves the controls beside it (they
used to jump up under the cursor as a prompt's folder above them went away). At its top the
banner (``prompt_banner``): the question, its age ticking, how many more wait, and whether
the robot stands waiting for the answer (WAITING FOR OPERATOR) or goes on; it flashes once
the question is escalated (unanswered past ``--prompt-escalate-s``), and the operators are
told again. Below the controls, a "Questions" folder says how many wait and holds the sound
setting (off by default: a tone when a question opens or is escalated).

A victim prompt shows the thermal crop the robot judged by, ``p`` and the cell, with Tag and
Reject; a direction prompt offers N/E/S/W; a stuck (takeover) prompt offers Take control
(you drive).
The oldest open question is shown; an answer is sent once (the buttons disable at the first
click); it goes away for every viewer when the runtime says it closed, wherever answered.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import viser

from hri_web.panels.prompt_banner import BEEP_JS, QueuedPrompt, banner_html
from hri_web.text import markdown_text
from server.deliberation.decisions import Prompt, PromptKind
from sim.imaging import thermal_image, upscale

__all__ = ["PROMPT_AREA_ORDER", "PromptPanel", "prompt_text"]

PROMPT_AREA_ORDER = 20.0
"""The prompt area's ``order`` (after the driving banner's, for the mobile sheet's order)."""

_TITLES = {
    PromptKind.VICTIM: "Possible victim: tag or reject?",
    PromptKind.DIRECTION: "Which way should the robot search?",
    PromptKind.TAKEOVER: "The robot is stuck: take control?",
}


def prompt_text(prompt: Prompt) -> str:
    """What the prompt asks (markdown; the controller's reason escaped)."""
    lines = [
        f"**{_TITLES[prompt.kind]}**  ",
        f"Prompt {prompt.id}: {markdown_text(prompt.reason)}  ",
    ]
    if prompt.cell is not None:
        lines.append(f"Cell: **({prompt.cell[0]}, {prompt.cell[1]})** (yellow on the map)  ")
    if prompt.p is not None:
        lines.append(f"Victim probability p = **{prompt.p:.2f}**  ")
    return "\n".join(lines)


def _crop_image(kelvin: np.ndarray) -> np.ndarray:
    image = np.asarray(kelvin, dtype=np.float32)
    if image.ndim != 2:
        image = image.reshape(1, -1)
    factor = max(1, 128 // max(image.shape[1], 1))
    return upscale(thermal_image(image), factor)


WINDOW_WIDTH = 420
WINDOW_HEIGHT: dict[PromptKind | None, int] = {
    PromptKind.VICTIM: 420,  # the thermal crop under the answers
    PromptKind.DIRECTION: 360,  # four buttons
    PromptKind.TAKEOVER: 300,  # two buttons
    None: 260,  # no buttons (a view-only tab)
}
"""The question window's height per prompt kind, in CSS pixels (measured on the tour's
screenshots at 1280 × 760: the banner, the text and the buttons with a margin)."""


class PromptPanel:
    """The prompt area of ``gui`` (see the module); ``answer(prompt_id, response)`` sends an
    answer, ``notify(title, body, color)`` tells this tab in passing, ``run_js(source)`` runs
    a script in its page (the sound)."""

    def __init__(
        self,
        gui: viser.GuiApi,
        answer: Callable[[int, str], bool],
        *,
        may_answer: bool,
        notify: Callable[[str, str, str], Any] | None = None,
        run_js: Callable[[str], None] | None = None,
        buttons: bool = True,
    ) -> None:
        self.gui = gui
        self.answer = answer
        self.may_answer = may_answer
        self.buttons = buttons
        """False in a view-only tab: the page around it answers, so no answers here at all
        (not even disabled ones: a second "Take control" is what confused operators)."""
        self.notify = notify or (lambda _t, _b, _c: None)
        self.run_js = run_js
        self.prompt: Prompt | None = None
        self._reminder: Any = None
        """The last escalation's message: a new one replaces it (no pile of them)."""
        self._shown: set[int] = set()
        self._elements: list[Any] = []
        self._buttons: list[viser.GuiButtonHandle] = []
        self.window = gui.add_panel(order=PROMPT_AREA_ORDER, visible=False)
        self._tab = self.window.add_tab("Question from the robot", viser.Icon.MESSAGE_QUESTION)
        with self._tab:
            self.banner = gui.add_html("")
        # Bottom left of the 3-D view: clear of a banner along its top, the same place
        # every time; the operator may drag it elsewhere.
        self.window.float(x=12, y=-12, width=WINDOW_WIDTH, height=WINDOW_HEIGHT[PromptKind.VICTIM])
        with gui.add_folder("Questions from the robot", order=6):
            self.summary = gui.add_markdown("No question waiting.")
            # No hint: a tooltip left over a control is what hid the sliders before.
            self.sound = gui.add_checkbox("Sound for new questions", initial_value=False)

    # -- rendering (the render thread) -----------------------------------------------------------
    def render(
        self,
        queue: tuple[QueuedPrompt, ...],
        now: float,
        *,
        first: bool,
        escalated: list[tuple[int, int]] | None = None,
    ) -> None:
        """Show the oldest of ``queue`` at the runtime's time ``now``; tell of new ones and
        of those ``escalated`` since the last render (``(prompt id, times)``)."""
        opened = {q.prompt.id: q.opened_at for q in queue}
        for prompt_id, _times in escalated or ():
            if prompt_id in opened and not first:
                self.escalated(prompt_id, now - opened[prompt_id])
        fresh = [q for q in queue if q.prompt.id not in self._shown]
        self._shown = {q.prompt.id for q in queue}
        if not first:
            for q in fresh:
                self.notify(f"Question {q.prompt.id}", q.prompt.reason, "yellow")
            if fresh:
                self._beep()
        oldest = queue[0].prompt if queue else None
        if oldest is None:
            self.close()
        elif self.prompt is None or self.prompt.id != oldest.id:
            self.open(oldest)
        text = banner_html(queue, now)
        if text != self.banner.content:
            self.banner.content = text
        count = len(queue)
        summary = (
            "No question waiting."
            if not count
            else f"**{count} question{'s' if count > 1 else ''} waiting**: answer in the "
            "box over the map."
        )
        if summary != self.summary.content:
            self.summary.content = summary
        if self.window.visible != bool(queue):
            self.window.visible = bool(queue)

    def escalated(self, prompt_id: int, age_s: float) -> None:
        """``prompt_id`` is still unanswered after ``age_s``: tell the operators again."""
        if self._reminder is not None:
            self._reminder.remove()
        self._reminder = self.notify(
            f"Question {prompt_id} still waiting",
            f"unanswered for {int(age_s)} s: answer it in the box over the map",
            "red",
        )
        self._beep()

    def _beep(self) -> None:
        if self.run_js is not None and bool(self.sound.value):
            self.run_js(BEEP_JS)

    def open(self, prompt: Prompt) -> None:
        """Show ``prompt`` (replacing any other) in the area."""
        if self.prompt is not None and self.prompt.id == prompt.id:
            return
        self.close()
        self.prompt = prompt
        gui = self.gui
        # As tall as its kind needs and no taller: the window covers the 3-D view.
        self.window.set_height(WINDOW_HEIGHT[prompt.kind] if self.buttons else WINDOW_HEIGHT[None])
        with self._tab:
            self._elements.append(gui.add_markdown(prompt_text(prompt)))
            hint = None if self.may_answer else "observers cannot answer prompts"
            if prompt.kind is PromptKind.VICTIM:
                self._button("Tag victim", "tag", "green", hint)
                self._button("Reject", "reject", "red", hint)
            elif prompt.kind is PromptKind.DIRECTION:
                # Four buttons, not a button group: viser cannot disable a group, and an
                # answer must disable every button at once.
                for heading in ("N", "E", "S", "W"):
                    self._button(heading, heading, "blue", hint)
            else:
                # Not "Take control": that is the Control panel's (driving control alone).
                self._button("Take control (you drive)", "take_control", "orange", hint)
                self._button("Let the robot retry", "reject", "gray", hint)
            if prompt.kind is PromptKind.VICTIM and prompt.thermal_crop is not None:
                # Below the answers: the buttons stay in view whatever the crop's size.
                image = gui.add_image(
                    _crop_image(prompt.thermal_crop), label="Thermal crop", format="png"
                )
                self._elements.append(image)

    def _button(self, label: str, response: str, color: str, hint: str | None) -> None:
        if not self.buttons:
            return
        button = self.gui.add_button(
            label,
            color=color,  # type: ignore[arg-type]
            disabled=not self.may_answer,
            hint=hint,
        )
        button.on_click(lambda _event: self._send(response))
        self._buttons.append(button)
        self._elements.append(button)

    def _send(self, response: str) -> None:
        prompt = self.prompt
        if prompt is None or not self.may_answer:
            return
        for button in self._buttons:
            button.disabled = True  # once: a second click cannot answer again
        if not self.answer(prompt.id, response):
            for button in self._buttons:
                button.disabled = False

    def closed(self, prompt_id: int) -> None:
        """The runtime closed ``prompt_id`` (answered anywhere, or withdrawn)."""
        if self.prompt is not None and self.prompt.id == prompt_id:
            self.close()

    def close(self) -> None:
        """Take the shown question away (the area stays where it is)."""
        for element in self._elements:
            element.remove()
        self._elements, self.prompt, self._buttons = [], None, []
