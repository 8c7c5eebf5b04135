"""What each exploration weight names, measured per run (issue 16, point 6).

The evaluation records carry, besides the paper's measures, one criterion per weight:

- terrain (w_l): ``climb_moves``, the moves that ended on a climbable cell of the true
  scene (the robot's and the operator's; a cell climbed twice counts twice). Exploring a
  climbable cell means entering it once, so a run cannot go below the climbable cells it
  must explore; what a weight can save is the climbing on the way;
- neighbours (w_p), compactness: ``frontier_mean``, the mean over the controller's
  decisions of the explored area's perimeter — the cells of interest with an explored
  cell among their 8 neighbours, on the robot's own map — and ``target_jump``, the mean
  straight-line distance in cells between one exploration target and the next;
- travel (w_q): ``turns``, the 90° turns of the run, and ``target_steps``, the mean length
  in steps of the plan to each new target when it was chosen (``targets`` counts them).

A ``CriteriaProbe`` watches one run: the controller's poses (every sensing after a move)
and its picker's choices, without changing either.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robot_bridge.types import Pose
from server.deliberation.cells import CELLS_OF_INTEREST
from server.deliberation.controller import Controller
from server.deliberation.planning import Cell, Plan
from server.deliberation.targeting import ExplorationState, TargetPicker
from sim.scene import CellKind, Scene

__all__ = ["CRITERIA", "CriteriaProbe", "ProbedController", "ProbedPicker", "frontier_length"]

CRITERIA: dict[str, str] = {
    "climb_moves": "moves onto climbable cells (terrain, w_l: fewer)",
    "frontier_mean": "mean perimeter of the explored area, cells (neighbours, w_p: fewer)",
    "target_jump": "mean distance between consecutive targets, cells (neighbours, w_p)",
    "turns": "90° turns (travel, w_q: fewer)",
    "target_steps": "mean plan steps to each new target (travel, w_q: fewer)",
    "targets": "exploration targets chosen",
}
"""The per-run criteria a ``RunRecord`` carries, and what each says."""


def frontier_length(grid: np.ndarray) -> int:
    """The explored area's perimeter on the belief grid: the cells of interest with at
    least one explored cell (not of interest) among their 8 neighbours."""
    explored = np.pad(~CELLS_OF_INTEREST[grid], 1)
    rows, cols = grid.shape
    near = np.zeros(grid.shape, dtype=bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy or dx:
                near |= explored[1 + dy : 1 + dy + rows, 1 + dx : 1 + dx + cols]
    return int((CELLS_OF_INTEREST[grid] & near).sum())


@dataclass(slots=True)
class CriteriaProbe:
    """The criteria of one run on ``scene``, gathered as it goes (``measures``)."""

    scene: Scene
    climb_moves: int = 0
    turns: int = 0
    targets: list[Cell] = field(default_factory=list)
    target_plan_steps: list[int] = field(default_factory=list)
    frontier: list[int] = field(default_factory=list)
    last: Pose | None = None

    def saw(self, pose: Pose | None) -> None:
        """The controller's pose after a sensing: a move or a turn since the last one."""
        if pose is None:
            return
        last, self.last = self.last, pose
        if last is None:
            return
        if (pose.x, pose.y) != (last.x, last.y):
            if self.scene.kind(pose.x, pose.y) is CellKind.CLIMBABLE:
                self.climb_moves += 1
        elif pose.heading != last.heading:
            self.turns += 1 if (pose.heading - last.heading) % 2 else 2

    def chose(self, grid: np.ndarray, plan: Plan | None) -> None:
        """A committed decision of the picker on ``grid``, and its plan."""
        self.frontier.append(frontier_length(grid))
        if plan is None:
            return
        cell = plan.target.cell
        if not self.targets or self.targets[-1] != cell:
            self.targets.append(cell)
            self.target_plan_steps.append(plan.cost)

    def measures(self) -> dict[str, Any]:
        """The criteria by name (``CRITERIA``), for the run's record."""
        jumps = [
            float(np.hypot(b[0] - a[0], b[1] - a[1]))
            for a, b in zip(self.targets, self.targets[1:], strict=False)
        ]
        return {
            "climb_moves": self.climb_moves,
            "turns": self.turns,
            "targets": len(self.targets),
            "target_steps": _mean(self.target_plan_steps),
            "target_jump": _mean(jumps),
            "frontier_mean": _mean(self.frontier),
        }


def _mean(values: list[int] | list[float]) -> float:
    return float(np.mean(values)) if values else 0.0


@dataclass(frozen=True, slots=True)
class ProbedPicker:
    """``inner``'s choices, reported to ``probe``."""

    inner: TargetPicker
    probe: CriteriaProbe

    def plan(
        self, grid: np.ndarray, pose: Pose, state: ExplorationState, *, commit: bool = True
    ) -> Plan | None:
        """``inner.plan``; a committed choice is reported."""
        plan = self.inner.plan(grid, pose, state, commit=commit)
        if commit:
            self.probe.chose(grid, plan)
        return plan


class ProbedController(Controller):
    """A ``Controller`` that reports every pose it senses to ``probe``."""

    probe: CriteriaProbe

    def observe(self, frame: Any) -> list[Cell]:
        """``Controller.observe``, then the pose to the probe."""
        cells = super().observe(frame)
        self.probe.saw(self.pose)
        return cells
