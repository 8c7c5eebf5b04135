"""The thermal camera: a 32 × 24 thermopile array in kelvin, looking straight ahead.

Heat sources are visible victims (a large human-temperature region), buried victims (a small
one: most of the body is under rubble), and hot objects (pipes, embers: far above the human
range). Decoys are as cold as the room. Each source is a warm rectangle at its cell; its image
shrinks with distance because the camera sees angles, and a pixel only partly covered by a
source mixes its temperature with the background, as a real thermopile pixel does.
Non-climbable rubble between the camera and a source hides it (line of sight).

A scene's heat options (``sim.heat``) change this: warm objects inside the human band on ``H``
cells (pipes, radiators, embers: their size, height above the floor and temperature), cooled
and partly buried victims, and the ``mlx90640`` sensor (its NETD, fixed per-pixel offsets,
every source seen through its emissivity). Without options a scene renders as before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.geometry import Pose
from sim.heat import HEAT_KINDS, SKIN_EMISSIVITY, apparent_k
from sim.scene import CellKind, Scene

__all__ = ["THERMAL_SHAPE", "ThermalParameters", "ThermalSensor"]

THERMAL_SHAPE = (24, 32)
"""Rows × columns of a thermal frame."""


@dataclass(frozen=True, slots=True)
class ThermalParameters:
    """The camera and its sources. Temperatures in kelvin, sizes in metres (ours, unless
    noted: the paper says only that a human heat signature is detected)."""

    fov_deg: float = 55.0
    camera_height_m: float = 0.35
    max_range_cells: float = 8.0
    ambient_k: float = 293.0
    floor_gradient_k: float = 0.6
    noise_k: float = 0.15
    human_k: float = 307.0
    hot_k: float = 360.0
    victim_size: tuple[float, float] = (0.60, 0.30)
    buried_size: tuple[float, float] = (0.15, 0.12)
    hot_size: tuple[float, float] = (0.30, 0.20)


def _coverage(edges: np.ndarray, low: float, high: float) -> np.ndarray:
    """Fraction of each pixel interval ``[edges[i], edges[i+1]]`` inside ``[low, high]``."""
    lo = np.maximum(edges[:-1], low)
    hi = np.minimum(edges[1:], high)
    return np.clip(hi - lo, 0.0, None) / (edges[1:] - edges[:-1])


class ThermalSensor:
    """Thermal frames from the robot's pose, with seeded pixel noise."""

    def __init__(self, scene: Scene, *, params: ThermalParameters | None = None) -> None:
        self.scene = scene
        self.params = p = params or ThermalParameters()
        rows, cols = THERMAL_SHAPE
        half_h = math.radians(p.fov_deg) / 2
        half_v = math.atan(math.tan(half_h) * rows / cols)
        # Angle edges of the pixels: columns left → right, rows top → bottom.
        self._col_edges = np.linspace(half_h, -half_h, cols + 1)[::-1]
        self._row_edges = np.linspace(half_v, -half_v, rows + 1)[::-1]
        self._half_h = half_h
        # The background: the floor (lower rows) slightly cooler than the air above.
        frac = (np.arange(rows) + 0.5) / rows
        self._background = np.repeat(
            (p.ambient_k + p.floor_gradient_k * (0.5 - frac))[:, None], cols, axis=1
        ).astype(np.float32)
        options = scene.thermal
        model = options.model
        self.noise_k = (
            options.noise_k
            if options.noise_k is not None
            else (p.noise_k if options.sensor == "ideal" else model.noise_k)
        )
        """σ of the per-frame pixel noise, K: the scene's ``thermal_noise_k``, else its
        sensor's NETD (the ``ideal`` sensor's is ``ThermalParameters.noise_k``)."""
        self.offsets: np.ndarray | None = None
        """The sensor's fixed per-pixel offsets, K (the same every frame; ``None``: none)."""
        if model.offset_k > 0:
            pattern = np.random.default_rng([scene.seed or 0, 90640])
            self.offsets = (pattern.standard_normal(THERMAL_SHAPE) * model.offset_k).astype(
                np.float32
            )
        self._sources = [
            source
            for y in range(scene.height)
            for x in range(scene.width)
            if (source := self._source(x, y, model.radiometric)) is not None
        ]
        self._src_xy = np.array([(c[0], c[1]) for c in self._sources], dtype=float).reshape(-1, 2)
        self._rubble = scene.grid == CellKind.RUBBLE
        self._sight: dict[tuple[int, int, int], bool] = {}

    def _source(
        self, x: int, y: int, radiometric: bool
    ) -> tuple[int, int, tuple[float, float], float, float] | None:
        """``(x, y, (width, height), bottom, apparent kelvin)`` of the heat at a cell."""
        p, kind, options = self.params, self.scene.kind(x, y), self.scene.thermal
        if kind.is_victim:
            victim = options.victim_at(x, y)
            size = p.victim_size if kind is CellKind.VICTIM else p.buried_size
            temp, emissivity = p.human_k, SKIN_EMISSIVITY if radiometric else 1.0
            if victim is not None:
                if victim.exposed is not None:
                    scale = math.sqrt(victim.exposed)
                    size = (p.victim_size[0] * scale, p.victim_size[1] * scale)
                temp = victim.skin_k if victim.skin_k is not None else temp
                emissivity = victim.emissivity if victim.emissivity is not None else emissivity
            return x, y, size, 0.0, apparent_k(temp, emissivity, p.ambient_k)
        if kind is not CellKind.HOT:
            return None
        source = options.source_at(x, y)
        name = "hot" if source is None else source.kind
        spec = HEAT_KINDS[name]
        size = p.hot_size if name == "hot" else (spec.width_m, spec.height_m)
        temp = p.hot_k if name == "hot" else spec.temp_k
        emissivity = spec.emissivity if radiometric else 1.0
        if source is not None:
            temp = source.temp_k if source.temp_k is not None else temp
            emissivity = source.emissivity if source.emissivity is not None else emissivity
        return x, y, size, spec.bottom_m, apparent_k(temp, emissivity, p.ambient_k)

    def _blocked(self, x0: float, y0: float, x1: float, y1: float, skip: tuple[int, int]) -> bool:
        """Whether non-climbable rubble lies on the segment between two cell-centre points."""
        n = max(2, int(math.hypot(x1 - x0, y1 - y0) * 8))
        t = np.linspace(0.0, 1.0, n)[1:-1]
        cx = np.floor(x0 + (x1 - x0) * t).astype(np.intp)
        cy = np.floor(y0 + (y1 - y0) * t).astype(np.intp)
        inside = (cx >= 0) & (cx < self.scene.width) & (cy >= 0) & (cy < self.scene.height)
        if not inside.all():
            return True
        keep = ~((cx == skip[0]) & (cy == skip[1]))
        return bool(self._rubble[cy[keep], cx[keep]].any())

    def clean(self, pose: Pose) -> np.ndarray:
        """The noise-free frame in kelvin (float32) seen from ``pose``."""
        return self._look(pose.x, pose.y, pose.heading.dx, pose.heading.dy)

    def read_at(
        self, x: float, y: float, yaw: float, rng: np.random.Generator | None
    ) -> np.ndarray:
        """A frame from anywhere: grid ``x``, ``y`` in cells (fractional: part-way through a
        move), looking along ``yaw`` (radians, counter-clockwise from east)."""
        return self._noisy(self._look(x, y, math.cos(yaw), -math.sin(yaw)), rng)

    def _look(self, x: float, y: float, fx: float, fy: float) -> np.ndarray:
        """The noise-free frame from grid ``(x, y)`` facing the grid vector ``(fx, fy)``."""
        p = self.params
        frame = self._background.copy()
        if not self._sources:
            return frame
        on_cell = float(x).is_integer() and float(y).is_integer()
        rel = self._src_xy - (x, y)
        forward = rel[:, 0] * fx + rel[:, 1] * fy  # cells
        left = rel[:, 0] * fy - rel[:, 1] * fx  # cells (left of forward, y grows south)
        distance = np.hypot(forward, left)
        bearing = np.arctan2(left, forward)  # + = to the left
        candidates = np.nonzero(
            (forward > 0)
            & (distance <= p.max_range_cells)
            & (np.abs(bearing) < self._half_h + math.radians(25))
        )[0]
        cell = self.scene.cell_m
        # Far sources first so that nearer ones paint over them.
        for i in candidates[np.argsort(-distance[candidates])]:
            sx, sy, (width, height), base, temp = self._sources[i]
            key = (int(x), int(y), int(i))
            blocked = self._sight.get(key) if on_cell else None
            if blocked is None:
                blocked = self._blocked(x + 0.5, y + 0.5, sx + 0.5, sy + 0.5, (sx, sy))
                if on_cell:
                    self._sight[key] = blocked
            if blocked:
                continue
            # The source's front surface is 0.2 m nearer than its cell centre.
            d = max(distance[i] * cell - 0.2, 0.2)
            centre = -bearing[i]  # image columns grow to the right
            half = math.atan(width / 2 / d)
            cols = _coverage(self._col_edges, centre - half, centre + half)
            # Rows grow downwards: the source spans `base` (0 m: the floor) to `base + height`.
            top = -math.atan((base + height - p.camera_height_m) / d)
            bottom = -math.atan((base - p.camera_height_m) / d)
            rows = _coverage(self._row_edges, top, bottom)
            cover = np.outer(rows, cols).astype(np.float32)
            frame += cover * (np.float32(temp) - frame)
        return frame

    def read(self, pose: Pose, rng: np.random.Generator | None) -> np.ndarray:
        """A frame from ``pose`` with seeded noise (none when ``rng`` is ``None``)."""
        return self._noisy(self.clean(pose), rng)

    def _noisy(self, frame: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
        """The sensor's imperfections over a clean frame: its fixed offsets and its noise
        (neither when ``rng`` is ``None``: the noise-free reading)."""
        if rng is None:
            return frame
        if self.offsets is not None:
            frame += self.offsets
        if self.noise_k > 0:
            frame += rng.standard_normal(frame.shape, dtype=np.float32) * np.float32(self.noise_k)
        return frame
