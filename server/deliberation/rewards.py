"""The rewards of the learning controller: PAPER.md's Table I, plus the few the paper leaves out.

The paper's values (Table I as far as its text gives them) are the defaults of the fields
named after them. Ours, each with its reason, fill what a learner on this robot needs:
what a rotation, a slip and a fall are worth, and what asking the operator costs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from robot_bridge.types import Action, MoveResult

__all__ = ["NavigateOutcome", "Rewards"]


@dataclass(frozen=True, slots=True)
class Rewards:
    """Every reward the learners use.

    The paper's (Table I): ``task_complete`` +100 (Root, the whole USAR task done),
    ``exit_explored`` +10 and ``exit_early`` −10 (NUR), ``tag_correct`` +10 and ``tag_wrong``
    −10 (VI), ``move_new_desired`` +15 (NG: into an unvisited cell in the desired direction),
    ``avoid_obstacle`` +10 (NG: turning away from an obstacle ahead, towards D_E),
    ``collision`` −20, ``move_visited`` −1 (NG: into an already visited cell).

    Ours:
        progress: 5 — a move into a new cell the desired way earns 15 + 5 = 20; a move
            the plan did not ask for costs 5 more than it would otherwise (a revisit −6, a
            turn away −5). Only finite things earn: new cells, first avoidances, right tags —
            so no loop of moves can pay, whatever targets the planner switches between.
        stuck: −2 — the wheels slipped on climbable rubble: a step lost, not the robot's
            fault, so milder than a collision; repeated slips hand over to the operator.
        fell: −100 — over a drop: the robot is lost, as bad as the whole task is good.
        human_cost: −3 — each time the robot asks the operator (a prompt): operators'
            attention is the scarce resource of a semi-autonomous robot, so asking must be
            worth it; smaller than a wrong tag (−10) so that asking beats guessing.
        operator_step: −4 — each move the operator makes during a take-over, on top of
            what the move itself earns: driving for the robot costs the operator more than
            a revisit costs the robot (−1), so a take-over pays only where the robot's own
            moves fail.

    "Avoid an obstacle" (+10) is earned by the turn towards the plan's next cell that the
    robot makes when it faces something it may not enter — once per cell and heading, so
    that turning to an obstacle and away again does not pay.
    """

    task_complete: float = 100.0
    exit_explored: float = 10.0
    exit_early: float = -10.0
    tag_correct: float = 10.0
    tag_wrong: float = -10.0
    move_new_desired: float = 15.0
    avoid_obstacle: float = 10.0
    collision: float = -20.0
    move_visited: float = -1.0
    progress: float = 5.0
    stuck: float = -2.0
    fell: float = -100.0
    human_cost: float = -3.0
    operator_step: float = -4.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"reward {f.name} = {value!r} is not a number")
            if not math.isfinite(value):
                raise ValueError(f"reward {f.name} = {value!r} is not finite")

    def navigate(self, outcome: NavigateOutcome) -> float:
        """The reward of one primitive move of Navigate (the robot's or the operator's)."""
        action, result = outcome.action, outcome.result
        if result is MoveResult.FELL:
            return self.fell
        if result in (MoveResult.COLLIDED, MoveResult.BLOCKED):
            return self.collision
        if result is MoveResult.STUCK:
            return self.stuck
        if result is not MoveResult.DONE:
            return 0.0  # stopped by the operator or an e-stop: nobody's move
        if action in (Action.ROTATE_LEFT, Action.ROTATE_RIGHT):
            if not outcome.desired:
                return -self.progress
            return self.avoid_obstacle if (outcome.ahead_blocked and outcome.novel) else 0.0
        if outcome.entered_new:
            return self.move_new_desired + self.progress if outcome.desired else 0.0
        return self.move_visited if outcome.desired else self.move_visited - self.progress


@dataclass(frozen=True, slots=True)
class NavigateOutcome:
    """What one Navigate move did, as the reward needs it.

    ``desired``: the move went the way D_E asked (the planner's next step: forward when the
    next cell is ahead, a turn towards it, backward when it is behind);
    ``ahead_blocked``: the cell ahead was not passable when the move was chosen;
    ``entered_new``: the move took the robot into a cell it had never stood in;
    ``novel``: the robot has not turned away from an obstacle in this cell and heading
    before.
    """

    action: Action
    result: MoveResult
    desired: bool
    ahead_blocked: bool
    entered_new: bool
    novel: bool = True
