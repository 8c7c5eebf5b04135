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
        progress: 5 — every completed move earns +5 when it is the planner's next step
            towards the target and −5 when it is not (potential-based shaping on the plan's
            length, Ng et al. 1999: along any loop back to the same place the steps away
            outnumber or equal the steps towards, so no loop pays and the optimal policy is
            unchanged). Added to the paper's events: into a new cell the desired way
            15 + 5 = 20, a revisit the desired way −1 + 5 = 4, a revisit another way −6.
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
    robot makes when it has just arrived in a cell and faces something it may not enter;
    only then, so that turning to an obstacle and away again does not pay.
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
        shaping = self.progress if outcome.desired else -self.progress
        if action in (Action.ROTATE_LEFT, Action.ROTATE_RIGHT):
            avoid = outcome.desired and outcome.ahead_blocked and outcome.after_translation
            return shaping + (self.avoid_obstacle if avoid else 0.0)
        if outcome.entered_new:
            return shaping + (self.move_new_desired if outcome.desired else 0.0)
        return shaping + self.move_visited


@dataclass(frozen=True, slots=True)
class NavigateOutcome:
    """What one Navigate move did, as the reward needs it.

    ``desired``: the move went the way D_E asked (the planner's next step: forward when the
    next cell is ahead, a turn towards it, backward when it is behind);
    ``ahead_blocked``: the cell ahead was not passable when the move was chosen;
    ``entered_new``: the move took the robot into a cell it had never stood in;
    ``after_translation``: the move before this one took the robot into its cell.
    """

    action: Action
    result: MoveResult
    desired: bool
    ahead_blocked: bool
    entered_new: bool
    after_translation: bool = False
