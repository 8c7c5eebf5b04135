"""The waypoint command through the runtime: the same control authority, e-stop and trial
checks as every command, a refusal in plain words, events the recorder keeps; and the
forward-into-an-obstacle rule on the teleop path."""

from __future__ import annotations

import dataclasses

import pytest

from robot_bridge.types import Action
from server.control import Role
from server.deliberation.decisions import Mode
from server.errors import CommandError, ConsoleError
from server.events import WaypointEnded, WaypointSet
from server.runtime import RuntimeConfig
from tests.server.console_helpers import make_console, run
from tests.server.trial_helpers import heard, until


def test_a_waypoint_is_checked_like_every_command_and_published() -> None:
    console = make_console(mode=Mode.SEMI_AUTO)

    async def main() -> None:
        runtime = console.runtime
        events = heard(runtime)
        await runtime.start()
        await until("the first look", lambda: runtime.controller.belief.pose is not None)
        observer = runtime.connect("obs", Role.OBSERVER, keepalive=False)
        operator = runtime.connect("op", Role.OPERATOR, keepalive=False)
        with pytest.raises(ConsoleError, match="observer"):
            await runtime.waypoints.set(observer, (2, 1))
        with pytest.raises(ConsoleError, match="needs driving control"):
            await runtime.waypoints.set(operator, (2, 1))
        await runtime.commands.take_control(operator)
        with pytest.raises(CommandError, match="not mapped yet") as refused:
            await runtime.waypoints.set(operator, (5, 1))
        assert refused.value.code == "waypoint_refused"
        assert runtime.waypoints.cell is None

        moves = await runtime.waypoints.set(operator, (2, 1))
        assert moves >= 1 and runtime.waypoints.cell == (2, 1)
        assert runtime.snapshot().waypoint == (2, 1)
        await runtime.commands.engage_estop(operator)
        await until("the e-stop ends the waypoint", lambda: runtime.waypoints.cell is None)
        with pytest.raises(ConsoleError, match=r"(?i)e-?stop"):
            await runtime.waypoints.set(operator, (2, 1))
        await runtime.commands.reset_estop(operator)
        await runtime.commands.set_mode(operator, Mode.TELEOP)
        with pytest.raises(CommandError, match="You are driving"):
            await runtime.waypoints.set(operator, (2, 1))
        await until(
            "the end is published", lambda: any(isinstance(e.body, WaypointEnded) for e in events)
        )
        await runtime.close()
        set_ = [e.body for e in events if isinstance(e.body, WaypointSet)]
        ended = [e.body for e in events if isinstance(e.body, WaypointEnded)]
        assert set_ == [WaypointSet((2, 1), moves, operator.label)]
        assert ended == [WaypointEnded((2, 1), "the e-stop was pressed")]

    run(main())


def test_forward_into_the_map_edge_asks_for_a_confirmation_in_teleop() -> None:
    console = make_console(
        mode=Mode.TELEOP, config=dataclasses.replace(RuntimeConfig(), obstacle_confirm_s=30.0)
    )

    async def main() -> None:
        runtime = console.runtime
        await runtime.start()
        operator = runtime.connect("op", Role.OPERATOR, keepalive=False)
        await runtime.commands.take_control(operator)
        for _ in range(2):  # face west, the wall of the course
            moves = runtime.counts["moves"]
            await runtime.commands.teleop(operator, Action.ROTATE_LEFT)
            await until("the turn", lambda m=moves: runtime.counts["moves"] > m)
        await until("the wall is seen", lambda: runtime.ahead().blocked)
        assert runtime.snapshot().ahead == "blocked"
        with pytest.raises(CommandError, match=r"Blocked ahead: .*again within 30 s"):
            await runtime.commands.teleop(operator, Action.FORWARD)
        assert runtime.state.command is None  # nothing queued, the deadman not armed
        assert not runtime.deadman.armed
        await runtime.commands.teleop(operator, Action.FORWARD)  # confirmed
        await until("the move into the wall", lambda: runtime.counts["collisions"] == 1)
        await runtime.close()

    run(main())
