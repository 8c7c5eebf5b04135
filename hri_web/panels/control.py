"""The control panel of one viser client: take and release control, teleop buttons and
hotkeys, E-STOP, the mode and the exploration weights.

Each control calls a ``Commands`` method, which runs the runtime's own command through the
control authority, e-stop latch and deadman. Observers get the panel with every control
that would command the robot disabled and no hotkeys; they keep the E-STOP (any
authenticated client may stop the robot). Values the panel shows (mode, weights) follow the
console's state; an update that comes from the server (``event.client is None``) is not a
command.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, Protocol

import viser

from server.events import StateSnapshot

__all__ = ["DRIVE_KEYS", "Commands", "ControlPanel"]

DRIVE_KEYS: tuple[tuple[str, str, str], ...] = (
    ("W", "forward", "Forward"),
    ("arrowup", "forward", "Forward"),
    ("S", "backward", "Back"),
    ("arrowdown", "backward", "Back"),
    ("A", "rotate_left", "Turn left"),
    ("arrowleft", "rotate_left", "Turn left"),
    ("D", "rotate_right", "Turn right"),
    ("arrowright", "rotate_right", "Turn right"),
    ("space", "stop", "Stop"),
)
"""Hotkeys of the command palette: ``(key, teleop action, what it does)``."""

_DRIVE_BUTTONS = {"⟲ Left": "rotate_left", "▲ Fwd": "forward", "▼ Back": "backward"}
_DRIVE_BUTTONS["⟳ Right"] = "rotate_right"
MODES = ("teleop", "semi_auto", "autonomous")


class Commands(Protocol):
    """What the control panel asks of its session."""

    def take_control(self) -> bool: ...
    def release_control(self) -> bool: ...
    def hand_back(self) -> bool: ...
    def teleop(self, action: str) -> bool: ...
    def tag(self) -> bool: ...
    def estop(self) -> bool: ...
    def reset_estop(self) -> bool: ...
    def set_mode(self, mode: str) -> bool: ...
    def set_weights(self, w_l: float, w_p: float, w_q: float) -> bool: ...


def _call(action: Callable[[], object]) -> Callable[[Any], None]:
    """A viser callback that runs ``action`` (whose result the GUI does not need)."""

    def callback(_event: Any) -> None:
        action()

    return callback


class ControlPanel:
    """Builds the controls in ``gui``; ``may_drive`` is the role's right to command."""

    def __init__(
        self,
        gui: viser.GuiApi,
        commands: Commands,
        *,
        may_drive: bool,
        mode: str,
        weights: tuple[float, float, float],
    ) -> None:
        self.commands = commands
        self.may_drive = may_drive
        no = None if may_drive else "observers see everything and drive nothing"
        self.estop = gui.add_button(
            "E-STOP", color="red", icon=viser.Icon.HAND_STOP, hint="stop the robot now, latched"
        )
        self.estop.on_click(_call(commands.estop))
        self.reset = gui.add_button(
            "Reset e-stop", color="gray", visible=may_drive, disabled=not may_drive
        )
        self.reset.on_click(_call(commands.reset_estop))
        self.take = gui.add_button("Take control", color="blue", disabled=not may_drive, hint=no)
        self.take.on_click(_call(commands.take_control))
        self.release = gui.add_button("Release control", color="gray", visible=False)
        self.release.on_click(_call(commands.release_control))
        self.hand_back = gui.add_button(
            "Hand back to robot",
            color="teal",
            visible=False,
            hint="the robot drives itself again from where it stands",
        )
        self.hand_back.on_click(_call(commands.hand_back))
        self.drive = gui.add_button_group("Drive", list(_DRIVE_BUTTONS), disabled=True)
        self.drive.on_click(self._drive_button)
        self.stop = gui.add_button("■ Stop (Space)", color="dark", disabled=not may_drive)
        self.stop.on_click(_call(lambda: commands.teleop("stop")))
        self.tag = gui.add_button("Tag victim ahead (T)", color="green", disabled=True, hint=no)
        self.tag.on_click(_call(commands.tag))
        self.keys = gui.add_markdown(
            "Keys: **W/↑** forward · **S/↓** back · **A/←** turn left · **D/→** turn right · "
            "**Space** stop · **T** tag (click the 3-D view first)"
            if may_drive
            else "You are an **observer**: driving controls are disabled."
        )
        self.mode = gui.add_dropdown("Mode", MODES, initial_value=mode, disabled=not may_drive)
        self._shown_mode = mode
        """The console's mode as last shown: the dropdown follows changes of it only."""
        self.mode.on_update(self._mode_changed)
        w_l, w_p, w_q = weights
        self.w_l = gui.add_slider(
            "w_l (terrain)", 0.1, 20.0, 0.1, w_l, disabled=not may_drive, hint="eq. 8"
        )
        self.w_p = gui.add_slider(
            "w_p (neighbours)", 0.1, 20.0, 0.1, w_p, disabled=not may_drive, hint="eq. 9"
        )
        self.w_q = gui.add_slider(
            "w_q (travel)", 0.1, 20.0, 0.1, w_q, disabled=not may_drive, hint="eq. 10"
        )
        for slider in (self.w_l, self.w_p, self.w_q):
            slider.on_update(self._weights_changed)
        self.hotkeys: list[viser.CommandHandle] = []
        if may_drive:
            for key, action, what in DRIVE_KEYS:
                command = gui.add_command(f"{what} ({key})", hotkey=key)  # type: ignore[arg-type]
                command.on_trigger(_call(functools.partial(commands.teleop, action)))
                self.hotkeys.append(command)
            tag = gui.add_command("Tag victim ahead (T)", hotkey="T")
            tag.on_trigger(_call(commands.tag))
            self.hotkeys.append(tag)
        self._you = False
        self._drives = False

    def _drive_button(self, event: Any) -> None:
        action = _DRIVE_BUTTONS.get(str(event.target.value))
        if action is not None and event.client is not None:
            self.commands.teleop(action)

    def _mode_changed(self, event: Any) -> None:
        if event.client is not None and not self.commands.set_mode(str(self.mode.value)):
            self.mode.value = self._shown_mode  # type: ignore[misc]  # refused: show the console's

    def _weights_changed(self, event: Any) -> None:
        if event.client is not None:
            self.commands.set_weights(
                float(self.w_l.value), float(self.w_p.value), float(self.w_q.value)
            )

    def apply(self, snapshot: StateSnapshot, you: bool, *, drives: bool | None = None) -> None:
        """Follow the console's state: who holds control, the mode; the drive buttons are
        on only while this client's keys move the robot (``drives``; ``None``: ``you``)."""
        drives = you if drives is None else drives
        if you != self._you or self.take.visible == you:
            self._you = you
            self.take.visible = not you
            self.release.visible = you and self.may_drive
        takeover = snapshot.operator_driving and snapshot.mode.value != "teleop"
        handing = self.may_drive and takeover and you
        if self.hand_back.visible != handing:
            self.hand_back.visible = handing
        drives = drives and self.may_drive
        if drives != self._drives:
            self._drives = drives
            _set_group_disabled(self.drive, not drives)
            self.tag.disabled = not drives
        # Follow changes of the console's mode, not every state: the render thread would
        # otherwise put back the old mode between viser taking the operator's choice and
        # `_mode_changed` reading it, and the choice would be lost.
        mode = snapshot.mode.value
        if mode != self._shown_mode and mode in MODES:
            self._shown_mode = mode
            if self.mode.value != mode:
                self.mode.value = mode  # type: ignore[misc]

    def apply_weights(self, w_l: float, w_p: float, w_q: float) -> None:
        """Show weights set elsewhere."""
        for slider, value in ((self.w_l, w_l), (self.w_p, w_p), (self.w_q, w_q)):
            if abs(float(slider.value) - value) > 1e-9:
                slider.value = value  # type: ignore[misc]


def _set_group_disabled(group: Any, disabled: bool) -> None:
    """Disable or enable a button group. viser's handle refuses ``disabled = True`` (an
    assert: "button groups cannot be disabled") though its browser side draws the prop, so
    the prop's update is queued as viser does for any other one."""
    queue = getattr(group, "_queue_update", None)
    if queue is not None:
        queue("disabled", disabled)
    else:  # a stand-in GUI (tests)
        group.disabled = disabled
