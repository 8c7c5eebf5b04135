"""The driving banner of one viser tab: who drives the robot now, in colour, at the top.

One state (``server.driving``, the state's ``driving``), said the same way in every tab and
on the teleop page: ROBOT DRIVING (semi_auto / autonomous), YOU ARE DRIVING, <name> IS
DRIVING, NOBODY IS DRIVING, E-STOPPED (by whom), WAITING FOR START, TRIAL ENDED. While
the e-stop is latched the banner is red and spans the panel, in every tab, the one that
pressed it or not. The banner sits first in the panel (``order``), above the prompt.

viser shows ``add_html`` as ``innerHTML``: the one text from outside (a client's name) is
escaped with ``html.escape``; no emoji or symbol that Debian's fonts lack is used.
"""

from __future__ import annotations

import html
from dataclasses import dataclass

import viser

from server.deliberation.decisions import Mode
from server.driving import DrivingState
from server.events import StateSnapshot

__all__ = ["DRIVING_ORDER", "Banner", "DrivingBanner", "banner_html", "banner_of", "you_drive"]

DRIVING_ORDER = -200.0
"""The banner's place: before every other element (the prompt's is -100)."""

_STYLE = (
    '<div role="status" data-driving="{state}" style="background:{bg};color:{fg};'
    "padding:10px 12px;border-radius:6px;font-weight:700;font-size:1.15em;"
    'line-height:1.35;width:100%;box-sizing:border-box;{extra}">{headline}<br>'
    '<span style="font-weight:400;font-size:0.82em">{detail}</span></div>'
)
_COLOURS = {
    "red": ("#c62828", "#fff", "border:3px solid #7f0000"),
    "green": ("#2e7d32", "#fff", ""),
    "orange": ("#ef6c00", "#fff", ""),
    "amber": ("#f9a825", "#1d2329", ""),
    "blue": ("#1565c0", "#fff", ""),
    "teal": ("#00695c", "#fff", ""),
    "gray": ("#546e7a", "#fff", ""),
}
_MODE_WORDS = {Mode.SEMI_AUTO: "semi_auto", Mode.AUTONOMOUS: "autonomous", Mode.TELEOP: "teleop"}


@dataclass(frozen=True, slots=True)
class Banner:
    """What the banner says: its headline, a line of detail, its colour."""

    headline: str
    detail: str
    colour: str
    state: str


def you_drive(snapshot: StateSnapshot | None, you: str) -> bool:
    """Whether the keys of the client ``you`` move the robot now."""
    return (
        snapshot is not None
        and snapshot.driving is DrivingState.OPERATOR
        and snapshot.holder is not None
        and snapshot.holder == you
    )


def banner_of(snapshot: StateSnapshot | None, you: str) -> Banner | None:
    """The banner for ``snapshot`` as the client ``you`` sees it (``None``: no state yet).
    Plain text: ``banner_html`` escapes it."""
    if snapshot is None:
        return None
    state = snapshot.driving
    takeover = snapshot.operator_driving and snapshot.mode is not Mode.TELEOP
    if state is DrivingState.ESTOPPED:
        by = f" by {snapshot.estop_by}" if snapshot.estop_by else ""
        return Banner(
            f"E-STOPPED{by}",
            "Nothing moves; every drive control is off until an operator or the "
            "experimenter presses Reset e-stop.",
            "red",
            state.value,
        )
    if state is DrivingState.WAITING_FOR_START:
        return Banner(
            "WAITING FOR START",
            "The robot does not move and the trial clock does not run until an operator or "
            "the experimenter presses Start trial.",
            "blue",
            state.value,
        )
    if state is DrivingState.TRIAL_ENDED:
        return Banner(
            "TRIAL ENDED",
            "The robot stands still; a new trial starts it again.",
            "gray",
            state.value,
        )
    if state is DrivingState.OPERATOR:
        if snapshot.holder is not None and snapshot.holder == you:
            if not takeover:
                detail = "Teleop: your keys and buttons move the robot."
            elif snapshot.takeover_resolved:
                detail = (
                    "Take-over: your move went through. Press Hand back to robot when the "
                    "robot may go on."
                )
            else:
                detail = "Take-over: you drive until you press Hand back to robot."
            return Banner("YOU ARE DRIVING", detail, "green", state.value)
        name = snapshot.holder or "an operator"
        return Banner(
            f"{name.upper()} IS DRIVING",
            "Your keys are refused while they drive"
            + (" (after a take-over)." if takeover else "."),
            "orange",
            state.value,
        )
    if state is DrivingState.NOBODY:
        detail = (
            "A take-over waits for its driver: press Take control to drive, or hand back to "
            "the robot."
            if takeover
            else "Teleop mode: press Take control to drive."
        )
        return Banner("NOBODY IS DRIVING", detail, "amber", state.value)
    mode = _MODE_WORDS.get(snapshot.mode, snapshot.mode.value)
    detail = (
        "The robot drives itself and asks you when it needs you; your keys are refused."
        if snapshot.mode is Mode.SEMI_AUTO
        else "The robot drives itself and asks nothing; your keys are refused."
    )
    return Banner(f"ROBOT DRIVING ({mode})", detail, "teal", state.value)


def banner_html(banner: Banner | None) -> str:
    """The banner as viser's HTML (every word escaped)."""
    if banner is None:
        return ""
    bg, fg, extra = _COLOURS[banner.colour]
    return _STYLE.format(
        state=html.escape(banner.state),
        bg=bg,
        fg=fg,
        extra=extra,
        headline=html.escape(banner.headline),
        detail=html.escape(banner.detail),
    )


class DrivingBanner:
    """The banner of one tab, re-sent only when it changes."""

    def __init__(
        self, gui: viser.GuiApi, *, order: float = DRIVING_ORDER, shown: bool = True
    ) -> None:
        self.shown = shown
        """False in a view-only tab: the page around it shows who drives, as it sees it."""
        self.view = gui.add_html("", order=order, visible=False)

    def apply(self, snapshot: StateSnapshot | None, you: str) -> None:
        """Show who drives for ``snapshot`` as the client ``you`` sees it."""
        if not self.shown:
            return
        text = banner_html(banner_of(snapshot, you))
        if text != self.view.content:
            self.view.content = text
        if self.view.visible != bool(text):
            self.view.visible = bool(text)
