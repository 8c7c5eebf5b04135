"""The status and session panels of one viser client: text only, re-sent when it changes;
and the alert banner at the top, with the buttons that answer it.

Text that comes from outside (a fault's words, client labels, scene names) goes through
``hri_web.text.markdown_text`` before it reaches viser's markdown.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from typing import Any, Protocol

import viser

from hri_web.panels.driving import banner_of, you_drive
from hri_web.panels.trial import clock_text, trial_line
from hri_web.text import markdown_text
from robot_bridge.types import SensorFrame
from server.events import StateSnapshot

__all__ = [
    "AlertCommands",
    "AlertPanel",
    "SessionPanel",
    "StatusPanel",
    "alert_text",
    "session_text",
    "status_text",
]


def alert_text(snapshot: StateSnapshot | None) -> str:
    """The banner: the robot's faults and what it waits for (markdown; empty when none)."""
    if snapshot is None:
        return ""
    lines = []
    for code, text, latched in snapshot.faults:
        held = "every move is refused until acknowledged" if latched else "shown; teleop may drive"
        lines.append(f"### ⚠ ROBOT FAULT {markdown_text(code)}: {markdown_text(text)}  ")
        lines.append(f"{held}; the controller is paused until acknowledged.  ")
    if snapshot.waiting_for_operator == "reconnect":
        lines.append("### ⚠ ROBOT LINK RECONNECTED: waiting for an operator  ")
        lines.append(
            "Its odometry may have been reset. Keep the map (the robot's pose is taken as it "
            "reports it now) or clear it; nothing moves until then."
        )
    return "\n".join(lines)


def status_text(snapshot: StateSnapshot | None, frame: SensorFrame | None, you: str) -> str:
    """Mode, who drives, bridge and link, wheels, battery, e-stop (markdown; every value
    from outside escaped). It says "you" only while your keys move the robot."""
    if snapshot is None:
        return "Waiting for the robot …"
    holder = markdown_text(snapshot.holder) if snapshot.holder else "nobody"
    if you_drive(snapshot, you):
        holder += " — **you** drive"
    elif snapshot.holder is not None and snapshot.holder == you:
        holder += " (this tab; the robot drives, you answer its prompts)"
    moving = snapshot.moving or (frame is not None and frame.moving)
    battery = "—"
    if frame is not None and frame.battery_mv is not None:
        battery = f"{frame.battery_mv / 1000:.2f} V"
    by = f" (by {markdown_text(snapshot.estop_by)})" if snapshot.estop_by else ""
    estop = f"**LATCHED**{by}" if snapshot.estop else "clear"
    banner = banner_of(snapshot, you)
    driving = f"Driving: **{markdown_text(banner.headline)}**  " if banner else ""
    link = markdown_text(snapshot.link.value)
    return "\n".join(
        [
            trial_line(snapshot.trial),
            driving,
            f"Mode: **{markdown_text(snapshot.mode.value)}**  ",
            f"Control: {holder}  ",
            f"Bridge: {markdown_text(snapshot.driver)} · link **{link}**  ",
            f"Wheels: {'**moving**' if moving else 'stopped'}  ",
            f"Battery: {battery}  ",
            f"E-stop: {estop}",
        ]
    )


def session_text(snapshot: StateSnapshot | None, started: float, name: str) -> str:
    """The trial's clock, victims found, coverage, collisions (markdown; the session's name
    escaped). The clock is the trial's, from Start to End; a snapshot that knows no trial
    (made by hand) shows the time since ``started`` (host monotonic) as the session's."""
    trial = snapshot.trial if snapshot is not None else None
    if trial is not None:
        clock = f"Trial time: **{clock_text(trial.elapsed_s)}**  "
    else:
        clock = f"Session time: **{clock_text(time.monotonic() - started)}**  "
    if snapshot is None:
        return clock
    counts = dict(snapshot.counts)
    done = "  \n**Scene explored: the robot left it.**" if snapshot.done else ""
    # Coverage is ground truth: the simulator knows it, a real robot's console does not.
    coverage = "unknown" if snapshot.coverage is None else f"{snapshot.coverage * 100:.1f} %"
    return "\n".join(
        [
            f"{markdown_text(name)}  " if name else "",
            clock,
            f"Victims found: **{len(snapshot.victims)}**  ",
            f"Coverage: **{coverage}**  ",
            f"Collisions: **{counts.get('collisions', 0)}**  ",
            f"Moves: {counts.get('moves', 0)} · prompts: {counts.get('prompts', 0)} · "
            f"deadman stops: {counts.get('deadman_stops', 0)}{done}",
        ]
    )


class StatusPanel:
    """The status text of one client."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self.view = gui.add_markdown(status_text(None, None, ""))

    def apply(self, snapshot: StateSnapshot | None, frame: SensorFrame | None, you: str) -> None:
        """Re-send the text when it changed."""
        text = status_text(snapshot, frame, you)
        if text != self.view.content:
            self.view.content = text


class SessionPanel:
    """The session text of one client (the trial's clock ticks once a second)."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self.view = gui.add_markdown("Trial time: **00:00**")

    def apply(self, snapshot: StateSnapshot | None, started: float, name: str) -> None:
        """Re-send the text when it changed."""
        text = session_text(snapshot, started, name)
        if text != self.view.content:
            self.view.content = text


class AlertCommands(Protocol):
    """What the alert banner asks of its session."""

    def acknowledge_fault(self) -> bool: ...
    def confirm_reconnect(self, map_choice: str) -> bool: ...


def _click(action: Callable[[], object]) -> Callable[[Any], None]:
    def callback(_event: Any) -> None:
        action()

    return callback


class AlertPanel:
    """The banner at the top of one client, hidden while there is nothing to show; its
    buttons only for a role that may answer (``may_answer``: operators, experimenters)."""

    def __init__(self, gui: viser.GuiApi, commands: AlertCommands, *, may_answer: bool) -> None:
        self.may_answer = may_answer
        self.view = gui.add_markdown("", visible=False)
        self.ack = gui.add_button("Acknowledge fault", color="orange", visible=False)
        self.ack.on_click(_click(commands.acknowledge_fault))
        self.keep = gui.add_button("Reconnect: keep the map", color="blue", visible=False)
        self.keep.on_click(_click(functools.partial(commands.confirm_reconnect, "keep")))
        self.clear = gui.add_button("Reconnect: clear the map", color="gray", visible=False)
        self.clear.on_click(_click(functools.partial(commands.confirm_reconnect, "clear")))

    def apply(self, snapshot: StateSnapshot | None) -> None:
        """Show the banner and its buttons for ``snapshot`` (re-sent only on a change)."""
        text = alert_text(snapshot)
        if text != self.view.content:
            self.view.content = text
        _show(self.view, bool(text))
        faults = snapshot is not None and bool(snapshot.faults)
        reconnect = snapshot is not None and snapshot.waiting_for_operator == "reconnect"
        _show(self.ack, self.may_answer and faults)
        _show(self.keep, self.may_answer and reconnect)
        _show(self.clear, self.may_answer and reconnect)


def _show(handle: Any, visible: bool) -> None:
    if handle.visible != visible:
        handle.visible = visible
