"""Roles, driving control, the e-stop latch and the deadman's timing, without I/O."""

from __future__ import annotations

import pytest

from server.control import Client, ControlAuthority, Deadman, EStopLatch, Role
from server.errors import CommandError, ControlError, NotPermittedError


def test_one_holder_and_only_the_experimenter_takes_from_another() -> None:
    control = ControlAuthority()
    alice, bob = Client("alice", Role.OPERATOR), Client("bob", Role.OPERATOR)
    boss, eve = Client("boss", Role.EXPERIMENTER), Client("eve", Role.OBSERVER)
    assert control.take(alice) is None
    with pytest.raises(ControlError, match="held by alice"):
        control.take(bob)
    with pytest.raises(NotPermittedError, match="observer"):
        control.take(eve)
    assert control.take(boss) is alice
    with pytest.raises(ControlError, match="held by boss"):
        control.release(alice)
    control.release(boss)
    assert control.holder is None
    control.take(bob)
    assert control.drop(alice) is False and control.drop(bob) is True


def test_the_estop_is_set_by_anyone_and_reset_by_operators_only() -> None:
    latch = EStopLatch()
    watcher, operator = Client("w", Role.OBSERVER), Client("o", Role.OPERATOR)
    assert latch.engage(watcher) is True and latch.engage(operator) is False
    with pytest.raises(CommandError, match="presses Reset e-stop") as refused:
        latch.require_clear("teleop forward")
    assert refused.value.code == "estopped"
    with pytest.raises(NotPermittedError):
        latch.reset(watcher)
    assert latch.reset(operator) is True and not latch.latched
    latch.require_clear("teleop forward")


def test_the_deadman_is_overdue_after_the_timeout_of_silence_or_at_once_on_disconnect() -> None:
    now = [100.0]
    deadman = Deadman(0.5, clock=lambda: now[0])
    driver = Client("d", Role.OPERATOR, last_heard=100.0)
    assert not deadman.overdue()  # not armed
    deadman.arm(driver)
    now[0] = 100.49
    assert not deadman.overdue()
    now[0] = 100.5
    assert deadman.overdue()
    driver.last_heard = 100.5
    assert not deadman.overdue()
    driver.connected = False
    assert deadman.overdue()
    assert deadman.disarm() is driver and not deadman.armed


def test_a_viser_client_is_alive_while_connected() -> None:
    now = [0.0]
    deadman = Deadman(0.5, clock=lambda: now[0])
    gui = Client("viser", Role.OPERATOR, keepalive=False)
    deadman.arm(gui)
    now[0] = 60.0
    assert not deadman.overdue()
    gui.connected = False
    assert deadman.overdue()
