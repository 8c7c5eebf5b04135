"""Running a study's trials on the console: the study store's trials, the runtime's scenes.

"Start the next trial" checks everything first — the participant is enrolled and active, no
trial runs, the robot is the simulator, the e-stop is clear — so a refused start changes
neither the database nor the console. Then it sets the condition (mode, exploration weights
and prompt policy), puts the robot in the trial's scene with its victims moved (a new
session, a fresh map), gives the session's trial the condition's time limit, waits until
the recorder has written that session, and marks the study's trial running in it. The robot
does not move until the operator or the experimenter presses Start (``runtime.trials``;
``serve --autostart`` presses it for scripts): the trial's clock and its time limit run from
Start, and its measures are taken from Start to End (``server.study.metrics``).

The console's trial ends it: the time limit, End pressed in the console, the robot leaving
the scene (the runner watches ``runtime.trials`` and writes the study's trial down as ended,
with why); so do the experimenter's End and Abort here. A trial whose session ends any other
way (a crash, ``kill -9``, a shutdown, a scene switched by hand) is ``interrupted``
(``server.study.store_trials.reconcile``) and can be repeated. Once a trial is over, the
console is put in teleop and an idle session starts on the same scene, with the console's
own controller settings and time limit.

Everything the study asks of the runtime is in the functions at the bottom, one per action
(``prepare_condition``, ``enter_scene``, ``recorded_session``, ``stop_trial``).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging

import sim
from server.control import Client, Role
from server.deliberation.decisions import Mode
from server.errors import CommandError, ConsoleError
from server.recording import Recorder
from server.runtime import Runtime
from server.study.records import StudyDatabaseError, TrialRecord, TrialStateError, TrialStatus
from server.study.store import StudyStore
from server.study.study import Condition
from server.trial import TrialEndReason

__all__ = [
    "StudyRunner",
    "enter_scene",
    "prepare_condition",
    "recorded_session",
    "require_ready",
    "stop_trial",
]

log = logging.getLogger("server.study")

WATCH_S = 0.05
"""How often the runner looks whether the console's trial has ended."""
SESSION_WAIT_S = 10.0
"""How long the runner waits for the recorder to write a trial's session before it gives
up (a full disk or a locked file: the recorder's status says which)."""


class StudyRunner:
    """Starts, ends and aborts study trials on ``runtime``, recording into ``recorder``'s
    database, whose studies ``store`` holds. One start or end at a time."""

    def __init__(self, store: StudyStore, runtime: Runtime, recorder: Recorder) -> None:
        self.store = store
        self.runtime = runtime
        self.recorder = recorder
        self._lock = asyncio.Lock()
        self._limit: asyncio.Task[None] | None = None

    async def start_next(self, client: Client, study: str, participant: str) -> TrialRecord:
        """Start ``participant``'s next trial (module docstring); the trial, running."""
        async with self._lock:
            trial = await asyncio.to_thread(self.store.next_trial, study, participant)
            record = await asyncio.to_thread(self.store.study, study)
            scene = await asyncio.to_thread(self.store.trial_scene, study, trial)
            require_ready(self.runtime)
            condition = record.study.condition(trial.condition)
            before = self.recorder.session_id
            await prepare_condition(self.runtime, client, condition)
            await enter_scene(self.runtime, client, scene, trial.start)
            self.runtime.trials.prepare(time_limit_s=trial.time_limit_s)
            session_id = await recorded_session(self.recorder, before)
            started = await asyncio.to_thread(
                lambda: self.store.start_trial(
                    study, participant, trial_id=trial.id, session_id=session_id
                )
            )
            self._watch_limit(started)
            return started

    async def press_start(self, client: Client, study: str, trial_id: int) -> TrialRecord:
        """Press Start on the console for the running trial ``trial_id`` (the robot may move,
        the trial's clock runs); refused when it is not the trial running, or the console's
        trial runs or ended already (``runtime.trials.start`` says which)."""
        async with self._lock:
            running = await asyncio.to_thread(self.store.running_trial)
            if running is None or running.id != trial_id or running.study != study:
                raise TrialStateError(
                    f"trial {trial_id} of study {study!r} is not the trial running: start it "
                    "with Start next trial first"
                )
            await self.runtime.trials.start(client)
            return running

    async def end(
        self, client: Client, study: str, trial_id: int, *, note: str | None = None
    ) -> TrialRecord:
        """End the running trial ``trial_id`` (kept as ``ended``); the robot stops."""
        return await self._finish(client, study, trial_id, "ended", note)

    async def abort(
        self, client: Client, study: str, trial_id: int, *, note: str | None = None
    ) -> TrialRecord:
        """Abort the running trial ``trial_id`` (kept, marked ``aborted``); the robot stops."""
        return await self._finish(client, study, trial_id, "aborted", note)

    async def _finish(
        self, client: Client, study: str, trial_id: int, status: TrialStatus, note: str | None
    ) -> TrialRecord:
        async with self._lock:
            # The trial is marked first, so that its session ending next is the study's own.
            ended = await asyncio.to_thread(
                lambda: self.store.end_trial(study, trial_id, status=status, note=note)
            )
            self._cancel_limit()
            await self._stop(client)
            return ended

    async def _stop(self, client: Client) -> None:
        """Stop the trial on the console and wait until the recorder has written its
        session's end (so the database says it ended when End returns)."""
        before = self.recorder.session_id
        if await stop_trial(self.runtime, client):
            await recorded_session(self.recorder, before)

    def _watch_limit(self, trial: TrialRecord) -> None:
        self._cancel_limit()
        self._limit = asyncio.create_task(self._watch(trial), name="study-trial-watch")

    def _cancel_limit(self) -> None:
        if self._limit is not None and self._limit is not asyncio.current_task():
            self._limit.cancel()
        self._limit = None

    async def _watch(self, trial: TrialRecord) -> None:
        """Write ``trial`` down as ended when the console's trial ends in its session (the
        time limit, End in the console, the robot done); stop watching when the session
        changes (the store marks the trial interrupted then)."""
        trials = self.runtime.trials
        while self.recorder.session_id == trial.session_id and not trials.ended:
            await asyncio.sleep(WATCH_S)
        if self.recorder.session_id != trial.session_id:
            return
        status = trials.status()
        reasons: dict[TrialEndReason | None, str] = {
            TrialEndReason.TIME_LIMIT: f"the time limit of {trial.time_limit_s:g} s was reached",
            TrialEndReason.OPERATOR: f"ended at the console by {status.ended_by}",
            TrialEndReason.ROBOT_DONE: "the robot left the scene: it explored what it could",
        }
        why = reasons.get(status.end_reason, f"the console's trial ended ({status.end_reason})")
        client = Client(name="study runner", role=Role.EXPERIMENTER, keepalive=False)
        try:
            await self._end_over(client, trial, why)
        except ConsoleError as error:  # a database gone bad: the experimenter ends it
            log.error("%s, when its console trial ended: %s", trial.title(), error)

    async def _end_over(self, client: Client, trial: TrialRecord, note: str) -> None:
        async with self._lock:
            now = await asyncio.to_thread(self.store.running_trial)
            if now is None or now.id != trial.id:
                return
            await asyncio.to_thread(lambda: self.store.end_trial(trial.study, trial.id, note=note))
            self._limit = None
            await self._stop(client)

    async def close(self) -> None:
        """Stop watching the time limit (the console is shutting down)."""
        task, self._limit = self._limit, None
        if task is not None:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task


# -- what the study asks of the runtime: one function per action -------------------------------
def require_ready(runtime: Runtime) -> None:
    """Refuse (``CommandError``) a trial the console cannot run now: the active robot is not
    the simulator (a study's scenes and victims are the simulator's), or the e-stop is
    latched. Checked before anything changes."""
    if not runtime.bridge.driver.capabilities.simulated:
        raise CommandError(
            f"the active robot is {runtime.bridge.driver.name}, not the simulator: a study's "
            "trials run in its scenes; switch the bridge to sim first",
            code="not_simulator",
        )
    runtime.estop.require_clear("start a study trial")


async def prepare_condition(runtime: Runtime, client: Client, condition: Condition) -> None:
    """Set the condition's mode, exploration weights and prompt policy (the session about to
    start takes them: a fresh controller is made with all three)."""
    runtime.prompt_policy = condition.prompt_policy()
    await runtime.commands.set_mode(client, condition.mode)
    await runtime.commands.set_weights(client, condition.weights)


async def enter_scene(runtime: Runtime, client: Client, scene: sim.Scene, start: int) -> None:
    """Put the simulated robot in ``scene`` (the trial's, victims moved) at ``start``: a new
    session, a fresh map."""
    await runtime.sessions.select_scene(client, scene, start)


async def recorded_session(recorder: Recorder, before: int | None) -> int:
    """The id of the session the recorder writes after ``before``: the one just started.
    ``StudyDatabaseError`` when it is not written within ``SESSION_WAIT_S``."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + SESSION_WAIT_S
    while True:
        # The bus hands the session's start to the recorder's feed on this loop: let it run,
        # then wait for the writer thread to commit what it heard.
        await asyncio.sleep(0)
        await asyncio.to_thread(recorder.flush, 1.0)
        session_id = recorder.session_id
        if session_id is not None and session_id != before:
            return session_id
        if loop.time() > deadline:
            status = recorder.status()
            raise StudyDatabaseError(
                f"the recorder did not write the trial's session within {SESSION_WAIT_S:g} s "
                f"({status.error or f'{status.pending} events waiting'}); the trial was not "
                "started: fix the database, then start it again"
            )


async def stop_trial(runtime: Runtime, client: Client) -> bool:
    """The trial is over: the console's trial ends (if it still runs: the robot stops, its
    summary is logged) and its session ends now. The console is put in teleop (nothing drives
    itself) and an idle session starts on the same scene with the console's own settings;
    whether it did (not on a robot that is no longer the simulator: the mode stops it)."""
    if runtime.trials.running:
        await runtime.trials.end(client)
    await runtime.commands.set_mode(client, Mode.TELEOP)
    runtime.prompt_policy = None  # the idle session after it: the console's own
    try:
        await runtime.sessions.reset_scene(client)
    except CommandError as error:
        log.warning("the study trial ended, but its session goes on: %s", error)
        return False
    runtime.trials.prepare(time_limit_s=runtime.config.trial_time_limit_s)
    return True
