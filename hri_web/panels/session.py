"""The status and session panels of one viser client: text only, re-sent when it changes."""

from __future__ import annotations

import time

import viser

from hri_web.text import markdown_text
from robot_bridge.types import SensorFrame
from server.events import StateSnapshot

__all__ = ["SessionPanel", "StatusPanel", "session_text", "status_text"]


def status_text(snapshot: StateSnapshot | None, frame: SensorFrame | None, you: str) -> str:
    """Mode, who drives, bridge and link, wheels, battery, e-stop (markdown; every value
    from outside escaped)."""
    if snapshot is None:
        return "Waiting for the robot …"
    holder = markdown_text(snapshot.holder) if snapshot.holder else "nobody"
    if snapshot.holder is not None and snapshot.holder == you:
        holder += " — **you**"
    moving = snapshot.moving or (frame is not None and frame.moving)
    battery = "—"
    if frame is not None and frame.battery_mv is not None:
        battery = f"{frame.battery_mv / 1000:.2f} V"
    estop = "🟥 **LATCHED**" if snapshot.estop else "clear"
    driving = " (operator drives after a takeover)" if snapshot.operator_driving else ""
    return "\n".join(
        [
            f"Mode: **{markdown_text(snapshot.mode)}**{driving}  ",
            f"Control: {holder}  ",
            f"Bridge: {markdown_text(snapshot.driver)} · link **{markdown_text(snapshot.link)}**  ",
            f"Wheels: {'**moving**' if moving else 'stopped'}  ",
            f"Battery: {battery}  ",
            f"E-stop: {estop}",
        ]
    )


def session_text(snapshot: StateSnapshot | None, started: float, name: str) -> str:
    """Timer, victims found, coverage, collisions (markdown; the session's name escaped)."""
    elapsed = int(time.monotonic() - started)
    minutes, seconds = divmod(elapsed, 60)
    if snapshot is None:
        return f"Session time: {minutes:02d}:{seconds:02d}"
    counts = dict(snapshot.counts)
    done = "  \n**Scene explored: the robot left it.**" if snapshot.done else ""
    return "\n".join(
        [
            f"{markdown_text(name)}  " if name else "",
            f"Session time: **{minutes:02d}:{seconds:02d}**  ",
            f"Victims found: **{len(snapshot.victims)}**  ",
            f"Coverage: **{snapshot.coverage * 100:.1f} %**  ",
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
    """The session text of one client (its timer ticks once a second)."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self.view = gui.add_markdown("Session time: 00:00")

    def apply(self, snapshot: StateSnapshot | None, started: float, name: str) -> None:
        """Re-send the text when it changed."""
        text = session_text(snapshot, started, name)
        if text != self.view.content:
            self.view.content = text
