"""The robot's reading of where it stands, at every decision: the ``Situation`` a brain sees.

``Assessment`` puts together what the controller knows — the belief map, the victim
candidates (``Identification``), the exploration target (a ``TargetPicker`` over the
``ExplorationState``) and the moves' record (``MoveLog``) — into the paper's state
variables: the candidate and how certain it is, what is left to explore, and Navigate's
state towards the candidate and towards the target.
"""

from __future__ import annotations

from dataclasses import dataclass

from robot_bridge.types import Pose
from server.deliberation.belief import BeliefMap
from server.deliberation.config import ControllerConfig
from server.deliberation.decisions import Mode
from server.deliberation.identification import Identification
from server.deliberation.moves import MoveLog
from server.deliberation.planning import Plan
from server.deliberation.situation import Situation, nav_state
from server.deliberation.targeting import ExplorationState, TargetPicker

__all__ = ["Assessment"]


@dataclass(frozen=True, slots=True, eq=False)
class Assessment:
    """The parts of one robot's knowledge a situation is read from (the controller's own,
    shared, not copied)."""

    belief: BeliefMap
    victims: Identification
    picker: TargetPicker
    exploration: ExplorationState
    log: MoveLog
    config: ControllerConfig

    @property
    def stuck(self) -> bool:
        """The last ``stuck_after`` moves slipped: the robot needs help."""
        return self.log.stuck >= self.config.stuck_after

    def plan_explore(self, pose: Pose, *, commit: bool = True) -> Plan | None:
        """The plan towards the exploration target, choosing a new target when needed
        (``commit`` false: only look whether anything is left). The operator's waypoint,
        while one is set, comes before the target."""
        waypoint = self.exploration.waypoint_plan(self.belief.grid, pose, commit=commit)
        if waypoint is not None:
            return waypoint
        return self.picker.plan(self.belief.grid, pose, self.exploration, commit=commit)

    def suggestion(self, pose: Pose, mode: Mode) -> Plan | None:
        """The plan from ``pose`` towards the candidate, else the exploration target."""
        cand, plan = self.victims.active(pose, mode)
        return self.plan_explore(pose) if cand is None else plan

    def situation(
        self, pose: Pose, mode: Mode, *, can_ask: bool, direction_open: bool = False
    ) -> tuple[Situation, Plan | None]:
        """The situation at ``pose`` in ``mode``, and the plan it follows: towards the
        candidate when there is one, else towards the exploration target. ``can_ask``: a
        prompt may go to the operator now; ``direction_open``: a direction prompt is open."""
        self.exploration.new_target = False
        cand, identify_plan = self.victims.active(pose, mode)
        self.victims.candidate = cand
        explore_plan = self.plan_explore(pose)
        stuck = self.stuck
        if cand is not None:
            certainty = self.victims.certainty(cand)
            adjacent = cand.cell == pose.ahead()
        else:
            certainty, adjacent = 0, False
        # The paper's level-2 HC of NUR: the robot cannot tell the way itself. Asked once
        # per toss-up: again only after the robot entered a new cell.
        visited = int(self.belief.visited.sum())
        ask_direction = (
            self.config.ask_direction_on_tie
            and mode is Mode.SEMI_AUTO
            and can_ask
            and cand is None
            and not direction_open
            and self.exploration.new_target
            and self.exploration.ambiguous
            and visited != self.exploration.direction_asked_at
        )
        if ask_direction:
            self.exploration.direction_asked_at = visited
        situation = Situation(
            candidate=cand is not None,
            adjacent=adjacent,
            certainty=certainty,
            interest_left=explore_plan is not None,
            ambiguous=self.exploration.ambiguous,
            explore_nav=nav_state(self.belief, pose, explore_plan, stuck),
            identify_nav=nav_state(self.belief, pose, identify_plan, stuck),
            explore_new_target=self.exploration.new_target,
            explore_moves=explore_plan is not None and bool(explore_plan.actions),
            identify_moves=identify_plan is not None and bool(identify_plan.actions),
            can_ask=can_ask,
            stuck=stuck,
            asks=self.config.ask,
            ask_direction=ask_direction,
            direction_open=direction_open,
        )
        return situation, identify_plan if cand is not None else explore_plan
