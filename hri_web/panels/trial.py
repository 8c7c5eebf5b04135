"""The trial panel of one viser client: the Start button while the trial waits, End while it
runs, and the summary once it ended (with a New trial button).

A console that opens with the robot standing still must say why, where nobody can miss it:
the driving banner (``panels/driving.py``) says WAITING FOR START at the top of the panel,
and the Start button sits right under it; one banner, not two saying the same. Observers
see the banner and the summary, never the buttons (they neither start nor end a trial).
The summary's numbers are the runtime's; the one text from outside (who ended the trial)
goes through ``markdown_text``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import viser

from hri_web.text import markdown_text
from server.events import StateSnapshot
from server.trial import TrialEndReason, TrialState, TrialStatus

__all__ = [
    "TrialCommands",
    "TrialPanel",
    "clock_text",
    "end_reason_text",
    "summary_text",
    "trial_line",
]

_REASONS = {
    TrialEndReason.OPERATOR: "ended by the operator",
    TrialEndReason.EXPERIMENTER: "ended by the experimenter",
    TrialEndReason.TIME_LIMIT: "the time limit was reached",
    TrialEndReason.ROBOT_DONE: "the robot explored what it could and left the scene",
    TrialEndReason.SESSION_CHANGED: "the scene or the robot was switched",
    TrialEndReason.SHUTDOWN: "the console was shut down",
}


def end_reason_text(reason: TrialEndReason | None) -> str:
    """Why a trial ended, in words."""
    return _REASONS.get(reason, "ended") if reason is not None else "ended"


def clock_text(seconds: float) -> str:
    """``mm:ss`` of a trial's whole seconds."""
    minutes, rest = divmod(int(seconds), 60)
    return f"{minutes:02d}:{rest:02d}"


def trial_line(trial: TrialStatus | None) -> str:
    """The Status panel's trial line (markdown): state, clock and time left."""
    if trial is None:
        return ""
    if trial.state is TrialState.WAITING_FOR_START:
        return "Trial: **WAITING FOR START** · 00:00  "
    limit = ""
    if trial.remaining_s is not None and trial.state is TrialState.RUNNING:
        limit = f" · {clock_text(trial.remaining_s)} left"
    state = "running" if trial.state is TrialState.RUNNING else "ended"
    return f"Trial: **{state}** · {clock_text(trial.elapsed_s)}{limit}  "


def summary_text(trial: TrialStatus) -> str:
    """What the trial achieved (markdown; ``ended_by`` escaped)."""
    summary = trial.summary
    if summary is None:
        return ""
    why = end_reason_text(trial.end_reason)
    by = f": {markdown_text(trial.ended_by)}" if trial.ended_by else ""
    coverage = "unknown" if summary.coverage is None else f"{summary.coverage * 100:.1f} %"
    victims = f"{summary.victims_found}"
    if summary.victims_in_scene is not None:
        victims += f" of {summary.victims_in_scene}"
    false_tags = "unknown" if summary.false_tags is None else str(summary.false_tags)
    return "\n".join(
        [
            "### Trial ended",
            f"{why}{by}  ",
            f"Time: **{clock_text(summary.elapsed_s)}** ({summary.elapsed_s:.1f} s)  ",
            f"Coverage: **{coverage}**  ",
            f"Victims found: **{victims}** · false tags: **{false_tags}**  ",
            f"Collisions: **{summary.collisions}** · handovers: **{summary.handovers}**  ",
            f"Moves: {summary.moves} (the operator's: {summary.operator_moves}) · "
            f"prompts: {summary.prompts} · answers: {summary.answers}",
        ]
    )


class TrialCommands(Protocol):
    """What the trial panel asks of its session."""

    def start_trial(self) -> bool: ...
    def end_trial(self) -> bool: ...
    def new_trial(self) -> bool: ...


def _click(action: Callable[[], object]) -> Callable[[Any], None]:
    def callback(_event: Any) -> None:
        action()

    return callback


class TrialPanel:
    """The buttons and the summary (``may_run``: operators, experimenters), placed from
    ``order`` on: viser puts an element without an order after every folder made with one,
    so the panel names its place above the Control folder."""

    def __init__(
        self, gui: viser.GuiApi, commands: TrialCommands, *, may_run: bool, order: float
    ) -> None:
        self.may_run = may_run
        self.start = gui.add_button(
            "Start trial",
            color="green",
            icon=viser.Icon.PLAYER_PLAY,
            hint="the robot may move and the trial clock runs",
            visible=False,
            order=order + 0.01,
        )
        self.start.on_click(_click(commands.start_trial))
        self.end = gui.add_button(
            "End trial",
            color="orange",
            icon=viser.Icon.PLAYER_STOP,
            hint="stop the robot, freeze the counts and show the summary",
            visible=False,
            order=order + 0.02,
        )
        self.end.on_click(_click(commands.end_trial))
        self.summary = gui.add_markdown("", visible=False, order=order + 0.03)
        self.again = gui.add_button(
            "New trial (reset the scene)",
            color="blue",
            hint="the same scene and start, a fresh map; it waits for Start",
            visible=False,
            order=order + 0.04,
        )
        self.again.on_click(_click(commands.new_trial))

    def apply(self, snapshot: StateSnapshot | None) -> None:
        """Show what fits the trial's state (re-sent only on a change)."""
        trial = snapshot.trial if snapshot is not None else None
        state = trial.state if trial is not None else None
        waiting = state is TrialState.WAITING_FOR_START
        ended = state is TrialState.ENDED
        _show(self.start, self.may_run and waiting)
        _show(self.end, self.may_run and state is TrialState.RUNNING)
        text = summary_text(trial) if trial is not None and ended else ""
        if text != self.summary.content:
            self.summary.content = text
        _show(self.summary, bool(text))
        _show(self.again, self.may_run and ended)


def _show(handle: Any, visible: bool) -> None:
    if handle.visible != visible:
        handle.visible = visible
