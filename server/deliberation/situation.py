"""What a learner sees at one decision: the paper's state variables, discretised.

The controller builds one ``Situation`` per decision from the belief map, the pose, the
victim tracker and the current plans; MAXQ reads each subtask's abstract state out of it
(``maxq.hierarchy.TASK_STATES``), flat Q-learning the joint of all of them.

Navigate's state, S(C_1..C_8, D_E, D_xy, L_V/R) in the paper, is summarised as
``(direction, ahead, behind, stuck)``: ``direction`` is where the next cell of the plan lies
relative to the robot's heading (ahead, right, behind, left; or none) — D_E for exploring,
the victim's relative location L_V/R for approaching one; ``ahead`` is C_1 as classified
from D_xy (free and new, free and visited, blocked); ``behind`` is C_5 (free or not);
``stuck`` says the last moves did not succeed.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from robot_bridge.types import Action, Heading, Pose
from server.deliberation.belief import BeliefMap
from server.deliberation.cells import PASSABLE, CellBelief
from server.deliberation.decisions import PromptKind
from server.deliberation.planning import Plan

__all__ = ["Ahead", "NavState", "RelDir", "Situation", "nav_state"]


class RelDir(enum.IntEnum):
    """Where the plan's next cell lies, relative to the robot's heading."""

    AHEAD = 0
    RIGHT = 1
    BEHIND = 2
    LEFT = 3
    NONE = 4


class Ahead(enum.IntEnum):
    """The cell ahead (C_1), as the depth profile classified it."""

    FREE_NEW = 0
    FREE_VISITED = 1
    BLOCKED = 2


@dataclass(frozen=True, slots=True)
class NavState:
    """Navigate's abstract state."""

    direction: RelDir
    ahead: Ahead
    behind_free: bool
    stuck: bool

    def values(self) -> tuple[int, int, int, int]:
        """The values in ``NAVIGATE_STATE`` order."""
        return (int(self.direction), int(self.ahead), int(self.behind_free), int(self.stuck))

    def desired(self, action: Action) -> bool:
        """Whether ``action`` goes the way the plan asks."""
        d = self.direction
        if action is Action.FORWARD:
            return d is RelDir.AHEAD
        # Behind: backing up is the one-step way when the cell behind is free; else the
        # robot turns round (either way) first.
        if action is Action.BACKWARD:
            return d is RelDir.BEHIND and self.behind_free
        if action is Action.ROTATE_LEFT:
            return d is RelDir.LEFT or (d is RelDir.BEHIND and not self.behind_free)
        if action is Action.ROTATE_RIGHT:
            return d is RelDir.RIGHT or (d is RelDir.BEHIND and not self.behind_free)
        return False


def _relative(heading: Heading, target: Heading) -> RelDir:
    return RelDir((int(target) - int(heading)) % 4)


def next_direction(pose: Pose, plan: Plan | None) -> RelDir:
    """Where the plan's next cell (or, for a plan of turns only, the cell it turns to face)
    lies relative to the robot's heading."""
    if plan is None or not plan.actions:
        return RelDir.NONE
    heading = pose.heading
    for action in plan.actions:
        if action is Action.FORWARD:
            return _relative(pose.heading, heading)
        if action is Action.BACKWARD:
            return _relative(pose.heading, heading.right().right())
        heading = heading.left() if action is Action.ROTATE_LEFT else heading.right()
    return _relative(pose.heading, heading)


def nav_state(belief: BeliefMap, pose: Pose, plan: Plan | None, stuck: bool) -> NavState:
    """Navigate's state for following ``plan`` from ``pose``."""
    ax, ay = pose.ahead()
    ahead_belief = belief.category(ax, ay)
    if not PASSABLE[ahead_belief]:
        ahead = Ahead.BLOCKED
    elif ahead_belief in (CellBelief.OPEN_VISITED, CellBelief.CLIMBABLE_VISITED):
        ahead = Ahead.FREE_VISITED
    else:
        ahead = Ahead.FREE_NEW
    bx, by = pose.ahead(-1)
    behind_free = bool(PASSABLE[belief.category(bx, by)])
    return NavState(next_direction(pose, plan), ahead, behind_free, stuck)


@dataclass(frozen=True, slots=True)
class Situation:
    """Every variable any learner may use at one decision.

    ``candidate``: a possible victim is being dealt with; ``adjacent``: the robot stands next
    to it, facing it; ``certainty``: 0 below the dismiss threshold, 1 between, 2 above the tag
    threshold (of its best-view ``p``, or its far ``p`` before that); ``interest_left``: a
    cell of interest can still be reached; ``ambiguous``: the two best exploration regions
    are within ``ambiguity`` of each other; ``explore_nav`` / ``identify_nav``: Navigate's
    state towards the exploration target / the candidate; ``explore_new_target``: the last
    exploration target was reached (or given up) and a new one chosen at this decision.
    ``can_ask``: prompts may go to an operator (semi_auto); ``must_ask``: the rules hand
    this decision to the operator (stuck in semi_auto). ``asks``: the prompt kinds the
    operator is asked at all (a study condition may ask fewer: ``ControllerConfig.ask``);
    ``may_ask`` combines the two. ``ask_direction``: the new target's two best regions are
    a toss-up and the rules hand the direction to the operator
    (``ControllerConfig.ask_direction_on_tie``); ``direction_open``: a direction prompt
    waits for its answer already (parked), so none is asked again.
    """

    candidate: bool
    adjacent: bool
    certainty: int
    interest_left: bool
    ambiguous: bool
    explore_nav: NavState
    identify_nav: NavState
    explore_new_target: bool
    explore_moves: bool
    """The exploration plan has a move to make."""
    identify_moves: bool
    """The plan to face the candidate has a move to make."""
    can_ask: bool
    stuck: bool
    asks: frozenset[PromptKind] = frozenset(PromptKind)
    ask_direction: bool = False
    direction_open: bool = False

    def may_ask(self, kind: PromptKind) -> bool:
        """A prompt of ``kind`` may go to the operator now."""
        return self.can_ask and kind in self.asks

    @property
    def root_kind(self) -> PromptKind:
        """What an HC node at the top asks: about the victim faced, else for a direction
        (``server.deliberation.prompts.prompt_kind``)."""
        return PromptKind.VICTIM if self.adjacent else PromptKind.DIRECTION

    def nav_for(self, identifying: bool) -> NavState:
        """Navigate's state for the parent that called it."""
        return self.identify_nav if identifying else self.explore_nav
