"""The session's trial (``runtime.trials``): waiting for Start, running, ended.

Until an operator or the experimenter presses Start the robot senses but does not move: the
loop asks the controller nothing and teleop is refused with a reason in plain words; stops
and the e-stop always work. Start sets the trial clock going; End (an operator's or the
experimenter's), the time limit, the controller leaving the scene, a switch of session or a
shutdown ends it: the robot is stopped, the open prompt withdrawn, the counts frozen in a
``TrialSummary`` that goes out with ``TrialEnded``. Observers neither start nor end a trial.
An operator needs no driving control for either: in semi_auto nobody holds it, and the one
who is ready is the one who presses Start.

The moment a trial stops taking moves is the moment End was pressed (or the limit reached),
not the moment the loop's turn lets go of the lock: ``moving_allowed`` turns false at
once, and a move under way is stopped, so nothing starts after End.
"""

from __future__ import annotations

import contextlib
from typing import TYPE_CHECKING

from robot_bridge.errors import BridgeError
from server.control import Client, Role, require_not_observer
from server.errors import CommandError
from server.runtime.snapshot import coverage_of
from server.trial import TrialEndReason, TrialState, TrialStatus, TrialSummary
from server.trial_events import TrialEnded, TrialStarted

if TYPE_CHECKING:
    from server.runtime.runtime import Runtime

__all__ = ["AUTOSTART", "TrialDesk"]

AUTOSTART = "autostart"
"""Who started a trial that ``serve --autostart`` started."""


class TrialDesk:
    """The trial of the session now (see the module's docstring)."""

    def __init__(self, runtime: Runtime) -> None:
        self._rt = runtime
        self.time_limit_s: float | None = runtime.config.trial_time_limit_s
        """The limit of the next trial to start (``prepare`` sets another)."""
        self._reset()

    def _reset(self) -> None:
        self.state = TrialState.WAITING_FOR_START
        self.started_at: float | None = None
        self.ended_at: float | None = None
        self.started_by: str | None = None
        self.ended_by: str | None = None
        self.end_reason: TrialEndReason | None = None
        self.summary: TrialSummary | None = None
        self.handovers = 0
        self.limit_s: float | None = None
        """The limit of the trial that runs (or ran)."""
        self._ending = False

    # -- what the others ask ----------------------------------------------------------------------
    @property
    def running(self) -> bool:
        """Whether the trial runs (End pressed counts as over, before it is written down)."""
        return self.state is TrialState.RUNNING and not self._ending

    @property
    def ended(self) -> bool:
        """Whether the trial has ended (the robot stays still until a new session)."""
        return self.state is TrialState.ENDED

    @property
    def moving_allowed(self) -> bool:
        """Whether the robot may start a move now: the trial runs and its time is not up."""
        return self.running and not self._time_up()

    def elapsed_s(self) -> float:
        """Trial time: 0 before Start, counting while it runs (at most its limit), frozen
        once it ended."""
        if self.started_at is None:
            return 0.0
        end = self.ended_at if self.ended_at is not None else self._rt.clock()
        elapsed = max(0.0, end - self.started_at)
        return elapsed if self.limit_s is None else min(elapsed, self.limit_s)

    def status(self) -> TrialStatus:
        """The trial as the state shows it."""
        return TrialStatus(
            state=self.state,
            elapsed_s=self.elapsed_s(),
            started_at=self.started_at,
            ended_at=self.ended_at,
            time_limit_s=self.limit_s if self.started_at is not None else self.time_limit_s,
            started_by=self.started_by,
            ended_by=self.ended_by,
            end_reason=self.end_reason,
            handovers=self.handovers,
            summary=self.summary,
        )

    def require_moving_allowed(self, what: str) -> None:
        """Raise, in plain words, unless the trial runs (``what``: the command refused)."""
        if self.moving_allowed:
            return
        if self.state is TrialState.WAITING_FOR_START:
            raise CommandError(
                f"{what} refused: the trial has not started yet; press Start to begin the trial",
                code="waiting_for_start",
            )
        raise CommandError(
            f"{what} refused: the trial has ended ({self._why_ended()}); the robot moves "
            "again in a new trial: reset the scene or choose another",
            code="trial_ended",
        )

    def count_handover(self) -> None:
        """The operator took the driving from the robot (counted while the trial runs)."""
        if self.running:
            self.handovers += 1

    # -- Start and End --------------------------------------------------------------------------
    def prepare(self, *, time_limit_s: float | None) -> None:
        """Set the next trial's time limit (``None``: none; a study's condition has its
        own); refused once the trial started."""
        if self.state is not TrialState.WAITING_FOR_START:
            raise CommandError(
                "the time limit is set before Start: this trial has started already",
                code="trial_started",
            )
        if time_limit_s is not None and not 0 < time_limit_s < float("inf"):
            raise ValueError(
                f"trial time limit {time_limit_s!r} s: give a positive number of seconds, or "
                "None for no limit"
            )
        self.time_limit_s = time_limit_s

    async def start(self, client: Client | None) -> TrialStatus:
        """Start the trial (``client`` ``None``: ``serve --autostart``). Refused for an
        observer, while the e-stop is latched, and unless it waits for Start."""
        rt = self._rt
        by = AUTOSTART if client is None else client.label
        if client is not None:
            _require_may_run_trials(client, "start")
        if self.state is TrialState.RUNNING:
            raise CommandError(
                f"start_trial refused: the trial is running already (started by "
                f"{self.started_by}, {self.elapsed_s():.0f} s ago); end_trial ends it",
                code="trial_running",
            )
        if self.state is TrialState.ENDED:
            raise CommandError(
                f"start_trial refused: this session's trial has ended ({self._why_ended()}); "
                "a new trial needs a new session: reset the scene or choose another",
                code="trial_ended",
            )
        rt.estop.require_clear("start_trial")
        self.state = TrialState.RUNNING
        self.started_at = rt.clock()
        self.started_by = by
        self.limit_s = self.time_limit_s
        started = await rt.bus.publish(TrialStarted(by, rt.mode, self.limit_s))
        self.started_at = started.time  # the log's trial_started is where the clock starts
        await rt.publish_snapshot()  # every viewer sees it run now, not at the next tick
        rt.wake()
        return self.status()

    async def end(self, client: Client) -> TrialSummary:
        """End the running trial now (an operator or the experimenter): the robot stops, the
        counts are frozen; the summary."""
        _require_may_run_trials(client, "end")
        if self.state is TrialState.WAITING_FOR_START:
            raise CommandError(
                "end_trial refused: the trial has not started; it waits for start_trial",
                code="trial_not_started",
            )
        if not self.running:
            raise CommandError(
                f"end_trial refused: the trial has ended already ({self._why_ended()})",
                code="trial_ended",
            )
        reason = (
            TrialEndReason.EXPERIMENTER
            if client.role is Role.EXPERIMENTER
            else TrialEndReason.OPERATOR
        )
        summary = await self._end_now(reason, client.label, self._rt.clock())
        assert summary is not None
        return summary

    async def check_time_limit(self) -> None:
        """End the trial if its time is up (the loop and the watch ask at every turn)."""
        if self.running and self._time_up():
            assert self.started_at is not None and self.limit_s is not None
            await self._end_now(TrialEndReason.TIME_LIMIT, None, self.started_at + self.limit_s)

    async def _end_now(
        self, reason: TrialEndReason, by: str | None, at: float
    ) -> TrialSummary | None:
        rt = self._rt
        self._ending = True  # no move starts from here on
        with contextlib.suppress(BridgeError):
            await rt.bridge.stop()  # a move under way stops now, not when the turn ends
        async with rt.lock:
            return await self.finish(reason, by, at=at)

    async def finish(
        self, reason: TrialEndReason, by: str | None = None, *, at: float | None = None
    ) -> TrialSummary | None:
        """End the trial if it runs (the caller holds the runtime's lock, or the loop is
        over): stop, withdraw the open prompt, freeze and publish. ``None`` if it did not
        run."""
        rt = self._rt
        if self.state is not TrialState.RUNNING:
            return None
        self._ending = True
        self.ended_at = rt.clock() if at is None else at
        self.state = TrialState.ENDED
        self.ended_by, self.end_reason = by, reason
        await rt.hold_stop()
        await rt.close_prompt(None, "withdrawn: the trial ended")
        self.summary = self._summarize()
        await rt.bus.publish(TrialEnded(reason, by, self.summary))
        await rt.publish_snapshot()
        return self.summary

    def new_session(self) -> None:
        """A new session: its trial waits for Start (even after ``--autostart``)."""
        self._reset()

    # -- inside -----------------------------------------------------------------------------------
    def _time_up(self) -> bool:
        if self.started_at is None or self.limit_s is None:
            return False
        return self._rt.clock() - self.started_at >= self.limit_s

    def _why_ended(self) -> str:
        reason = self.end_reason.value if self.end_reason else "?"
        return f"{reason}, by {self.ended_by}" if self.ended_by else reason

    def _summarize(self) -> TrialSummary:
        rt = self._rt
        counts = rt.state.counts
        tags = list(rt.controller.tagged)
        scene = rt.scene  # ground truth: a real robot's victims are not known
        if scene is None:
            found, in_scene, false_tags = len({t.cell for t in tags}), None, None
        else:
            truth = set(scene.victims)
            found = len({t.cell for t in tags} & truth)
            in_scene, false_tags = len(truth), sum(t.cell not in truth for t in tags)
        return TrialSummary(
            elapsed_s=round(self.elapsed_s(), 3),
            coverage=coverage_of(rt),
            victims_found=found,
            victims_in_scene=in_scene,
            tags=len(tags),
            false_tags=false_tags,
            collisions=counts["collisions"],
            handovers=self.handovers,
            moves=counts["moves"],
            operator_moves=counts["operator_moves"],
            prompts=counts["prompts"],
            answers=counts["answers"],
        )


def _require_may_run_trials(client: Client, what: str) -> None:
    require_not_observer(
        client,
        f"{what} a trial; an operator or the experimenter does",
        code="observer_cannot_run_trials",
    )
