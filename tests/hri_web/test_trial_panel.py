"""The viser console's trial panel and trial lines without a browser: a fake GUI whose
handles hold content, visibility and callbacks, as viser's do."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace
from typing import Any

from hri_web.panels.session import session_text, status_text
from hri_web.panels.trial import TrialPanel, summary_text, trial_line
from server.deliberation.decisions import Mode
from server.driving import DrivingState
from server.trial import TrialEndReason, TrialState, TrialStatus, TrialSummary
from tests.hri_web.test_alert_banner import FakeGui


class FakeCommands:
    def __init__(self) -> None:
        self.calls: list[str] = []

    def start_trial(self) -> bool:
        self.calls.append("start")
        return True

    def end_trial(self) -> bool:
        self.calls.append("end")
        return True

    def new_trial(self) -> bool:
        self.calls.append("new")
        return True


SUMMARY = TrialSummary(
    elapsed_s=754.2, coverage=0.873, victims_found=5, victims_in_scene=7, tags=7,
    false_tags=2, collisions=3, handovers=2, moves=412, operator_moves=40, prompts=9,
    answers=8,
)  # fmt: skip
HOSTILE = "op <img src=x onerror=alert(1)> [x](javascript:y)"


def snapshot(trial: TrialStatus | None) -> Any:
    return SimpleNamespace(
        trial=trial, holder=None, moving=False, estop=False, operator_driving=False,
        link=SimpleNamespace(value="connected"), mode=Mode.SEMI_AUTO,
        driver="sim", counts=(), victims=(), coverage=None, done=False,
        driving=DrivingState.ROBOT, estop_by=None, takeover_resolved=False,
    )  # fmt: skip


def test_the_panel_shows_start_then_end_then_the_summary_and_its_buttons_call() -> None:
    commands = FakeCommands()
    panel = TrialPanel(FakeGui(), commands, may_run=True, order=0.5)  # type: ignore[arg-type]
    panel.apply(snapshot(TrialStatus(TrialState.WAITING_FOR_START)))
    assert panel.start.visible and not panel.end.visible and not panel.summary.visible
    panel.start.click()
    panel.apply(snapshot(TrialStatus(TrialState.RUNNING, elapsed_s=3.0, started_at=1.0)))
    assert not panel.start.visible and panel.end.visible
    panel.end.click()
    ended = TrialStatus(
        TrialState.ENDED, elapsed_s=754.2, end_reason=TrialEndReason.OPERATOR,
        ended_by=HOSTILE, summary=SUMMARY,
    )  # fmt: skip
    panel.apply(snapshot(ended))
    assert not panel.end.visible and panel.summary.visible and panel.again.visible
    assert "Trial ended" in panel.summary.content and "12:34" in panel.summary.content
    panel.again.click()
    assert commands.calls == ["start", "end", "new"]


def test_an_observer_sees_the_summary_but_no_button() -> None:
    panel = TrialPanel(FakeGui(), FakeCommands(), may_run=False, order=0.5)  # type: ignore[arg-type]
    panel.apply(snapshot(TrialStatus(TrialState.WAITING_FOR_START)))
    assert not panel.start.visible
    panel.apply(snapshot(TrialStatus(TrialState.RUNNING)))
    assert not panel.end.visible
    panel.apply(snapshot(TrialStatus(TrialState.ENDED, summary=SUMMARY)))
    assert panel.summary.visible and not panel.again.visible


def test_the_summary_says_every_figure_and_escapes_who_ended_it() -> None:
    text = summary_text(
        TrialStatus(
            TrialState.ENDED, end_reason=TrialEndReason.TIME_LIMIT, ended_by=HOSTILE,
            summary=SUMMARY,
        )
    )  # fmt: skip
    for shown in (
        "time limit",
        "Time: **12:34** (754.2 s)",
        "Coverage: **87.3 %**",
        "Victims found: **5 of 7** · false tags: **2**",
        "Collisions: **3** · handovers: **2**",
        "Moves: 412 (the operator's: 40)",
    ):
        assert shown in text, shown
    assert "<img" not in text and "](" not in text
    real_robot = dataclasses.replace(SUMMARY, coverage=None, victims_in_scene=None, false_tags=None)
    text = summary_text(TrialStatus(TrialState.ENDED, summary=real_robot))
    assert "Coverage: **unknown**" in text and "false tags: **unknown**" in text
    assert "Victims found: **5** ·" in text


def test_the_status_and_session_panels_show_the_trials_clock() -> None:
    running = TrialStatus(TrialState.RUNNING, elapsed_s=125.9, time_limit_s=600.0)
    assert trial_line(running) == "Trial: **running** · 02:05 · 07:54 left  "
    waiting = TrialStatus(TrialState.WAITING_FOR_START)
    assert "WAITING FOR START" in status_text(snapshot(waiting), None, "")
    assert "Trial time: **02:05**" in session_text(snapshot(running), 0.0, "")
    frozen = TrialStatus(TrialState.ENDED, elapsed_s=61.0, summary=SUMMARY)
    assert trial_line(frozen) == "Trial: **ended** · 01:01  "
    assert "Trial time: **01:01**" in session_text(snapshot(frozen), 0.0, "")
