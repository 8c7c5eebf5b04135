"""How else a trial ends, and begins: the time limit (on the runtime's own clock, exactly),
the controller leaving the scene, a new session (which waits for Start again, even after
autostart), shutdown; autostart itself; and the recorder keeping the trial's events."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from robot_bridge.types import Action
from server.control import Role
from server.deliberation.decisions import ActionDecision, ExitScene, Mode
from server.errors import CommandError
from server.events import SessionEnded, SessionStarted
from server.recording import Recorder, SessionInfo, SessionStore, open_for_reading
from server.runtime import RuntimeConfig
from server.trial import TrialEndReason, TrialState
from server.trial_events import TrialEnded, TrialStarted
from tests.server.console_helpers import make_console, run
from tests.server.trial_helpers import FAST, FakeClock, heard, spinning, turns_pass, until


def test_the_time_limit_ends_the_trial_on_the_runtime_clock() -> None:
    clock = FakeClock()
    console = make_console(
        mode=Mode.SEMI_AUTO,
        script=spinning(),
        autostart=False,
        config=RuntimeConfig(idle_s=0.01, trial_time_limit_s=30.0),
        clock=clock,
    )

    async def main() -> None:
        runtime = console.runtime
        events = heard(runtime)
        await runtime.start()
        operator = runtime.connect("op", Role.OPERATOR, keepalive=False)
        assert runtime.trials.status().time_limit_s == 30.0
        await runtime.trials.start(operator)
        await until("the controller drives", lambda: console.driver.moves)
        clock.now += 12.5
        status = runtime.trials.status()
        assert status.elapsed_s == 12.5 and status.remaining_s == 17.5
        assert status.state is TrialState.RUNNING
        clock.now += 20.0  # 2.5 s past the limit before anyone looks
        await until("the trial ends itself", lambda: runtime.trials.ended)
        moves = len(console.driver.moves)
        await turns_pass(runtime, 30)
        assert len(console.driver.moves) == moves
        trial = runtime.snapshot().trial
        assert trial is not None and trial.end_reason is TrialEndReason.TIME_LIMIT
        assert trial.ended_by is None and trial.remaining_s == 0.0
        # The trial lasted its limit, exactly, however late the check came.
        assert trial.elapsed_s == 30.0 and trial.summary is not None
        assert trial.summary.elapsed_s == 30.0 and trial.ended_at == 1030.0
        (ended,) = [e for e in events if isinstance(e.body, TrialEnded)]
        assert ended.body.reason is TrialEndReason.TIME_LIMIT and ended.body.by is None
        await runtime.close()

    run(main())


def test_a_limit_set_for_the_next_trial_and_refused_once_it_runs() -> None:
    console = make_console(autostart=False, config=FAST)

    async def main() -> None:
        runtime = console.runtime
        await runtime.start()
        runtime.trials.prepare(time_limit_s=90.0)
        with pytest.raises(ValueError, match="positive number of seconds"):
            runtime.trials.prepare(time_limit_s=-1.0)
        experimenter = runtime.connect("exp", Role.EXPERIMENTER, keepalive=False)
        assert (await runtime.trials.start(experimenter)).time_limit_s == 90.0
        with pytest.raises(CommandError) as refused:
            runtime.trials.prepare(time_limit_s=None)
        assert refused.value.code == "trial_started"
        await runtime.close()

    run(main())


def test_autostart_starts_the_first_trial_with_the_runtime() -> None:
    console = make_console(mode=Mode.SEMI_AUTO, script=spinning(), config=FAST)  # autostart

    async def main() -> None:
        runtime = console.runtime
        events = heard(runtime)
        await runtime.start()
        await until("the controller drives", lambda: console.driver.moves)
        kinds = [type(e.body) for e in events]
        assert kinds.index(SessionStarted) < kinds.index(TrialStarted)
        (started,) = [e.body for e in events if isinstance(e.body, TrialStarted)]
        assert started.by == "autostart" and runtime.trials.started_by == "autostart"
        await runtime.close()
        # Shutdown ends the trial on the record, before the session.
        kinds = [type(e.body) for e in events]
        assert kinds.index(TrialEnded) < kinds.index(SessionEnded)
        (ended,) = [e.body for e in events if isinstance(e.body, TrialEnded)]
        assert ended.reason is TrialEndReason.SHUTDOWN

    run(main())


def test_a_new_session_waits_for_start_again_even_after_autostart() -> None:
    console = make_console(mode=Mode.SEMI_AUTO, script=spinning(), config=FAST, later=spinning)

    async def main() -> None:
        runtime = console.runtime
        events = heard(runtime)
        await runtime.start()
        await until("the controller drives", lambda: runtime.counts["moves"] >= 2)
        experimenter = runtime.connect("exp", Role.EXPERIMENTER, keepalive=False)
        await runtime.sessions.reset_scene(experimenter)
        (ended,) = [e.body for e in events if isinstance(e.body, TrialEnded)]
        assert ended.reason is TrialEndReason.SESSION_CHANGED
        assert ended.by == experimenter.label and ended.summary.moves >= 2
        await turns_pass(runtime, 40)
        assert runtime.counts["moves"] == 0 and console.controller.feedbacks == []
        trial = runtime.snapshot().trial
        assert trial is not None and trial.state is TrialState.WAITING_FOR_START
        assert trial.summary is None and trial.elapsed_s == 0.0
        await runtime.trials.start(experimenter)
        await until("the new controller drives", lambda: console.controller.feedbacks)
        await runtime.close()

    run(main())


def test_the_trial_ends_with_the_robot_done_when_the_controller_leaves_the_scene() -> None:
    console = make_console(
        mode=Mode.SEMI_AUTO,
        script=[ActionDecision(Action.ROTATE_LEFT, "look"), ExitScene("all explored")],
        autostart=False,
        config=FAST,
    )

    async def main() -> None:
        runtime = console.runtime
        events = heard(runtime)
        await runtime.start()
        operator = runtime.connect("op", Role.OPERATOR, keepalive=False)
        await runtime.trials.start(operator)
        await until("the robot is done", lambda: runtime.snapshot().done)
        kinds = [type(e.body) for e in events]
        assert kinds.index(TrialEnded) < kinds.index(SessionEnded)
        (ended,) = [e.body for e in events if isinstance(e.body, TrialEnded)]
        assert ended.reason is TrialEndReason.ROBOT_DONE and ended.by is None
        assert ended.summary.moves == 1
        await runtime.close()
        assert [type(e.body) for e in events].count(TrialEnded) == 1  # not again at shutdown

    run(main())


def test_the_recorder_stores_the_trials_start_and_end_with_its_summary(tmp_path: Path) -> None:
    console = make_console(mode=Mode.SEMI_AUTO, script=spinning(), autostart=False, config=FAST)
    path = tmp_path / "trial.sqlite"

    async def main() -> None:
        runtime = console.runtime
        spec = runtime.map_spec
        describe = lambda: SessionInfo(  # noqa: E731
            map_width=spec.width, map_height=spec.height, cell_m=spec.cell_m
        )
        runtime.add_recorder(Recorder.open(path, describe=describe))
        await runtime.start()
        await until("a state while waiting", lambda: runtime.bus.seq >= 5)
        await turns_pass(runtime, 20)
        operator = runtime.connect("op", Role.OPERATOR, keepalive=False)
        await runtime.trials.start(operator)
        await until("the controller drives", lambda: runtime.counts["moves"] >= 2)
        await runtime.trials.end(operator)
        await runtime.close()

    run(main())
    summary = console.runtime.trials.summary
    assert summary is not None
    with open_for_reading(path) as connection:
        store = SessionStore(path, connection)
        (session,) = store.sessions()
        items = list(store.items(session.id, ("trial_started", "trial_ended", "state")))
    started, ended = (
        next(i for i in items if i.kind == kind) for kind in ("trial_started", "trial_ended")
    )
    assert started.payload["data"]["by"] == "op"
    assert ended.payload["data"]["reason"] == "operator"
    assert ended.payload["data"]["summary"] == dataclasses.asdict(summary)
    # Every recorded state says where the trial was: waiting, running, then ended.
    states = [i.payload["trial"]["state"] for i in items if i.kind == "state"]
    assert states[0] == "waiting_for_start" and states[-1] == "ended"
    assert "running" in states
    assert started.time == console.runtime.trials.started_at
