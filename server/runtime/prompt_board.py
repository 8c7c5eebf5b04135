"""The open prompts of a session, as the operators see them: opened, escalated, closed, timed.

The controller holds its prompts (``open_prompts``: parked ones and the one the robot waits
for); the ``PromptBoard`` publishes each as it opens (``PromptOpened``) and as it goes away
(``PromptClosed``, then ``PromptTimed`` with how long it was open and how long the robot
stood waiting for it), and escalates a prompt left unanswered: every ``escalate_s`` of its
age a ``PromptEscalated`` (the console flashes it and tells the operators again). Its clock
is the runtime's: a test moves it by hand (``tick`` is what the runtime's watch calls).
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from dataclasses import dataclass

from server.deliberation.decisions import Prompt, PromptResponse
from server.events import EventBody, PromptClosed, PromptEscalated, PromptOpened, PromptTimed
from server.runtime.types import SessionState

__all__ = ["OpenPrompt", "PromptBoard"]


@dataclass(slots=True)
class OpenPrompt:
    """A prompt on the board: when it opened (the runtime's clock), how often it escalated."""

    prompt: Prompt
    opened_at: float
    escalations: int = 0

    @property
    def robot_waits(self) -> bool:
        """Whether the robot stands until this one is answered (not parked)."""
        return not self.prompt.parked


class PromptBoard:
    """The session's open prompts, oldest first (see the module); ``escalate_s`` ``None``:
    never escalated."""

    def __init__(
        self,
        state: SessionState,
        publish: Callable[[EventBody], Awaitable[object]],
        clock: Callable[[], float],
        *,
        escalate_s: float | None = 20.0,
    ) -> None:
        if escalate_s is not None and not escalate_s > 0:
            raise ValueError(f"escalate_s = {escalate_s!r}: must be more than 0 seconds")
        self.state = state
        self.publish = publish
        self.clock = clock
        self.escalate_s = escalate_s
        self.open: dict[int, OpenPrompt] = {}

    @property
    def queue(self) -> tuple[OpenPrompt, ...]:
        """The open prompts, oldest first."""
        return tuple(self.open.values())

    async def sync(self, pending: tuple[Prompt, ...]) -> None:
        """Follow the controller's ``pending`` prompts: publish those that opened, close
        (withdrawn) ours it no longer holds."""
        ids = {p.id for p in pending}
        for prompt_id in [i for i in self.open if i not in ids]:
            await self.close(prompt_id, None, "runtime", "withdrawn by the controller")
        for prompt in pending:
            if prompt.id in self.open or prompt.id in self.state.closed_prompts:
                continue
            self.open[prompt.id] = OpenPrompt(prompt, self.clock())
            self._follow()
            self.state.counts["prompts"] += 1
            await self.publish(PromptOpened(prompt))
            self.state.snapshot_due = True

    async def close(
        self, prompt_id: int, response: PromptResponse | None, by: str, reason: str
    ) -> None:
        """``prompt_id`` was answered (``response``) or withdrawn (``None``): published
        closed, then its times."""
        entry = self.open.pop(prompt_id, None)
        self.state.closed_prompts.add(prompt_id)
        self._follow()
        if entry is None:
            return
        await self.publish(PromptClosed(prompt_id, response, by, reason))
        now = self.clock()
        open_s = max(0.0, now - entry.opened_at)
        await self.publish(
            PromptTimed(
                prompt_id,
                entry.prompt.kind,
                opened_at=entry.opened_at,
                closed_at=now,
                open_s=open_s,
                robot_waited_s=open_s if entry.robot_waits else 0.0,
                parked=entry.prompt.parked,
                escalations=entry.escalations,
                outcome="withdrawn" if response is None else "answered",
            )
        )
        self.state.snapshot_due = True

    async def close_all(self, reason: str) -> None:
        """Withdraw every open prompt (a session or trial ended, the map was cleared)."""
        for prompt_id in list(self.open):
            await self.close(prompt_id, None, "runtime", reason)

    async def tick(self) -> None:
        """Escalate each prompt whose age passed the next multiple of ``escalate_s``."""
        if self.escalate_s is None or not self.open:
            return
        now = self.clock()
        for entry in list(self.open.values()):
            age = now - entry.opened_at
            if age >= self.escalate_s * (entry.escalations + 1):
                entry.escalations = int(age // self.escalate_s)
                await self.publish(
                    PromptEscalated(entry.prompt.id, entry.prompt.kind, age, entry.escalations)
                )

    def _follow(self) -> None:
        """The session's ``open_prompt`` is the oldest on the board."""
        self.state.open_prompt = next(iter(self.open.values())).prompt if self.open else None
