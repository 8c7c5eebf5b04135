"""Victim candidates: where the heat the thermal camera sees comes from, and what became of it.

Each frame's thermal image gives ``p = f(h, s)`` and the bearing of the human-band heat
(``victims.estimate_victim``). The tracker turns that into a *candidate cell*: walking from
the robot along the bearing, the first cell the belief does not know to be passable (unknown,
an unknown obstacle, rubble — a person lying on the floor reads as a non-climbable mound) up
to ``max_range`` cells away. The robot judges a candidate only from the best view, standing
next to it and facing it (``adjacent``): there the heat fills the image and the depth sensor
sees the same cell. From there ``p`` above the tag threshold tags, below the dismiss
threshold dismisses, in between asks the operator (``victims.call``).

A cell that was tagged, rejected or dismissed never becomes a candidate again: no victim is
tagged twice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robot_bridge.types import Pose
from server.deliberation.belief import BeliefMap
from server.deliberation.cells import PASSABLE, CellBelief
from server.deliberation.victims import HeatEstimate, VictimCall, VictimParams, call

__all__ = ["Candidate", "VictimTracker"]

Cell = tuple[int, int]


@dataclass(slots=True)
class Candidate:
    """A cell that may hold a victim. ``p`` is the latest estimate from the best view seen
    so far: adjacent views replace far ones, never the other way round."""

    cell: Cell
    p: float
    adjacent_p: float | None = None
    """``p`` seen while standing next to the cell and facing it, ``None`` before that."""
    frames: int = 1

    @property
    def judged(self) -> bool:
        """Whether the robot has seen it from the best view."""
        return self.adjacent_p is not None


class VictimTracker:
    """Candidates found in thermal images, and the cells already decided.

    ``max_range`` (cells) bounds how far along the heat's bearing a candidate is placed: 3,
    about where the simulated (and a real 32 × 24) thermal camera's human region shrinks to
    a few pixels and the bearing error spans more than a cell.
    """

    def __init__(
        self,
        params: VictimParams | None = None,
        *,
        max_range: int = 3,
        camera_height_m: float = 0.35,
        front_offset_m: float = 0.2,
        cell_m: float = 0.9165,
    ) -> None:
        if max_range < 1:
            raise ValueError(f"max_range = {max_range!r}: must be at least 1 cell")
        if not camera_height_m > 0:
            raise ValueError(f"camera_height_m = {camera_height_m!r}: must be > 0")
        if not cell_m > 0:
            raise ValueError(f"cell_m = {cell_m!r}: must be > 0")
        self.params = params or VictimParams()
        self.max_range = max_range
        self.camera_height_m = camera_height_m
        self.front_offset_m = front_offset_m
        self.cell_m = cell_m
        self.candidates: dict[Cell, Candidate] = {}
        self.decided: dict[Cell, str] = {}
        """Cells done with, and how: ``"tagged"``, ``"rejected"`` or ``"dismissed"``."""
        self.last: HeatEstimate | None = None

    def range_cells(self, thermal_k: np.ndarray, heat: HeatEstimate) -> float:
        """How far the heat source is, in cells, from the image row of its lowest point.

        A person lies on the floor, so the heat region's lowest pixel looks down at the
        floor where the body begins: at a depression angle ``a`` below the horizon, that is
        ``camera_height / tan(a)`` metres ahead (the flat-floor range of a camera at a known
        height, ``camera_height_m``, 0.35 m on the reference robot and in the simulator).
        The body's near edge lies ``front_offset_m`` (0.2 m) before its cell's centre. A
        region that reaches the bottom row is nearer than the image shows: adjacent, 1.
        """
        rows, cols = thermal_k.shape
        low, high = self.params.human_low_k, self.params.human_high_k
        mask = (thermal_k >= low) & (thermal_k <= high)
        assert heat.column is not None
        c = round(heat.column)
        band = mask[:, max(0, c - 3) : c + 4]
        hit_rows = np.nonzero(band.any(axis=1))[0]
        if hit_rows.size == 0:
            return 1.0
        bottom = int(hit_rows.max())
        if bottom >= rows - 1:
            return 1.0
        half_h = math.radians(self.params.fov_deg) / 2
        half_v = math.atan(math.tan(half_h) * rows / cols)
        # The lower edge of the lowest warm row, as a depression angle below the horizon.
        angle = -(half_v - (bottom + 1) * (2 * half_v / rows))
        if angle <= 0:
            return float(self.max_range + 1)
        metres = self.camera_height_m / math.tan(angle) + self.front_offset_m
        return max(1.0, metres / self.cell_m)

    def locate(
        self, belief: BeliefMap, pose: Pose, heat: HeatEstimate, thermal_k: np.ndarray
    ) -> Cell | None:
        """The cell the heat comes from: along its bearing, at the range its lowest point
        gives (``range_cells``), the first cell from half a cell before that range on that
        the belief does not know to be passable; ``None`` if none fits within
        ``max_range``."""
        if not heat.human or heat.bearing_rad is None:
            return None
        distance = self.range_cells(thermal_k, heat)
        if distance > self.max_range + 0.5:
            return None
        # Heading vector in grid terms (x east, y south) turned left by the bearing.
        fx, fy = pose.heading.dx, pose.heading.dy
        lx, ly = fy, -fx
        c, s = math.cos(heat.bearing_rad), math.sin(heat.bearing_rad)
        dx, dy = c * fx + s * lx, c * fy + s * ly
        previous: Cell | None = None
        ahead = pose.ahead()
        k = max(1.0, distance - 0.5)
        while k <= self.max_range + 0.5:
            cell = (pose.x + math.floor(k * dx + 0.5), pose.y + math.floor(k * dy + 0.5))
            k += 0.25
            if cell == previous or cell == (pose.x, pose.y):
                continue
            if cell == ahead and distance > 1.0:
                continue  # heat that does not reach the bottom row lies beyond the next cell
            previous = cell
            if not belief.in_bounds(*cell):
                return None
            belief_here = belief.grid[cell[1], cell[0]]
            if belief_here == CellBelief.DROP:
                continue  # a hole holds nobody: the heat comes from beyond it
            if not PASSABLE[belief_here]:
                return cell
        return None

    def observe(
        self, belief: BeliefMap, pose: Pose, heat: HeatEstimate, thermal_k: np.ndarray
    ) -> Candidate | None:
        """Fold one frame's heat estimate (of ``thermal_k``) in; returns the candidate it
        concerns, if any."""
        self.last = heat
        ahead = pose.ahead()
        # Candidates the map now knows to be passable were a misplaced guess: drop them.
        for gone in [c for c in self.candidates if PASSABLE[belief.grid[c[1], c[0]]]]:
            del self.candidates[gone]
        facing = self.candidates.get(ahead)
        cell = self.locate(belief, pose, heat, thermal_k)
        if facing is not None and cell != ahead:
            # The best view shows no human heat coming from that cell: nothing there.
            facing.adjacent_p = 0.0
            facing.p = 0.0
            if cell is None:
                return facing
        if cell is None or cell in self.decided:
            return None
        if belief.grid[cell[1], cell[0]] == CellBelief.VICTIM:
            return None
        adjacent = cell == ahead
        candidate = self.candidates.get(cell)
        if candidate is None:
            candidate = Candidate(cell, heat.p)
            self.candidates[cell] = candidate
        else:
            candidate.frames += 1
        if adjacent:
            candidate.adjacent_p = heat.p
            candidate.p = heat.p
        elif not candidate.judged:
            candidate.p = max(candidate.p, heat.p)
        return candidate

    def ranked(self, pose: Pose) -> list[Candidate]:
        """The open candidates, nearest first (Manhattan), ties by cell order."""
        return sorted(
            self.candidates.values(),
            key=lambda c: (abs(c.cell[0] - pose.x) + abs(c.cell[1] - pose.y), c.cell),
        )

    def verdict(self, candidate: Candidate) -> VictimCall | None:
        """The rule's call on a candidate judged from the best view, else ``None``."""
        if candidate.adjacent_p is None:
            return None
        return call(candidate.adjacent_p, self.params)

    def decide(self, cell: Cell, how: str) -> None:
        """Close a candidate: ``"tagged"``, ``"rejected"``, ``"dismissed"``, or ``"parked"``
        (the operator is asked and the robot goes on; the answer decides it again)."""
        if how not in ("tagged", "rejected", "dismissed", "parked"):
            raise ValueError(f"how = {how!r}: expected tagged, rejected, dismissed or parked")
        self.candidates.pop(cell, None)
        self.decided[cell] = how
