"""What ``maxq-paper`` reads at one decision, which children its rules allow, and what a
Navigate move earned by the paper's Table I.

``PaperView`` is what the agent needs of the controller it serves (a ``Controller`` is
one): the belief map, the pose, the exploration state (the operator's weights and a
direction the operator chose) and the victim candidate being dealt with. ``read`` turns it
and the controller's ``Situation`` (only its victim, asking and stuck fields) into every
task's abstract state. The exploration plan the controller's picker would make is not used:
``PaperPicker`` makes none, and only answers the exit check.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from robot_bridge.types import Action, Heading, Pose
from server.deliberation.belief import BeliefMap
from server.deliberation.cells import PASSABLE
from server.deliberation.decisions import PromptKind
from server.deliberation.exploration import ExplorationCoefficients
from server.deliberation.frontier import nearest_frontier_plan
from server.deliberation.maxq.hierarchy import Node, Primitive, Task
from server.deliberation.maxq_paper.state import (
    IDENTIFY_SPACE,
    NUR_SPACE,
    ROOT_SPACE,
    NavigateState,
    exploration_direction,
    navigate_state,
    relative,
    victim_direction,
)
from server.deliberation.planning import Plan
from server.deliberation.rewards import Rewards
from server.deliberation.situation import Situation
from server.deliberation.targeting import ExplorationState
from server.deliberation.tracker import Candidate

__all__ = ["PaperPicker", "PaperView", "Reading", "allowed_children", "move_reward", "read"]

Cell = tuple[int, int]
_MOVES = (Primitive.FORWARD, Primitive.BACKWARD, Primitive.ROTATE_LEFT, Primitive.ROTATE_RIGHT)
AMBIGUITY = 0.05
"""Two best region utilities within this share of each other are a toss-up (as the
``DirectionPicker``'s default)."""


class _Victims(Protocol):
    candidate: Candidate | None


class PaperView(Protocol):
    """What the agent reads of the controller it serves."""

    @property
    def belief(self) -> BeliefMap: ...

    @property
    def pose(self) -> Pose | None: ...

    @property
    def exploration(self) -> ExplorationState: ...

    @property
    def victims(self) -> _Victims: ...


@dataclass(frozen=True, slots=True)
class Reading:
    """One decision's reading: the situation, D_E (world heading, ``None``: nothing left),
    the toss-up flag, Navigate's state towards D_E and towards the candidate, and the
    candidate's cell."""

    s: Situation
    pose: Pose
    direction: Heading | None
    interest_left: bool
    ambiguous: bool
    explore_nav: NavigateState | None
    identify_nav: NavigateState | None
    candidate: Cell | None
    ahead_passable: bool
    behind_passable: bool
    exit_refused: bool = False
    """Training refused the last exit and the robot has not moved since: not again."""

    def states(self, identifying: bool) -> dict[Task, int]:
        """Every task's state index; Navigate's for the purpose at hand (0 if none)."""
        nav = self.identify_nav if identifying else self.explore_nav
        s = self.s
        return {
            Task.ROOT: ROOT_SPACE.index((int(s.candidate), int(self.interest_left))),
            Task.EXPLORE: NUR_SPACE.index((int(self.interest_left), int(self.ambiguous))),
            Task.IDENTIFY: IDENTIFY_SPACE.index((s.certainty, int(s.adjacent))),
            Task.NAVIGATE: 0 if nav is None else nav.index,
        }


def read(
    view: PaperView,
    s: Situation,
    *,
    coefficients: ExplorationCoefficients,
    operator_direction: Heading | None,
    excluded: np.ndarray | None,
) -> Reading:
    """The reading at the view's pose (``operator_direction``: the operator's D_E, if one
    is being followed)."""
    pose = view.pose
    assert pose is not None, "maxq-paper chooses only once the controller has a pose"
    belief = view.belief
    utility, left = exploration_direction(
        belief.grid,
        pose,
        weights=view.exploration.weights,
        coefficients=coefficients,
        excluded=excluded,
    )
    direction = utility.direction if left else None
    if left and operator_direction is not None:
        direction = operator_direction
    best = sorted(utility.utilities.values(), reverse=True)
    ambiguous = left and best[0] > 0 and best[1] >= best[0] * (1 - AMBIGUITY)
    cand = view.victims.candidate if s.candidate else None
    explore_nav = None
    if direction is not None:
        explore_nav = navigate_state(belief, pose, relative(pose.heading, direction))
    identify_nav = None
    if cand is not None:
        identify_nav = navigate_state(belief, pose, victim_direction(pose, cand.cell))
    return Reading(
        s=s,
        pose=pose,
        direction=direction,
        interest_left=left,
        ambiguous=bool(ambiguous),
        explore_nav=explore_nav,
        identify_nav=identify_nav,
        candidate=None if cand is None else cand.cell,
        ahead_passable=bool(PASSABLE[belief.category(*pose.ahead())]),
        behind_passable=bool(PASSABLE[belief.category(*pose.ahead(-1))]),
    )


def allowed_children(
    task: Task, r: Reading, identifying: bool, *, shield: bool
) -> tuple[Node, ...]:
    """The children the rules allow ``task`` now, in ``CHILDREN`` order.

    Rules, not learned (the paper's own, or what a subtask needs to start): VI only with a
    candidate to deal with, Tag only facing one whose ``p`` is above the tag threshold, the
    operator asked about a victim only in the uncertain band and for a direction only on a
    toss-up, Navigate only with a direction to go, no exit again right after training
    refused one while there is a direction to go (nor ever then with the ``shield`` on), and
    the operator drives (level-3 HC)
    when the robot is stuck. ``shield`` (evaluation, console) keeps forward and backward to
    cells the map shows passable. Root's choice of NUR or VI is learned.
    """
    s = r.s
    out: list[Node] = []
    if task is Task.ROOT:
        out.append(Task.EXPLORE)
        if s.candidate and allowed_children(Task.IDENTIFY, r, True, shield=shield):
            out.append(Task.IDENTIFY)
        toss_up = r.ambiguous and not s.candidate and not s.direction_open
        victim = s.candidate and s.adjacent and s.certainty == 1
        if s.may_ask(s.root_kind) and (toss_up or victim):
            out.append(Task.HUMAN_ROOT)
    elif task is Task.EXPLORE:
        # Deployment (``shield``) exits only when nothing is left, as the shield keeps the
        # moves: NUR's choice to give up is learned in training (an early exit: −10).
        refused = r.exit_refused or shield
        if not (refused and r.direction is not None):
            out.append(Primitive.EXIT)
        if r.direction is not None:
            out.append(Task.NAVIGATE)
        if (
            s.may_ask(PromptKind.DIRECTION)
            and r.ambiguous
            and not s.direction_open
            and not s.candidate
        ):
            out.append(Task.HUMAN_EXPLORE)
    elif task is Task.IDENTIFY:
        if s.candidate and s.adjacent and s.certainty == 2:
            out.append(Primitive.TAG)
        if s.candidate and not s.adjacent and r.identify_nav is not None:
            out.append(Task.NAVIGATE)
        if s.may_ask(PromptKind.VICTIM) and s.adjacent and s.certainty == 1:
            out.append(Task.HUMAN_IDENTIFY)
    elif task is Task.NAVIGATE:
        if s.may_ask(PromptKind.TAKEOVER) and s.stuck:
            return (Task.HUMAN_NAVIGATE,)
        for move in _MOVES:
            if shield and move is Primitive.FORWARD and not r.ahead_passable:
                continue
            if shield and move is Primitive.BACKWARD and not r.behind_passable:
                continue
            out.append(move)
    return tuple(out)


@dataclass(frozen=True, slots=True)
class MoveRecord:
    """A Navigate move as chosen: what its reward needs to know afterwards."""

    action: Action
    before: Pose
    target: Cell
    """The cell a forward or backward move tries to enter (the robot's own for a turn)."""
    target_visits: int
    desired: Heading | None
    """D_E (or the victim's direction) as a world heading when the move was chosen."""
    ahead_blocked: bool
    novel: bool
    """The robot has not yet turned away from an obstacle in this cell and heading."""


def move_record(
    action: Action, belief: BeliefMap, pose: Pose, desired: Heading | None, novel: bool
) -> MoveRecord:
    """The record of ``action`` chosen at ``pose``."""
    if action in (Action.FORWARD, Action.BACKWARD):
        tx, ty = pose.ahead(1 if action is Action.FORWARD else -1)
    else:
        tx, ty = pose.x, pose.y
    visits = int(belief.visits[ty, tx]) if belief.in_bounds(tx, ty) else 0
    ahead = belief.category(*pose.ahead())
    return MoveRecord(action, pose, (tx, ty), visits, desired, not PASSABLE[ahead], novel)


def move_reward(rewards: Rewards, move: MoveRecord, belief: BeliefMap, after: Pose) -> float:
    """Table I's Navigate reward of ``move``, seen from where it left the robot: +15 into an
    unvisited cell in the desired direction (0 into one elsewhere: Table I names none),
    −1 into a visited cell — 0 when the move goes the way D_E points (ours: the paper names
    "moving in the desired exploration direction" as one of Navigate's three reward factors
    but Table I prices it only into new cells; with −1 there too, after 200 trials the robot
    turned on the spot inside explored ground — nothing there earns more than turning — and
    covered 5 % of the held-out generated scenes), −20 a collision (a move that stayed put
    against a cell the map now shows impassable, or a fall), +10 a turn away from an
    obstacle ahead to a cell that is not one (once per cell and heading, so that turning to
    and fro does not pay); any other turn −1 (ours: Table I prices no turn, and at 0 the
    greedy robot learned to turn on the spot for ever — coverage 0.5–4 % once epsilon
    reached 0, in a 16-trial run); 0 a slip on rubble (Table I has no slip)."""
    action, before = move.action, move.before
    if action in (Action.FORWARD, Action.BACKWARD):
        moved = (after.x, after.y) == move.target
        impassable = not PASSABLE[belief.category(*move.target)]  # beyond the map too
        if moved and impassable:
            return rewards.collision  # it fell: the map shows the cell a drop now
        if moved:
            heading = before.heading if action is Action.FORWARD else before.heading.opposite()
            desired = heading == move.desired
            if move.target_visits > 0:
                return 0.0 if desired else rewards.move_visited
            return rewards.move_new_desired if desired else 0.0
        return rewards.collision if impassable else 0.0
    turned_to_free = PASSABLE[belief.category(*after.ahead())]
    if move.ahead_blocked and move.novel and after.heading != before.heading and turned_to_free:
        return rewards.avoid_obstacle
    return rewards.move_visited  # ours: a turn costs a step, as a revisit does


@dataclass(frozen=True, slots=True)
class PaperPicker:
    """The controller's target picker under ``maxq-paper``: it chooses no target (the
    agent's Navigate goes by D_E itself), and only answers the exit check — whether a cell
    of interest is left (``commit`` false) — by nearest-frontier search, which the training
    rules need to refuse an early exit. ``coefficients`` are those of eqs. (8)–(10) the
    agent's D_E uses (``agent.bind`` hands them over)."""

    coefficients: ExplorationCoefficients = field(default_factory=ExplorationCoefficients)

    def plan(
        self, grid: np.ndarray, pose: Pose, state: ExplorationState, *, commit: bool = True
    ) -> Plan | None:
        """``None`` for a decision; the nearest-frontier plan for the exit check."""
        if commit:
            return None
        return nearest_frontier_plan(grid, pose, exclude=state.excluded)
