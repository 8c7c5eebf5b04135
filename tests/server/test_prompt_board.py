"""The open prompts of a session (``server.runtime.prompt_board``): escalated every
``escalate_s`` of their age on a clock the test moves by hand; timed as they close (open, how
long the robot waited: all of it when it waits, none when the prompt is parked); recorded
with those times in the SQLite file through the bus; the queue of several open prompts."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from server.control import Role
from server.deliberation.decisions import Mode, Prompt, PromptKind, PromptResponse
from server.events import EventBody, PromptClosed, PromptEscalated, PromptOpened, PromptTimed
from server.recording import Recorder, SessionInfo, SessionStore, open_for_reading
from server.runtime import RuntimeConfig
from server.runtime.prompt_board import PromptBoard
from server.runtime.types import SessionState
from tests.server.console_helpers import make_console, run


class Clock:
    """A clock the test moves by hand."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def board(escalate_s: float | None = 20.0) -> tuple[PromptBoard, list[EventBody], Clock]:
    published: list[EventBody] = []

    async def publish(body: EventBody) -> None:
        published.append(body)

    clock = Clock()
    return PromptBoard(SessionState(), publish, clock, escalate_s=escalate_s), published, clock


def victim(prompt_id: int, *, parked: bool = False) -> Prompt:
    return Prompt(prompt_id, PromptKind.VICTIM, "warm", cell=(3, 1), p=0.5, parked=parked)


def test_an_unanswered_prompt_escalates_every_escalate_s_of_its_age() -> None:
    prompts, published, clock = board(escalate_s=20.0)

    async def main() -> None:
        await prompts.sync((victim(1),))
        for now, _ in [(119.9, 0), (120.0, 1), (125.0, 1), (139.9, 1), (140.5, 2), (200.0, 3)]:
            clock.now = now
            await prompts.tick()

    run(main())
    escalated = [b for b in published if isinstance(b, PromptEscalated)]
    assert [(e.prompt_id, e.times) for e in escalated] == [(1, 1), (1, 2), (1, 5)]
    assert [round(e.age_s, 1) for e in escalated] == [20.0, 40.5, 100.0]
    assert escalated[0].prompt_kind is PromptKind.VICTIM


def test_no_escalation_without_an_escalation_time_and_a_bad_one_is_refused() -> None:
    prompts, published, clock = board(escalate_s=None)

    async def main() -> None:
        await prompts.sync((victim(1),))
        clock.now += 1000
        await prompts.tick()

    run(main())
    assert not any(isinstance(b, PromptEscalated) for b in published)
    with pytest.raises(ValueError, match="escalate_s = 0"):
        board(escalate_s=0)


@pytest.mark.parametrize(("parked", "waited"), [(False, 7.5), (True, 0.0)])
def test_a_closed_prompt_is_timed_waiting_or_parked(parked: bool, waited: float) -> None:
    prompts, published, clock = board(escalate_s=5.0)

    async def main() -> None:
        await prompts.sync((victim(1, parked=parked),))
        clock.now += 6.0
        await prompts.tick()
        clock.now += 1.5
        await prompts.close(1, PromptResponse.TAG, "viser#1 (operator)", "answered")

    run(main())
    opened, _escalated, closed, timed = published
    assert isinstance(opened, PromptOpened) and isinstance(closed, PromptClosed)
    assert isinstance(timed, PromptTimed)
    assert (timed.opened_at, timed.closed_at, timed.open_s) == (100.0, 107.5, 7.5)
    assert timed.robot_waited_s == waited and timed.parked is parked
    assert (timed.escalations, timed.outcome) == (1, "answered")
    assert prompts.queue == () and prompts.state.open_prompt is None


def test_several_open_prompts_queue_oldest_first_and_a_withdrawal_is_timed() -> None:
    prompts, published, clock = board()

    async def main() -> None:
        await prompts.sync((victim(1, parked=True),))
        clock.now += 2
        await prompts.sync((victim(1, parked=True), victim(2, parked=True)))
        assert [o.prompt.id for o in prompts.queue] == [1, 2]
        assert prompts.state.open_prompt is not None and prompts.state.open_prompt.id == 1
        clock.now += 3
        await prompts.sync((victim(2, parked=True),))  # the controller let 1 go

    run(main())
    (timed,) = [b for b in published if isinstance(b, PromptTimed)]
    assert (timed.prompt_id, timed.outcome, timed.open_s) == (1, "withdrawn", 5.0)
    assert [o.prompt.id for o in prompts.queue] == [2]
    assert prompts.state.counts["prompts"] == 2


def test_the_runtime_escalates_on_its_clock_and_records_the_times(tmp_path: Path) -> None:
    clock = Clock()
    prompt = Prompt(3, PromptKind.VICTIM, "warm region ahead", cell=(3, 1), p=0.5)
    console = make_console(
        mode=Mode.SEMI_AUTO,
        script=[prompt],
        clock=clock,
        config=RuntimeConfig(prompt_escalate_s=10.0),
    )
    path = tmp_path / "console.sqlite"

    def info() -> SessionInfo:
        return SessionInfo(map_width=7, map_height=5, cell_m=0.5, settings={})

    async def main() -> None:
        runtime = console.runtime
        runtime.add_recorder(Recorder.open(path, describe=info))
        await runtime.start()
        for _ in range(500):
            if runtime.open_prompt is not None:
                break
            await asyncio.sleep(0.01)
        assert runtime.open_prompt is prompt
        for times, step in ((1, 15.0), (2, 10.0)):
            clock.now += step  # escalation due, however long the test really took
            for _ in range(500):
                if runtime.prompts.queue[0].escalations == times:
                    break
                await asyncio.sleep(0.01)
            assert runtime.prompts.queue[0].escalations == times
        operator = runtime.connect("op", Role.OPERATOR)
        await runtime.commands.take_control(operator)
        clock.now += 1.0
        await runtime.commands.answer(operator, 3, PromptResponse.REJECT)
        await runtime.close()

    run(main())
    with open_for_reading(path) as connection:
        store = SessionStore(path, connection)
        (session,) = store.sessions()
        items = list(store.items(session.id))
    kinds = [i.kind for i in items]
    assert kinds.count("prompt_escalated") == 2
    assert kinds.index("prompt_opened") < kinds.index("prompt_escalated")
    assert kinds.index("prompt_closed") < kinds.index("prompt_timed")
    (timed,) = [i.payload["data"] for i in items if i.kind == "prompt_timed"]
    assert timed["prompt_id"] == 3 and timed["outcome"] == "answered"
    assert timed["open_s"] == pytest.approx(26.0) and timed["robot_waited_s"] == pytest.approx(26.0)
    assert timed["escalations"] == 2 and timed["parked"] is False
    assert timed["prompt_kind"] == "victim"
