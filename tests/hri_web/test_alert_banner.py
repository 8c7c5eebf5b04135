"""The viser console's alert banner without a browser: a fake GUI whose handles hold
content, visibility and callbacks, as viser's do."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

from hri_web.panels.session import AlertPanel, alert_text


class FakeHandle:
    def __init__(self, content: str = "", visible: bool = True) -> None:
        self.content = content
        self.visible = visible
        self.callbacks: list[Any] = []

    def on_click(self, callback: Any) -> None:
        self.callbacks.append(callback)

    def click(self) -> None:
        for callback in self.callbacks:
            callback(SimpleNamespace(client=object(), target=self))


class FakeGui:
    def add_html(self, content: str, **options: Any) -> FakeHandle:
        return FakeHandle(content, options.get("visible", True))

    def add_markdown(self, content: str, **options: Any) -> FakeHandle:
        return FakeHandle(content, options.get("visible", True))

    def add_button(self, label: str, **options: Any) -> FakeHandle:
        return FakeHandle(label, options.get("visible", True))


class FakeCommands:
    def __init__(self) -> None:
        self.calls: list[tuple[str, ...]] = []

    def acknowledge_fault(self) -> bool:
        self.calls.append(("ack",))
        return True

    def confirm_reconnect(self, map_choice: str) -> bool:
        self.calls.append(("reconnect", map_choice))
        return True


def state(faults: tuple[tuple[str, str, bool], ...] = (), waiting: str | None = None) -> Any:
    return SimpleNamespace(faults=faults, waiting_for_operator=waiting)


def test_a_fault_shows_a_banner_with_its_code_and_the_robots_text_escaped() -> None:
    text = alert_text(
        state((("MOTOR", "<img src=x onerror=alert(1)> **[x](javascript:y)**", True),))
    )
    assert "⚠ ROBOT FAULT MOTOR" in text
    assert "<img" not in text and "&lt;img" in text
    assert "\\*\\*\\[x\\]\\(javascript\\:y\\)\\*\\*" in text
    assert "refused until acknowledged" in text


def test_the_buttons_appear_for_what_is_due_and_only_for_those_who_may_answer() -> None:
    commands = FakeCommands()
    panel = AlertPanel(FakeGui(), commands, may_answer=True)  # type: ignore[arg-type]
    panel.apply(state())
    assert not panel.view.visible and not panel.ack.visible and not panel.keep.visible
    panel.apply(state((("LOW_BATTERY", "11.1 V", True),)))
    assert panel.view.visible and panel.ack.visible and not panel.keep.visible
    panel.ack.click()
    panel.apply(state(waiting="reconnect"))
    assert "RECONNECTED" in panel.view.content
    assert not panel.ack.visible and panel.keep.visible and panel.clear.visible
    panel.clear.click()
    assert commands.calls == [("ack",), ("reconnect", "clear")]
    observer = AlertPanel(FakeGui(), FakeCommands(), may_answer=False)  # type: ignore[arg-type]
    observer.apply(state((("MOTOR", "stalled", True),), "reconnect"))
    assert observer.view.visible and "MOTOR" in observer.view.content
    assert not (observer.ack.visible or observer.keep.visible or observer.clear.visible)
