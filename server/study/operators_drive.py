"""How a simulated operator drives and picks directions: nearest-frontier following
(Yamauchi 1997) on its own map of the cells it has seen, with its mistakes.

The operator heads for the nearest cell its map shows unexplored, the way a person
steering by the console's map goes to the nearest gap in it; it never plans into a cell
its map does not show passable. Its mistakes: a command other than the one meant
(``OperatorModel.drive_error``: a turn instead of a drive, a drive into rubble), and cells
it gives up on after ``gives_up_after`` failed moves into them. It is done when its map
shows nothing left it can reach. During a takeover (the robot asked for help) with nothing
left to explore it drives ahead when its map or the front IR shows the way clear, else
turns, to get the robot going again.
"""

from __future__ import annotations

from collections import Counter
from typing import TYPE_CHECKING

import numpy as np

from robot_bridge.types import Action, Pose
from server.deliberation.decisions import PromptResponse
from server.deliberation.frontier import nearest_frontier_plan
from server.deliberation.operator_model import heading_to
from server.deliberation.planning import Plan
from server.study.operators_view import ConsoleView

if TYPE_CHECKING:
    from server.study.operators import OperatorModel

__all__ = ["MOVES", "Driver"]

Cell = tuple[int, int]
MOVES = (Action.FORWARD, Action.BACKWARD, Action.ROTATE_LEFT, Action.ROTATE_RIGHT)
_FAILED = ("blocked", "collided", "stuck")
_CLEAR_MM = 600.0
"""A front IR range above this (mm) reads as open space ahead (a cell is about 0.9 m)."""


class Driver:
    """The operator's hands on the stick: ``next_move`` and ``direction`` from its view."""

    def __init__(self, view: ConsoleView, model: OperatorModel, rng: np.random.Generator) -> None:
        self.view = view
        self.model = model
        self.rng = rng
        self.given_up: set[Cell] = set()
        self._failures: Counter[Cell] = Counter()

    def moved(self, action: str, result: str, start: Pose | None) -> None:
        """The console reported how our move ended: count a failed drive into a cell."""
        if start is None or result not in _FAILED or action not in ("forward", "backward"):
            return
        cell = start.ahead(1 if action == "forward" else -1)
        self._failures[cell] += 1
        if self._failures[cell] >= self.model.gives_up_after:
            self.given_up.add(cell)

    def plan(self) -> Plan | None:
        """The nearest-frontier plan on the operator's own map (a faced cell the sensors
        did not resolve is given up on, and the next one sought)."""
        view = self.view
        assert view.pose is not None
        while True:
            plan = nearest_frontier_plan(view.seen, view.pose, exclude=self.given_up)
            if plan is None or plan.action is not None:
                return plan
            self.given_up.add(plan.target.cell)

    def next_move(self, *, takeover: bool) -> Action | None:
        """The next teleop command; ``None`` when the operator's map shows nothing left it
        can reach (in teleop: it is done)."""
        plan = self.plan()
        if plan is None:
            if not takeover:
                return None
            meant = self._get_moving()
        else:
            assert plan.action is not None
            meant = plan.action
        if self.rng.random() < self.model.drive_error:
            others = [a for a in MOVES if a is not meant]
            return others[int(self.rng.integers(len(others)))]
        return meant

    def _get_moving(self) -> Action:
        view = self.view
        ahead = view.ahead
        if ahead is not None and view.seen_as(ahead).passable:
            return Action.FORWARD
        ir = view.ir_mm
        if len(ir) == 5 and min(ir[0], ir[4]) > _CLEAR_MM:  # front-left and front-right
            return Action.FORWARD
        return Action.ROTATE_RIGHT

    def direction(self) -> PromptResponse:
        """A direction prompt's answer: towards the nearest unexplored cell on the
        operator's map (the heading it faces, if it sees none)."""
        pose = self.view.pose
        assert pose is not None
        plan = self.plan()
        return heading_to(pose, None if plan is None else plan.target.cell)
