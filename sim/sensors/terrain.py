"""Per-cell height profiles: the physical surface the depth sensor and the map see.

Each cell's surface is a height field ``z(a, b)`` in metres over the cell, with ``a`` the
eastward and ``b`` the northward position inside the cell, both in ``[0, 1]``. The shapes
follow Fig. 4 of Doroodgar et al. (2014): flat open floor, a gentle rough slope for
climbable rubble, a steep high face for non-climbable rubble, and a floor that falls away
past a lip for a drop. Every random choice is drawn from a generator seeded by the scene
seed and the cell, so a cell looks the same whenever and from wherever it is seen.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.geometry import Heading
from sim.scene import CellKind, Scene

__all__ = ["TerrainModel", "TerrainParameters"]


@dataclass(frozen=True, slots=True)
class TerrainParameters:
    """Sizes of the surfaces, in metres. Our numbers: the paper gives none.

    A 0.92 m cell with climbable rubble rising 0.08–0.20 m is a slope of 5°–12°, which a
    tracked USAR robot takes; non-climbable heaps are 0.55–0.85 m high, over the robot's
    height, their face rising across 60–100 % of the cell: 30°–57°, too steep to climb.
    """

    floor_roughness: float = 0.002
    climb_rise: tuple[float, float] = (0.08, 0.20)
    climb_bump: float = 0.03
    climb_roughness: float = 0.008
    rubble_height: tuple[float, float] = (0.55, 0.85)
    rubble_crest: tuple[float, float] = (0.6, 1.0)
    rubble_roughness: float = 0.03
    wall_height: float = 0.85
    drop_lip: tuple[float, float] = (0.15, 0.35)
    drop_depth: float = 2.0
    victim_height: float = 0.25
    buried_height: float = 0.35
    decoy_height: float = 0.20
    hot_height: float = 0.30


def _smooth_noise(
    rng: np.random.Generator, a: np.ndarray, b: np.ndarray, sigma: float, knots: int = 5
) -> np.ndarray:
    """Rubble-like lumps: normal values on a coarse ``knots × knots`` lattice over the cell,
    interpolated bilinearly, so neighbouring pixels see one coherent surface."""
    lattice = rng.normal(0.0, sigma, (knots + 1, knots + 1))
    u, v = np.clip(a, 0.0, 1.0) * knots, np.clip(b, 0.0, 1.0) * knots
    i, j = np.minimum(u.astype(int), knots - 1), np.minimum(v.astype(int), knots - 1)
    fu, fv = u - i, v - j
    return (
        lattice[i, j] * (1 - fu) * (1 - fv)
        + lattice[i + 1, j] * fu * (1 - fv)
        + lattice[i, j + 1] * (1 - fu) * fv
        + lattice[i + 1, j + 1] * fu * fv
    )


def _edge_distance(edge: Heading, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (in cells) from in-cell positions to the cell's edge on side ``edge``."""
    return {Heading.N: 1.0 - b, Heading.S: b, Heading.E: 1.0 - a, Heading.W: a}[edge]


class TerrainModel:
    """The height fields of every cell of one scene, sampled where a sensor asks."""

    def __init__(
        self, scene: Scene, *, seed: int | None = None, params: TerrainParameters | None = None
    ) -> None:
        self.scene = scene
        self.params = params or TerrainParameters()
        self._seed = 0 if seed is None else seed

    def _rng(self, x: int, y: int) -> np.random.Generator:
        return np.random.default_rng([self._seed & 0xFFFFFFFF, x + 1000, y + 1000])

    def heights(
        self,
        x: int,
        y: int,
        a: np.ndarray,
        b: np.ndarray,
        facing: Heading | None = None,
    ) -> np.ndarray:
        """Surface height in metres of cell ``(x, y)`` at in-cell positions ``(a, b)``.

        ``facing`` is the direction the viewer looks in; a rubble heap shows the face turned
        to the viewer (north-facing when not given).

        Cells beyond the grid are walls. A drop is ``-drop_depth`` past its lip; the lip is on
        the side the depth sensor looks from, so the robot always sees floor, then the edge.
        """
        p = self.params
        rng = self._rng(x, y)
        kind = self.scene.kind(x, y)
        shape = np.broadcast(a, b).shape
        if not self.scene.in_bounds(x, y):
            return np.full(shape, p.wall_height) + rng.normal(0.0, 0.01, shape)
        if kind is CellKind.OPEN:
            return rng.normal(0.0, p.floor_roughness, shape)
        if kind is CellKind.CLIMBABLE:
            angle = rng.uniform(0.0, 2.0 * np.pi)
            rise = rng.uniform(*p.climb_rise)
            # A plane rising `rise` across the cell along `angle`, plus a few broad bumps.
            t = (a - 0.5) * np.cos(angle) + (b - 0.5) * np.sin(angle)
            z = 0.5 * rise + rise * t
            for _ in range(3):
                ca, cb = rng.uniform(0.2, 0.8, 2)
                amp = rng.uniform(-p.climb_bump, p.climb_bump)
                z = z + amp * np.exp(-((a - ca) ** 2 + (b - cb) ** 2) / (2 * 0.15**2))
            return np.maximum(z + _smooth_noise(rng, a, b, p.climb_roughness, 8), 0.0)
        if kind is CellKind.RUBBLE:
            # The face of the heap turned to the viewer rises steeply from the near edge to
            # a crest at 60–100 % of the way across. A simplification, said plainly: each side
            # of a heap is its own face, because the sensor only ever sees the face that is
            # turned to it (what lies behind the crest is out of its sight).
            height = rng.uniform(*p.rubble_height)
            crest = rng.uniform(*p.rubble_crest)
            tilt = rng.uniform(-0.15, 0.15)
            toward = facing if facing is not None else Heading.N
            t = 1.0 - _edge_distance(toward, a, b)  # 0 at the near edge, 1 at the far one
            side = {Heading.N: a, Heading.E: 1.0 - b, Heading.S: 1.0 - a, Heading.W: b}[toward]
            z = height * (np.clip(t / crest, 0.0, 1.0) + tilt * (side - 0.5))
            return np.maximum(z + _smooth_noise(rng, a, b, p.rubble_roughness), 0.0)
        if kind is CellKind.DROP:
            lip = rng.uniform(*p.drop_lip)
            # The lip is measured from every edge that the robot can stand at.
            distance = np.full(shape, np.inf)
            for d in Heading:
                if self.scene.kind(x + d.dx, y + d.dy).passable:
                    distance = np.minimum(distance, _edge_distance(d, a, b))
            if not np.isfinite(distance).any():
                distance = np.zeros(shape)
            z = np.where(distance < lip, 0.0, -p.drop_depth)
            return z + rng.normal(0.0, p.floor_roughness, shape)
        # Victims, decoys and hot objects: a rounded mound on the floor in the cell's middle.
        top = {
            CellKind.VICTIM: p.victim_height,
            CellKind.BURIED_VICTIM: p.buried_height,
            CellKind.DECOY: p.decoy_height,
            CellKind.HOT: p.hot_height,
        }[kind]
        r2 = ((a - 0.5) / 0.38) ** 2 + ((b - 0.5) / 0.3) ** 2
        z = top * np.sqrt(np.clip(1.0 - r2, 0.0, 1.0))
        return z + rng.normal(0.0, p.floor_roughness, shape)
