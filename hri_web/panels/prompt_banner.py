"""The banner of the robot's questions, over the 3-D map: which question, how long it has
waited (ticking), how many more wait, and whether the robot stands waiting for the answer.

Pure text and HTML from the console's picture (``QueuedPrompt``s and the runtime's time
now); ``hri_web.panels.prompts`` shows it. A question left unanswered past the escalation
time flashes (red and yellow by turns on the runtime's clock). The only text from outside
is numbers and the console's own words; it is escaped all the same.
"""

from __future__ import annotations

import html
from dataclasses import dataclass

from server.deliberation.decisions import Prompt, PromptKind, PromptResponse

__all__ = [
    "BEEP_JS",
    "WITHDRAWN",
    "QueuedPrompt",
    "answer_words",
    "banner_html",
    "banner_text",
    "clock",
]

_ANSWER_WORDS = {
    (PromptKind.VICTIM, PromptResponse.TAG): "tagged as a victim",
    (PromptKind.VICTIM, PromptResponse.REJECT): "rejected: no victim",
    (PromptKind.TAKEOVER, PromptResponse.TAKE_CONTROL): "took control (the operator drives)",
    (PromptKind.TAKEOVER, PromptResponse.REJECT): "let the robot retry",
}
WITHDRAWN = "withdrawn"
"""What ``answer_words`` says of a prompt closed without an answer."""
_HEADING_WORDS = {"N": "north", "E": "east", "S": "south", "W": "west"}


def answer_words(kind: PromptKind | None, response: PromptResponse | None) -> str:
    """An answer in plain words (the protocol's values stay on the wire): "let the robot
    retry", not "reject"; ``None``: the prompt was withdrawn."""
    if response is None:
        return WITHDRAWN
    if response.heading is not None:
        return f"search {_HEADING_WORDS[response.value]}"
    if kind is not None and (kind, response) in _ANSWER_WORDS:
        return _ANSWER_WORDS[(kind, response)]
    return {"tag": "tagged", "reject": "rejected", "take_control": "took control"}.get(
        response.value, response.value
    )


_WHAT = {
    PromptKind.VICTIM: "possible victim: tag or reject",
    PromptKind.DIRECTION: "which way to search",
    PromptKind.TAKEOVER: "the robot is stuck: take control",
}

BEEP_JS = """(() => {
  const Context = window.AudioContext || window.webkitAudioContext;
  window.hriPromptBeeps = (window.hriPromptBeeps || 0) + 1;
  if (!Context) return;
  const context = window.hriAudio || (window.hriAudio = new Context());
  const tone = context.createOscillator();
  const gain = context.createGain();
  tone.frequency.value = 880;
  gain.gain.value = 0.2;
  tone.connect(gain).connect(context.destination);
  tone.start();
  tone.stop(context.currentTime + 0.3);
})();"""
"""A short tone in the page (Web Audio, no file), counted in ``window.hriPromptBeeps``."""


@dataclass(frozen=True, slots=True)
class QueuedPrompt:
    """An open prompt as the console knows it: when it opened (the runtime's clock) and how
    often it was escalated."""

    prompt: Prompt
    opened_at: float
    escalations: int = 0


def clock(seconds: float) -> str:
    """``m:ss`` of ``seconds`` (never negative)."""
    whole = max(0, int(seconds))
    return f"{whole // 60}:{whole % 60:02d}"


def banner_text(queue: tuple[QueuedPrompt, ...], now: float) -> tuple[str, str]:
    """The banner's two lines for the oldest of ``queue`` at ``now`` (empty: none)."""
    if not queue:
        return "", ""
    first = queue[0]
    age = clock(now - first.opened_at)
    more = len(queue) - 1
    queued = f" · {more} more waiting" if more else ""
    head = f"QUESTION {first.prompt.id}: {_WHAT[first.prompt.kind]} · open {age}{queued}"
    waiting = next((q for q in queue if not q.prompt.parked), None)
    if waiting is not None:
        waited = clock(now - waiting.opened_at)
        return head, f"WAITING FOR OPERATOR: the robot has stood still {waited} for your answer"
    return head, "The robot goes on exploring; it applies your answer when it comes."


def banner_html(queue: tuple[QueuedPrompt, ...], now: float) -> str:
    """The banner as HTML: yellow, flashing red once the oldest question escalated."""
    head, detail = banner_text(queue, now)
    if not head:
        return ""
    escalated = queue[0].escalations > 0
    # Red and yellow by turns, each half second of the runtime's clock, once escalated.
    red = escalated and int(now * 2) % 2 == 0
    colours = "background: #e03131; color: #fff;" if red else "background: #ffd43b; color: #000;"
    return (
        f'<div class="hri-prompt-banner" data-escalated="{int(escalated)}" '
        f'data-queue="{len(queue)}" style="{colours} '
        f'padding: 6px 10px; border-radius: 4px; font-weight: 600;">'
        f"<div>{html.escape(head)}</div>"
        f'<div style="font-weight: 400">{html.escape(detail)}</div></div>'
    )
