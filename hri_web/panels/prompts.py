"""The prompt panel of one viser client: the controller's HC request and its answers.

A victim prompt shows the thermal crop the robot judged by, ``p`` and the cell, with Tag and
Reject; a direction prompt offers N/E/S/W; a stuck (takeover) prompt offers Take control.
An answer is sent once (the buttons disable at the first click); the panel goes away for
every viewer when the runtime says the prompt closed, wherever it was answered.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import viser

from hri_web.text import markdown_text
from server.deliberation.decisions import Prompt, PromptKind
from sim.imaging import thermal_image, upscale

__all__ = ["PromptPanel", "prompt_text"]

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
    factor = max(1, 192 // max(image.shape[1], 1))
    return upscale(thermal_image(image), factor)


class PromptPanel:
    """Shows the open prompt in ``gui``; ``answer(prompt_id, response)`` sends an answer."""

    def __init__(
        self,
        gui: viser.GuiApi,
        answer: Callable[[int, str], bool],
        *,
        may_answer: bool,
    ) -> None:
        self.gui = gui
        self.answer = answer
        self.may_answer = may_answer
        self.prompt: Prompt | None = None
        self._folder: viser.GuiFolderHandle | None = None
        self._buttons: list[viser.GuiButtonHandle] = []

    def open(self, prompt: Prompt) -> None:
        """Show ``prompt`` (replacing any other)."""
        if self.prompt is not None and self.prompt.id == prompt.id:
            return
        self.close()
        self.prompt = prompt
        self._folder = folder = self.gui.add_folder(f"Prompt {prompt.id}", order=-100)
        with folder:
            self.gui.add_markdown(prompt_text(prompt))
            if prompt.kind is PromptKind.VICTIM and prompt.thermal_crop is not None:
                self.gui.add_image(
                    _crop_image(prompt.thermal_crop), label="Thermal crop", format="png"
                )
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
                self._button("Take control", "take_control", "orange", hint)
                self._button("Let the robot retry", "reject", "gray", hint)

    def _button(self, label: str, response: str, color: str, hint: str | None) -> None:
        button = self.gui.add_button(
            label,
            color=color,  # type: ignore[arg-type]
            disabled=not self.may_answer,
            hint=hint,
        )
        button.on_click(lambda _event: self._send(response))
        self._buttons.append(button)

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
        """Take the prompt away."""
        if self._folder is not None:
            self._folder.remove()
        self._folder, self.prompt, self._buttons = None, None, []
