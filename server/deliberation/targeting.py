"""How the controller picks its exploration target (NUR): the ``TargetPicker`` protocol.

A picker gets the belief grid, the robot's pose and the ``ExplorationState`` the controller
keeps between decisions (the target, the cells given up, a direction the operator chose,
the operator's weights), and returns the plan towards the target, choosing a new one when
needed. Navigate then follows the plan's next step.

- ``NearestFrontierPicker``: the nearest cell of interest (Yamauchi 1997), re-chosen at
  every decision — the baseline.
- ``DirectionPicker``: direction-based exploration (paper Sec. V): the four region
  utilities of eqs. (7)–(10) and D_E bias the choice, as its settings say; a weight the
  operator set above the others steers it (``steering``). A direction the operator chose is
  followed outright.

Which picker serves which brain is the caller's choice (the composition root, the lab); the
controller's default is the direction-biased one. How the settings fare: ``docs/benchmarks.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np

from robot_bridge.types import Action, Heading, Pose
from server.deliberation.cells import CELLS_OF_INTEREST, PASSABLE
from server.deliberation.checks import (
    check_choice,
    check_count,
    check_flag,
    check_instance,
    check_number,
)
from server.deliberation.errors import ConfigError
from server.deliberation.exploration import (
    ExplorationCoefficients,
    ExplorationUtility,
    ExplorationWeights,
    region_utilities,
)
from server.deliberation.exploration_settings import SteeringGains, steering_strengths
from server.deliberation.frontier import (
    interest_around,
    isolated_nearest_plan,
    nearest_frontier_plan,
    plan_toward_region,
)
from server.deliberation.planning import Cell, Plan, TargetKind, plan_to
from server.deliberation.steering import steered_plan
from server.deliberation.waypoints import waypoint_budget

__all__ = ["DirectionPicker", "ExplorationState", "NearestFrontierPicker", "TargetPicker"]


@dataclass(slots=True)
class ExplorationState:
    """What exploration holds between decisions; the controller owns it, a picker updates it.

    ``target``: the cell being resolved; ``excluded``: cells given up (the robot resolved
    them where it stood, or could not reach them); ``operator_direction``: the region the
    operator chose, followed at the next choice; ``utility``: the region utilities of the
    last choice (eq. 7); ``ambiguous``: its two best regions were within the picker's
    ambiguity of each other; ``new_target``: a new target was chosen at this decision;
    ``direction_asked_at``: how many cells the robot had visited when a toss-up was last
    handed to the operator (asked again only after it entered a new cell).
    ``waypoint``: the operator's cell, driven to before the target (``waypoints``), for at
    most ``waypoint_moves_left`` more decisions; ``waypoint_ended`` says why the last one
    ended (reached, unreachable, …) until the runtime takes it.
    """

    weights: ExplorationWeights
    target: Cell | None = None
    excluded: set[Cell] = field(default_factory=set)
    operator_direction: Heading | None = None
    utility: ExplorationUtility | None = None
    ambiguous: bool = False
    new_target: bool = False
    direction_asked_at: int = -1
    waypoint: Cell | None = None
    waypoint_moves_left: int = 0
    waypoint_fresh: bool = False
    waypoint_ended: str | None = None

    def start_waypoint(self, plan: Plan) -> None:
        """Drive to ``plan``'s target next (a plan of ``waypoints.plan_waypoint``)."""
        self.waypoint = plan.target.cell
        self.waypoint_moves_left = waypoint_budget(plan)
        self.waypoint_fresh = True
        self.waypoint_ended = None

    def end_waypoint(self, why: str) -> None:
        """The waypoint is over (``why``: reached, unreachable, cleared …)."""
        if self.waypoint is not None:
            self.waypoint = None
            self.waypoint_ended = why

    def waypoint_plan(self, grid: np.ndarray, pose: Pose, *, commit: bool) -> Plan | None:
        """The plan to the waypoint, if one is set and still ahead; with ``commit`` it
        counts as one decision of its budget, and a waypoint reached, unreachable or out of
        budget ends."""
        cell = self.waypoint
        if cell is None:
            return None
        plan = plan_to(grid, pose, enter=[cell])
        if not commit:
            return plan if plan is not None and plan.actions else None
        if plan is None:
            self.end_waypoint("unreachable: the way there turned out to be blocked")
        elif not plan.actions:
            self.end_waypoint("reached")
        elif self.waypoint_moves_left <= 0:
            self.end_waypoint("given up: it took more moves than planned")
        else:
            self.waypoint_moves_left -= 1
            self.new_target = self.new_target or self.waypoint_fresh
            self.waypoint_fresh = False
            return plan
        return None

    def reweigh(self, weights: ExplorationWeights) -> None:
        """The operator's new weights; the target is chosen again with them."""
        if not isinstance(weights, ExplorationWeights):
            raise ConfigError(f"weights must be ExplorationWeights, got {type(weights).__name__}")
        self.weights = weights
        self.target = None


class TargetPicker(Protocol):
    """Chooses the exploration target and plans towards it."""

    def plan(
        self, grid: np.ndarray, pose: Pose, state: ExplorationState, *, commit: bool = True
    ) -> Plan | None:
        """The plan towards the target, choosing a new one when needed; ``None`` when no
        cell of interest is left. With ``commit`` false the choice is only looked at (an
        exit checks whether anything is left), not recorded in ``state``."""
        ...


@dataclass(frozen=True, slots=True)
class NearestFrontierPicker:
    """The nearest cell of interest, re-chosen at every decision (``nearest_frontier_plan``).
    A target the robot already resolves where it stands is kept: there is nothing to move."""

    def plan(
        self, grid: np.ndarray, pose: Pose, state: ExplorationState, *, commit: bool = True
    ) -> Plan | None:
        """The nearest-frontier plan (see ``TargetPicker.plan``)."""
        plan = nearest_frontier_plan(grid, pose, exclude=state.excluded)
        if commit:
            state.new_target = True
            state.target = None if plan is None else plan.target.cell
        return plan


def _resolved(grid: np.ndarray, cell: Cell) -> bool:
    """Whether ``cell`` is no longer a cell of interest (visited, or faced and classified)."""
    return not CELLS_OF_INTEREST[grid[cell[1], cell[0]]]


Pick = Literal["biased", "nearest", "value"]
_PICKS: tuple[Pick, ...] = ("biased", "nearest", "value")


@dataclass(frozen=True, slots=True)
class DirectionPicker:
    """Direction-based exploration: the region utilities u_j of eqs. (7)–(10) and D_E.

    ``pick``: ``"biased"`` (default) takes the nearest reachable cell of interest, where D_E
    breaks the ties of travel: of the nearest cells, first the most isolated (the fewest
    cells of interest among its 8 neighbours, ``isolated_first``, on: a cell nearly enclosed
    by explored ones is one the robot would otherwise leave behind and come back for), then
    D_E's region — its cell of highest ω·λ·δ, when that plan is at most ``slack`` steps
    longer (0) — except that a plan that starts forward is not given up for one that starts
    with a turn or a backward move (``keep_forward``, on), and that D_E decides only when
    u_(D_E) leads the runner-up by more than the share ``decisive`` (0: any strict lead);
    otherwise the search order of nearest-frontier decides. ``"nearest"``: the nearest cell
    of D_E's region; ``"value"``: its cell of highest ω·λ·δ.

    ``sticky``: keep a target until it is resolved (visited, or faced and classified) or
    turns out unreachable (off: re-choose at every decision, as new cells come into view).
    ``ambiguity``: two best region utilities within this share of each other are a tie the
    operator may break, 0.05. ``coefficients``: those of eqs. (8)–(10).

    Weights that steer (``"biased"`` only): when one of the operator's weights stands above
    the others (``steering_strengths``), the target is the best by the steered score of
    ``steering.steered_plan`` (less climbing for w_l, holes closed first for w_p, fewer
    turns for w_q, by ``steering`` gains); equal weights keep the rule above unchanged.
    """

    pick: Pick = "biased"
    slack: int = 0
    sticky: bool = False
    ambiguity: float = 0.05
    decisive: float = 0.0
    keep_forward: bool = True
    isolated_first: bool = True
    coefficients: ExplorationCoefficients = field(default_factory=ExplorationCoefficients)
    steering: SteeringGains = field(default_factory=SteeringGains)

    def __post_init__(self) -> None:
        owner = type(self).__name__
        check_choice(owner, "pick", self.pick, _PICKS)
        check_count(owner, "slack", self.slack, least=0)
        check_number(owner, "ambiguity", self.ambiguity, low=0.0, high=1.0, high_open=True)
        check_number(owner, "decisive", self.decisive, low=0.0, high=1.0)
        for name in ("sticky", "keep_forward", "isolated_first"):
            check_flag(owner, name, getattr(self, name))
        check_instance(owner, "coefficients", self.coefficients, ExplorationCoefficients)
        check_instance(owner, "steering", self.steering, SteeringGains)

    def plan(
        self, grid: np.ndarray, pose: Pose, state: ExplorationState, *, commit: bool = True
    ) -> Plan | None:
        """The plan towards the target (see ``TargetPicker.plan``): the kept one while
        ``sticky`` and unresolved, else a new choice."""
        target = state.target
        if target is not None and (_resolved(grid, target) or not self.sticky):
            state.target = None
        plan = self._keep_target(grid, pose, state) if state.target is not None else None
        if state.target is not None:
            return plan
        utility = region_utilities(
            grid,
            pose.x,
            pose.y,
            weights=state.weights,
            coefficients=self.coefficients,
            prefer=pose.heading,
        )
        plan = self._choose(grid, pose, state, utility)
        if commit:
            state.utility = utility
            state.ambiguous = self._ambiguous(utility)
            state.operator_direction = None
            state.new_target = True
            if plan is not None:
                state.target = plan.target.cell
                if not plan.actions:
                    # Resolved where the robot stands: give it up and choose again.
                    state.excluded.add(state.target)
                    state.target = None
                    return self.plan(grid, pose, state, commit=commit)
        return plan

    def _keep_target(self, grid: np.ndarray, pose: Pose, state: ExplorationState) -> Plan | None:
        """The plan to the kept target; it is given up when it cannot be reached, or is
        resolved where the robot stands. How to resolve it follows what the map now says: a
        faced unknown cell that turned out open is entered next."""
        assert state.target is not None
        tx, ty = state.target
        kind = TargetKind.ENTER if PASSABLE[grid[ty, tx]] else TargetKind.FACE
        plan = plan_to(
            grid,
            pose,
            enter=[state.target] if kind is TargetKind.ENTER else [],
            face=[state.target] if kind is TargetKind.FACE else [],
        )
        if plan is None or not plan.actions:
            state.excluded.add(state.target)
            state.target = None
            return None
        return plan

    def _ambiguous(self, utility: ExplorationUtility) -> bool:
        """The two best regions are within ``ambiguity`` of each other: the operator may
        break the tie."""
        best, second = sorted(utility.utilities.values(), reverse=True)[:2]
        return best > 0 and second >= best * (1 - self.ambiguity)

    def _decides(self, utility: ExplorationUtility) -> bool:
        """D_E leads the runner-up by more than the ``decisive`` share."""
        best, second = sorted(utility.utilities.values(), reverse=True)[:2]
        return best > 0 and second < best * (1 - self.decisive)

    def _choose(
        self, grid: np.ndarray, pose: Pose, state: ExplorationState, utility: ExplorationUtility
    ) -> Plan | None:
        """A new target: in D_E's region (or the operator's), then, for ``"biased"``, the
        nearest cell unless D_E decides, and the most isolated of the nearest first."""
        chosen = state.operator_direction
        # An operator's north is followed (``Heading.N`` is 0: ``chosen or …`` ignored it,
        # and the robot asked again and again). D_E north prefers no region among the
        # nearest cells below: a quirk of the rule as it was measured, kept until it is
        # measured again.
        direction = chosen if chosen is not None else utility.direction
        strengths = steering_strengths(state.weights)
        if self.pick == "biased" and chosen is None and any(strengths):
            prefer = utility.region_mask(direction) if direction is not None else None
            return steered_plan(
                grid, pose, strengths, self.steering, exclude=state.excluded, prefer=prefer
            )
        plan = None
        if direction is not None:
            plan = plan_toward_region(
                grid,
                pose,
                utility,
                direction=direction,
                pick="nearest" if self.pick == "nearest" else "value",
                fallback=chosen is not None or self.pick != "biased",
                exclude=state.excluded,
            )
        if self.pick != "biased" or chosen is not None:
            return plan
        decides = self._decides(utility)
        plan = self._nearest_unless_decided(grid, pose, plan, decides, state.excluded)
        if self.isolated_first and plan is not None:
            prefer = utility.region_mask(direction) if decides and direction else None
            plan = self._isolated_first(grid, pose, plan, prefer, state.excluded)
        return plan

    def _nearest_unless_decided(
        self, grid: np.ndarray, pose: Pose, plan: Plan | None, decides: bool, exclude: set[Cell]
    ) -> Plan | None:
        """D_E breaks ties of travel: its region's best cell (ω·λ·δ) when that plan is at
        most ``slack`` steps longer than the nearest cell of interest anywhere — unless D_E
        does not lead by the ``decisive`` margin (then it says nothing), or the nearest plan
        goes straight on and D_E's would not (with targets re-chosen at every step only the
        first primitive counts, and leaving a forward move was where D_E's ties cost steps;
        ``keep_forward``)."""
        nearest = nearest_frontier_plan(grid, pose, exclude=exclude)
        if nearest is None:
            return plan
        turns_off = (
            self.keep_forward
            and plan is not None
            and nearest.action is Action.FORWARD
            and plan.action is not Action.FORWARD
        )
        if plan is None or not decides or turns_off or plan.cost > nearest.cost + self.slack:
            return nearest
        return plan

    def _isolated_first(
        self,
        grid: np.ndarray,
        pose: Pose,
        plan: Plan,
        prefer: np.ndarray | None,
        exclude: set[Cell],
    ) -> Plan:
        """Of the nearest cells, one the robot would leave behind goes first
        (``isolated_nearest_plan``); D_E's region (``prefer``), then the search order, break
        the ties that are left."""
        isolated = isolated_nearest_plan(grid, pose, exclude=exclude, prefer=prefer)
        if isolated is None:
            return plan
        around = interest_around(grid)
        (px, py), (ix, iy) = plan.target.cell, isolated.target.cell
        return isolated if around[iy, ix] < around[py, px] else plan
