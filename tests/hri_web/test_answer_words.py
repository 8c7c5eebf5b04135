"""A closed prompt is told in plain words ("let the robot retry", "search north"), never in
the protocol's values ("reject", "take_control", "N"), in the console's notification."""

from __future__ import annotations

import pytest

from hri_web.mirror import ConsoleMirror
from hri_web.panels.prompt_banner import answer_words
from server.deliberation.decisions import Prompt, PromptKind, PromptResponse
from server.events import Event, PromptClosed, PromptOpened

PROTOCOL = {r.value for r in PromptResponse}


@pytest.mark.parametrize(
    ("kind", "response", "words"),
    [
        (PromptKind.VICTIM, PromptResponse.TAG, "tagged as a victim"),
        (PromptKind.VICTIM, PromptResponse.REJECT, "rejected: no victim"),
        (PromptKind.DIRECTION, PromptResponse.N, "search north"),
        (PromptKind.DIRECTION, PromptResponse.W, "search west"),
        (PromptKind.TAKEOVER, PromptResponse.TAKE_CONTROL, "took control (the operator drives)"),
        (PromptKind.TAKEOVER, PromptResponse.REJECT, "let the robot retry"),
        (PromptKind.TAKEOVER, None, "withdrawn"),
        (None, PromptResponse.TAKE_CONTROL, "took control"),  # a prompt the tab never saw
    ],
)
def test_every_answer_has_words_that_are_not_the_protocols(
    kind: PromptKind | None, response: PromptResponse | None, words: str
) -> None:
    said = answer_words(kind, response)
    assert said == words
    assert said not in PROTOCOL and "_" not in said


def test_the_mirror_tells_a_closed_takeover_in_words() -> None:
    mirror = ConsoleMirror(20, 20, 0.5)
    prompt = Prompt(3, PromptKind.TAKEOVER, "stuck", cell=(1, 1))
    mirror.apply(Event(1, 1.0, PromptOpened(prompt)))
    mirror.apply(Event(2, 2.0, PromptClosed(3, PromptResponse.REJECT, "Operator", "answered")))
    assert mirror.take().prompt_closed == (3, "let the robot retry", "Operator")
