"""The trial's life in the runtime: nothing moves before Start, however long the loop turns;
Start lets the controller drive and the trial clock run; End stops the robot at once and
freezes the counts in a summary; observers start and end nothing; stops and the e-stop work
while the robot waits (``test_trial_endings.py``: the other ways a trial ends)."""

from __future__ import annotations

import asyncio

import pytest

import sim
from robot_bridge.types import Action, MoveResult
from server.control import Role
from server.deliberation.decisions import (
    ActionDecision,
    Decision,
    Mode,
    Prompt,
    PromptKind,
    PromptResponse,
    Tag,
)
from server.errors import CommandError, NotPermittedError
from server.events import DecisionMade
from server.trial import TrialEndReason, TrialState
from server.trial_events import TrialEnded, TrialStarted
from tests.server.console_helpers import Console, make_console, run
from tests.server.trial_helpers import FAST, heard, spinning, turns_pass, until

# Start (1,1) facing east; a victim at (3,1), two cells ahead.
VICTIM_SCENE = """\
# scene: trial
# start: 1 1 E
#######
#..V..#
#.....#
#######
"""


def test_the_robot_does_not_move_before_start_however_long_the_loop_turns() -> None:
    console = make_console(mode=Mode.SEMI_AUTO, script=spinning(), autostart=False, config=FAST)

    async def main() -> None:
        runtime = console.runtime
        events = heard(runtime)
        await runtime.start()
        await turns_pass(runtime, 50)
        # The controller was asked nothing: its script is whole, the robot still.
        assert console.driver.moves == [] and console.controller.feedbacks == []
        assert len(console.controller.script) == 400
        assert runtime.counts["moves"] == 0
        trial = runtime.snapshot().trial
        assert trial is not None and trial.state is TrialState.WAITING_FOR_START
        assert trial.elapsed_s == 0.0 and trial.started_at is None
        assert runtime.snapshot().pose is not None, "the robot looks while it waits"
        assert not any(isinstance(e.body, TrialStarted) for e in events)

        operator = runtime.connect("op", Role.OPERATOR, keepalive=False)
        status = await runtime.trials.start(operator)
        assert status.state is TrialState.RUNNING and status.started_by == operator.label
        await until("the controller drives", lambda: len(console.driver.moves) >= 3)
        (started,) = [e for e in events if isinstance(e.body, TrialStarted)]
        assert started.body.by == operator.label and started.body.mode is Mode.SEMI_AUTO
        assert runtime.trials.started_at == started.time
        await runtime.close()

    run(main())


def test_teleop_and_tag_wait_for_start_but_stop_and_estop_always_work() -> None:
    console = make_console(mode=Mode.TELEOP, autostart=False, config=FAST)

    async def main() -> None:
        runtime = console.runtime
        await runtime.start()
        operator = runtime.connect("op", Role.OPERATOR, keepalive=False)
        with pytest.raises(CommandError) as refused:
            await runtime.commands.teleop(operator, Action.FORWARD)
        assert refused.value.code == "waiting_for_start"
        assert "press Start to begin the trial" in str(refused.value)
        await runtime.commands.take_control(operator)  # getting ready is allowed
        with pytest.raises(CommandError) as refused:
            await runtime.commands.teleop(operator, Action.FORWARD)
        assert refused.value.code == "waiting_for_start"
        with pytest.raises(CommandError) as refused:
            await runtime.commands.operator_tag(operator)
        assert refused.value.code == "waiting_for_start"
        # An observer hears what an observer always hears: it never drives.
        observer = runtime.connect("obs", Role.OBSERVER, keepalive=False)
        with pytest.raises(NotPermittedError) as refused:
            await runtime.commands.teleop(observer, Action.FORWARD)
        assert refused.value.code == "observer_cannot_drive"

        stops = len(console.driver.stops)
        await runtime.commands.teleop(operator, Action.STOP)
        assert len(console.driver.stops) == stops + 1, "a stop reaches the robot at once"
        await runtime.commands.engage_estop(observer)
        assert runtime.snapshot().estop
        with pytest.raises(CommandError) as refused:
            await runtime.trials.start(operator)
        assert refused.value.code == "estopped"
        await runtime.commands.reset_estop(operator)
        await runtime.trials.start(operator)
        await runtime.commands.teleop(operator, Action.FORWARD)
        await until("the step is carried out", lambda: console.driver.moves)
        await runtime.close()

    run(main())
    assert [a for _, a, _ in console.driver.moves] == [Action.FORWARD]


def test_end_freezes_the_counts_and_the_summary_says_what_the_trial_did() -> None:
    scene = sim.parse_scene(VICTIM_SCENE)
    script: list[Decision] = [
        ActionDecision(Action.FORWARD, "east"),  # (1,1) → (2,1)
        ActionDecision(Action.FORWARD, "into the victim"),  # collides
        Tag((3, 1), 0.9),  # the victim
        Tag((4, 2), 0.7),  # no victim there
        Prompt(1, PromptKind.TAKEOVER, "unsure"),
        *spinning(),
    ]
    console = make_console(
        mode=Mode.SEMI_AUTO, scene=scene, script=script, autostart=False, config=FAST
    )

    async def main() -> None:
        runtime = console.runtime
        events = heard(runtime)
        await runtime.start()
        operator = runtime.connect("op", Role.OPERATOR, keepalive=False)
        await runtime.commands.take_control(operator)
        await runtime.trials.start(operator)
        await until("the takeover prompt", lambda: runtime.open_prompt is not None)
        await runtime.commands.answer(operator, 1, PromptResponse.TAKE_CONTROL)
        await runtime.commands.teleop(operator, Action.ROTATE_RIGHT)
        await until("the operator's step", lambda: runtime.counts["operator_moves"] == 1)
        await runtime.commands.hand_back(operator)  # a take-over lasts until then
        await until("the robot drives again", lambda: runtime.counts["moves"] >= 6)
        summary = await runtime.trials.end(operator)
        counts = dict(runtime.counts)
        moves = list(console.driver.moves)
        await turns_pass(runtime, 30)
        # Frozen: no move, no count, no decision after End.
        assert console.driver.moves == moves and dict(runtime.counts) == counts
        scripted_left = len(console.controller.script)
        await turns_pass(runtime, 10)
        assert len(console.controller.script) == scripted_left

        assert summary.victims_found == 1 and summary.victims_in_scene == 1
        assert summary.tags == 2 and summary.false_tags == 1
        assert summary.collisions == 1 == counts["collisions"]
        assert summary.handovers == 1
        assert summary.moves == counts["moves"] == len(moves)
        assert summary.operator_moves == 1 and summary.prompts == 1 and summary.answers == 1
        assert 0 < summary.coverage <= 1  # type: ignore[operator]
        trial = runtime.snapshot().trial
        assert trial is not None and trial.state is TrialState.ENDED
        assert trial.summary == summary and trial.end_reason is TrialEndReason.OPERATOR
        assert trial.ended_by == operator.label
        assert trial.ended_at is not None and trial.started_at is not None
        assert summary.elapsed_s == pytest.approx(trial.ended_at - trial.started_at, abs=1e-3)
        assert trial.elapsed_s == pytest.approx(summary.elapsed_s, abs=1e-3)
        (ended,) = [e for e in events if isinstance(e.body, TrialEnded)]
        assert ended.body.summary == summary and ended.body.by == operator.label
        assert ended.body.reason is TrialEndReason.OPERATOR

        with pytest.raises(CommandError) as refused:
            await runtime.commands.teleop(operator, Action.FORWARD)
        assert refused.value.code == "trial_ended"
        for press in (runtime.trials.start, runtime.trials.end):
            with pytest.raises(CommandError) as refused:
                await press(operator)
            assert refused.value.code == "trial_ended"
        await runtime.close()

    run(main())
    assert console.driver.moves[1][2] is MoveResult.COLLIDED


def test_the_experimenter_ends_a_trial_with_a_move_under_way_which_stops_at_once() -> None:
    console = make_console(
        mode=Mode.SEMI_AUTO, script=spinning(), autostart=False, config=FAST, move_seconds=5.0
    )

    async def main() -> None:
        runtime = console.runtime
        events = heard(runtime)
        await runtime.start()
        experimenter = runtime.connect("exp", Role.EXPERIMENTER, keepalive=False)
        await runtime.trials.start(experimenter)
        # The loop decides, then goes straight into the move: once the decision is heard
        # the move is under way (it takes 5 s).
        await until(
            "a move under way", lambda: any(isinstance(e.body, DecisionMade) for e in events)
        )
        await asyncio.wait_for(runtime.trials.end(experimenter), 3.0)
        assert runtime.trials.end_reason is TrialEndReason.EXPERIMENTER
        await turns_pass(runtime, 20)
        await runtime.close()

    run(main())
    # The one move begun was stopped by End, and no other began.
    assert [r for _, _, r in console.driver.moves] == [MoveResult.STOPPED]


def test_observers_neither_start_nor_end_a_trial_and_illegal_presses_are_refused() -> None:
    console: Console = make_console(autostart=False, config=FAST)

    async def main() -> None:
        runtime = console.runtime
        await runtime.start()
        observer = runtime.connect("obs", Role.OBSERVER, keepalive=False)
        operator = runtime.connect("op", Role.OPERATOR, keepalive=False)
        for press in (runtime.trials.start, runtime.trials.end):
            with pytest.raises(NotPermittedError) as refused:
                await press(observer)
            assert refused.value.code == "observer_cannot_run_trials"
        with pytest.raises(CommandError) as refused:
            await runtime.trials.end(operator)
        assert refused.value.code == "trial_not_started"
        await runtime.trials.start(operator)
        with pytest.raises(CommandError) as refused:
            await runtime.trials.start(operator)
        assert refused.value.code == "trial_running"
        with pytest.raises(NotPermittedError):
            await runtime.trials.end(observer)
        assert runtime.trials.running
        await runtime.close()

    run(main())
