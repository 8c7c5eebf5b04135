"""The control panel's mode dropdown against the render thread, without a browser: a fake
GUI whose handles hold values and callbacks, as viser's do."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

from hri_web.panels.control import ControlPanel
from server.deliberation.decisions import Mode


class FakeHandle:
    def __init__(self, value: Any = None) -> None:
        self.value = value
        self.visible = True
        self.callbacks: list[Any] = []

    def on_click(self, callback: Any) -> None:
        self.callbacks.append(callback)

    on_update = on_trigger = on_click

    def user_sets(self, value: Any) -> None:
        """What viser does with a browser's change: store the value (callbacks come later)."""
        self.value = value

    def run_callbacks(self) -> None:
        for callback in self.callbacks:
            callback(SimpleNamespace(client=object(), target=self))


class FakeGui:
    def __getattr__(self, name: str) -> Any:
        def add(*args: Any, initial_value: Any = None, **kwargs: Any) -> FakeHandle:
            if name == "add_slider":
                return FakeHandle(args[4])
            return FakeHandle(initial_value)

        return add


class FakeCommands:
    def __init__(self, accept: bool = True) -> None:
        self.accept = accept
        self.modes: list[str] = []

    def set_mode(self, mode: str) -> bool:
        self.modes.append(mode)
        return self.accept

    def __getattr__(self, name: str) -> Any:
        return lambda *args: True


def panel(commands: FakeCommands) -> tuple[ControlPanel, FakeHandle]:
    control = ControlPanel(
        FakeGui(),  # type: ignore[arg-type]
        commands,
        may_drive=True,
        mode="semi_auto",
        weights=(1.0, 1.0, 1.0),
    )
    return control, control.mode  # type: ignore[return-value]


def state(mode: str) -> Any:
    return SimpleNamespace(mode=Mode(mode), holder="operator", operator_driving=False)


def test_a_state_drawn_between_the_choice_and_its_callback_does_not_undo_the_choice() -> None:
    commands = FakeCommands()
    control, dropdown = panel(commands)
    dropdown.user_sets("autonomous")
    control.apply(state("semi_auto"), True)  # the render thread, with the mode not yet changed
    dropdown.run_callbacks()
    assert commands.modes == ["autonomous"]
    assert dropdown.value == "autonomous"


def test_the_dropdown_follows_the_consoles_mode_and_a_refusal_puts_it_back() -> None:
    commands = FakeCommands(accept=False)
    control, dropdown = panel(commands)
    control.apply(state("teleop"), True)  # changed elsewhere
    assert dropdown.value == "teleop"
    dropdown.user_sets("autonomous")
    dropdown.run_callbacks()
    assert commands.modes == ["autonomous"]
    assert dropdown.value == "teleop"  # refused: the console's mode again
