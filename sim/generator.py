"""Seeded random training scenes with the paper's properties (numpy only).

The paper trains on 1800 trials, each on a new random layout (PAPER.md); the shipped scenes A,
B and C show what a layout looks like (SCENES.md): dense non-climbable rubble, isolated regions
entered through one open cell or over climbable rubble, 7–8 victims in corners and
hard-to-reach places, a decoy, a hot object, two drops and three starts. ``generate_scene``
draws such a scene from ``(width, height, seed)`` alone and checks it before returning it:

- every victim is findable: 4-adjacent to a reachable cell, so the robot can face it;
- every start reaches every other start, and each stands on open floor ``.``;
- every drop borders the reachable area, and no start is next to a drop (diagonals included);
- the reachable share of the grid lies in ``GeneratorConfig.reachable_share``.

A scene is built in this order: rooms (closed rectangles of rubble), long rubble boundaries,
clutter blobs of ``#`` and ``c`` up to the configured densities; the start corners are
cleared; every passable pocket is then joined to the start region by its cheapest tunnel
through rubble (a shortest-path tree with jittered costs), so a room is entered through one
carved cell, open or climbable. Drops, victims, hot objects and decoys then go on cells whose
change cannot cut the reachable area: rubble cells bordering it, or passable cells whose
passable neighbours stay connected around them. A draw that breaks a guarantee anyway is
thrown away and redrawn from the same random stream, so the result stays deterministic.
"""

from __future__ import annotations

import heapq
import math
import operator
from collections import deque
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from sim.errors import SceneGenerationError
from sim.generator_heat import HEAT_MIXES, mix_heat
from sim.geometry import Heading, Pose
from sim.scene import DEFAULT_CELL_M, CellKind, Scene
from sim.scene_io import save_scene

__all__ = [
    "MAX_SIZE",
    "MIN_SIZE",
    "REFERENCE_AREA",
    "GeneratorConfig",
    "SceneGenerationError",
    "generate_scene",
    "generate_scenes",
]

MIN_SIZE = 8
"""Smallest width or height: three starts with clear corners and a few victims still fit."""
MAX_SIZE = 60
"""Largest width or height: a 60 × 60 scene is drawn in well under half a second."""
REFERENCE_AREA = 400
"""The paper's 20 × 20 grid; the counts in ``GeneratorConfig`` are meant for this area."""

_OPEN, _CLIMB, _RUBBLE, _DROP, _VICTIM, _BURIED, _HOT, _DECOY = (int(k) for k in CellKind)
# The 8 cells around a cell in cyclic order N, NE, E, SE, S, SW, W, NW: consecutive entries
# are 4-adjacent, which is what the "simple cell" test below relies on.
_RING = ((0, -1), (1, -1), (1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1))


@dataclass(frozen=True)
class GeneratorConfig:
    """The knobs of the scene generator; the defaults reproduce the shipped scenes' make-up.

    Counts (``victims``, ``decoys``, ``hot_objects``, ``drops``, ``rooms``, ``boundaries``)
    are for a 20 × 20 grid (``REFERENCE_AREA``). With ``scale_counts`` they scale with the
    grid's area, so every size has the density of the shipped scenes (a 60 × 60 grid gets
    63–72 victims); a non-zero count never falls below 3 victims (or the number asked, if
    smaller) or 1 of the others, so an 8 × 8 grid gets 3 victims, 1 decoy, 1 hot object and
    1 drop. With ``scale_counts=False`` the counts are used as they are at every size; where
    they cannot all fit (spacing, clear starts: an 8 × 8 grid holds 6–8 victims) the
    generator returns the valid draw with the most victims.
    ``rooms`` and ``boundaries`` are means: each scene draws from about half to 1.5 times
    them, so some scenes are mostly clutter (like A) and others mostly walls (like B, C).

    Attributes:
        victims: inclusive range of the number of victims; (7, 8) as in the paper.
        buried_share: expected share of victims that are buried (``v``); A, B and C have 2–3
            of 7–8, so 0.3.
        decoys: decoys (``R``, a red cushion); 1, as in each shipped scene.
        hot_objects: hot objects (``H``); 1, as in each shipped scene.
        drops: drops (``D``); 2, as in each shipped scene.
        scale_counts: scale the counts with the grid's area (see above).
        rubble_density: target share of non-climbable rubble ``#`` before the objects go in
            (victims and hot objects mostly replace rubble); 0.26 leaves about 24 % ``#``, as
            in the shipped scenes (23–27 %).
        climbable_density: target share of climbable rubble ``c``; 0.07, between B/C (4 %) and
            A (13 %).
        rooms: closed rectangular rooms (interior 3–7 cells a side), each entered through one
            carved cell (a second one only when a tunnel to a pocket beyond runs through it);
            2, so every 20 × 20 scene has isolated regions like B.
        boundaries: long straight rubble walls (6–15 cells, 1–2 thick), like C; 2.
        climbable_door_share: share of carved entrances that are climbable rubble rather than
            open floor; 0.35, so rooms are entered "through one open cell or over climbable
            rubble" both.
        victim_spacing: least Manhattan distance between two victims; 3 keeps them spread
            and never sharing the one cell the robot faces them from.
        reachable_share: accepted range of the reachable share of the grid; the shipped
            scenes have 70–74 %, and (0.55, 0.80) keeps generated ones dense but explorable.
        cell_m: cell side in metres, as in scene files.
        max_attempts: draws tried before giving up; a default draw almost always passes.
        heat: ``"plain"`` (the default: the shipped scenes' heat, the ``ideal`` sensor) or
            ``"mixed"``: victims that can be mistaken (``sim.generator_heat``) — warm objects
            inside the human band, cooled and partly buried victims, the ``mlx90640``
            sensor, all written as the scene's heat options.
        warm_objects: extra ``H`` cells that are warm pipes, radiators or embers (``"mixed"``
            only; counted like ``hot_objects``); 3.
        cooled_share: expected share of victims whose skin reads cooled, 299–304 K
            (``"mixed"`` only); 0.25.
    """

    victims: tuple[int, int] = (7, 8)
    buried_share: float = 0.3
    decoys: int = 1
    hot_objects: int = 1
    drops: int = 2
    scale_counts: bool = True
    rubble_density: float = 0.26
    climbable_density: float = 0.07
    rooms: int = 2
    boundaries: int = 2
    climbable_door_share: float = 0.35
    victim_spacing: int = 3
    reachable_share: tuple[float, float] = (0.55, 0.80)
    cell_m: float = DEFAULT_CELL_M
    max_attempts: int = 20
    heat: str = "plain"
    warm_objects: int = 3
    cooled_share: float = 0.25

    def __post_init__(self) -> None:
        _require(self.heat in HEAT_MIXES, "heat", self.heat, " or ".join(HEAT_MIXES))
        low, high = _pair("victims", self.victims)
        _require(0 <= low <= high, "victims", self.victims, "(low, high), 0 <= low <= high")
        for key, (least, most) in _BOUNDS.items():
            value = getattr(self, key)
            allowed = f"{least}..{most}" if most is not None else f"{least} or more"
            _require(least <= value and (most is None or value <= most), key, value, allowed)
        share = self.reachable_share
        r_low, r_high = _pair("reachable_share", share)
        _require(0 < r_low <= r_high <= 1, "reachable_share", share, "0 < low <= high <= 1")
        _require(math.isfinite(self.cell_m) and self.cell_m > 0, "cell_m", self.cell_m, "> 0")
        # Rubble and the placed objects are what is not reachable; if that cannot land in the
        # accepted range, no number of attempts would help.
        warm = self.warm_objects if self.heat == "mixed" else 0
        items = (high + self.decoys + self.hot_objects + warm + self.drops) / REFERENCE_AREA
        expected = 1 - self.rubble_density - items
        if not r_low <= expected <= r_high + 0.02:
            raise ValueError(
                f"rubble_density {self.rubble_density} and the object counts leave about "
                f"{expected:.0%} of the grid reachable, outside reachable_share "
                f"{self.reachable_share}; change one of them"
            )


_BOUNDS: dict[str, tuple[float, float | None]] = {
    **dict.fromkeys(
        ("decoys", "hot_objects", "drops", "rooms", "boundaries", "warm_objects"), (0, None)
    ),
    **dict.fromkeys(("victim_spacing", "max_attempts"), (1, None)),
    **dict.fromkeys(("buried_share", "climbable_door_share", "cooled_share"), (0, 1)),
    "rubble_density": (0, 0.45),
    "climbable_density": (0, 0.3),
}
"""Allowed ranges (inclusive; ``None``: no upper bound) of the scalar knobs."""


def _pair(key: str, value: object) -> tuple[float, float]:
    if not (isinstance(value, tuple | list) and len(value) == 2):
        raise ValueError(f"{key} {value!r} is not a pair; give (low, high)")
    return value[0], value[1]


def _require(ok: bool, key: str, value: object, allowed: str) -> None:
    if not ok:
        raise ValueError(f"{key} {value!r} is out of range; allowed: {allowed}")


def generate_scene(
    width: int = 20,
    height: int = 20,
    *,
    seed: int,
    config: GeneratorConfig | None = None,
    name: str | None = None,
) -> Scene:
    """A random scene of ``width`` × ``height`` cells, the same for the same arguments.

    Widths and heights run from ``MIN_SIZE`` to ``MAX_SIZE`` independently; ``seed`` is any
    integer ≥ 0 and is stored in ``Scene.seed``; the name defaults to ``gen-WxH-sSEED``. The
    scene has three starts, near the south-west and south-east corners and the middle of the
    north edge, as in the shipped scenes. Raises ``ValueError`` for a bad argument and
    ``SceneGenerationError`` if no draw meets the guarantees (module docstring).
    """
    width = _check_int("width", width, MIN_SIZE, MAX_SIZE)
    height = _check_int("height", height, MIN_SIZE, MAX_SIZE)
    seed = _check_int("seed", seed, 0, None)
    if config is None:
        config = GeneratorConfig()
    elif not isinstance(config, GeneratorConfig):
        raise TypeError(f"config must be a GeneratorConfig, not {type(config).__name__}")
    if name is None:
        name = f"gen-{width}x{height}-s{seed}"
    elif not name or name != name.strip() or not name.isprintable():
        raise ValueError(
            f"name {name!r} is not a usable scene name; give a non-empty printable name "
            "without leading or trailing spaces"
        )
    # The size is part of the seed so that each size has its own stream of layouts.
    rng = np.random.default_rng([seed, width, height])
    best: Scene | None = None
    for _ in range(config.max_attempts):
        draft = _Draft(width, height, config, rng)
        grid, starts = draft.build()
        scene = Scene(name=name, grid=grid, starts=starts, cell_m=config.cell_m, seed=seed)
        if _violations(scene, config):
            continue
        if config.heat == "mixed":
            scene = mix_heat(scene, hot=draft.hot, cooled_share=config.cooled_share)
        if len(scene.victims) >= draft.victims_low:
            return scene
        if best is None or len(scene.victims) > len(best.victims):
            best = scene
    if best is not None:
        return best
    raise SceneGenerationError(
        f"no {width}×{height} scene for seed {seed} met the guarantees in "
        f"{config.max_attempts} attempts; relax the GeneratorConfig (fewer objects, less rubble)"
    )


def generate_scenes(
    out_dir: Path,
    *,
    count: int,
    width: int,
    height: int,
    seed: int,
    config: GeneratorConfig | None = None,
) -> list[Path]:
    """Write ``count`` generated scenes to ``out_dir/scene-<seed+i>.txt`` and return the paths.

    Scene ``i`` is ``generate_scene(width, height, seed=seed + i, config=config)``; the
    directory is created if needed and existing files of the same names are overwritten.
    """
    count = _check_int("count", count, 1, None)
    seed = _check_int("seed", seed, 0, None)
    scenes = [generate_scene(width, height, seed=seed + i, config=config) for i in range(count)]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return [save_scene(s, out_dir / f"scene-{s.seed}.txt") for s in scenes]


def _check_int(key: str, value: object, low: int, high: int | None) -> int:
    if isinstance(value, bool):
        raise TypeError(f"{key} must be an integer, not {value!r}")
    try:
        number = operator.index(value)  # type: ignore[arg-type]
    except TypeError:
        raise TypeError(f"{key} must be an integer, not {value!r}") from None
    if number < low or (high is not None and number > high):
        allowed = f"{low}..{high}" if high is not None else f"{low} or more"
        raise ValueError(f"{key} {number} is out of range; allowed: {allowed}")
    return number


@lru_cache(maxsize=64)
def _neighbours(width: int, height: int) -> tuple[tuple[int, ...], ...]:
    """For each flat cell index, the flat indices of its in-grid 4-neighbours."""
    out = []
    for y in range(height):
        for x in range(width):
            out.append(
                tuple(
                    (y + dy) * width + x + dx
                    for dx, dy in ((0, -1), (1, 0), (0, 1), (-1, 0))
                    if 0 <= x + dx < width and 0 <= y + dy < height
                )
            )
    return tuple(out)


class _Draft:
    """One attempt at a scene, kept in flat Python lists because the work is cell by cell."""

    def __init__(self, width: int, height: int, config: GeneratorConfig, rng: np.random.Generator):
        self.w, self.h, self.n = width, height, width * height
        self.cfg, self.rng = config, rng
        self.nbrs = _neighbours(width, height)
        self.g = [_OPEN] * self.n
        self.room = [False] * self.n
        scale = self.n / REFERENCE_AREA if config.scale_counts else 1.0

        def scaled(count: int, floor: int) -> int:
            return 0 if count == 0 else max(min(count, floor), round(count * scale))

        self.victims_low = scaled(config.victims[0], 3)
        self.victims_high = max(self.victims_low, scaled(config.victims[1], 3))
        self.decoys, self.hot = scaled(config.decoys, 1), scaled(config.hot_objects, 1)
        self.warm = scaled(config.warm_objects, 1) if config.heat == "mixed" else 0
        self.drops = scaled(config.drops, 1)
        self.rooms = self._around(config.rooms * scale)
        self.boundaries = self._around(config.boundaries * scale)

    def _around(self, mean: float) -> int:
        """A count drawn uniformly from about half to one and a half times ``mean``."""
        if mean <= 0:
            return 0
        return int(self.rng.integers(math.ceil(mean / 2), math.ceil(mean * 3 / 2) + 1))

    def build(self) -> tuple[np.ndarray, tuple[Pose, ...]]:
        """Lay out rubble, connect it, choose starts and place the objects."""
        self._rooms()
        self._boundaries()
        self._clutter()
        anchors = self._clear_anchors()
        self._connect(anchors[0])
        self.reach = [k <= _CLIMB for k in self.g]  # everything passable is connected now
        starts = tuple(self._start(x, y) for x, y in anchors)
        self.near_start = [False] * self.n
        for s in starts:
            for dy in (-1, 0, 1):
                for dx in (-1, 0, 1):
                    if 0 <= s.x + dx < self.w and 0 <= s.y + dy < self.h:
                        self.near_start[(s.y + dy) * self.w + s.x + dx] = True
        self._top_up_rubble()
        self._place_drops()
        self._place_victims(starts)
        self._place_others(_HOT, self.hot + self.warm)
        self._place_others(_DECOY, self.decoys)
        return np.array(self.g, dtype=np.uint8).reshape(self.h, self.w), starts

    # -- layout ----------------------------------------------------------------------------
    def _rooms(self) -> None:
        rng, w, h = self.rng, self.w, self.h
        placed: list[tuple[tuple[int, int, int, int], tuple[int, int, int, int]]] = []
        for _ in range(self.rooms):
            for _try in range(20):
                iw = int(rng.integers(3, min(7, w - 2) + 1))
                ih = int(rng.integers(3, min(7, h - 2) + 1))
                # x0 = -1 puts the west wall beyond the edge: the grid's edge closes the room.
                x0, y0 = int(rng.integers(-1, w - iw)), int(rng.integers(-1, h - ih))
                full = (x0, y0, x0 + iw + 1, y0 + ih + 1)
                inner = (x0 + 1, y0 + 1, x0 + iw, y0 + ih)
                # Rooms may share walls but not overlap, or they would not stay isolated.
                if any(_overlap(full, i) or _overlap(inner, f) for f, i in placed):
                    continue
                placed.append((full, inner))
                for y in range(max(y0, 0), min(full[3], h - 1) + 1):
                    for x in range(max(x0, 0), min(full[2], w - 1) + 1):
                        inside = inner[0] <= x <= inner[2] and inner[1] <= y <= inner[3]
                        self.room[y * w + x] = inside
                        self.g[y * w + x] = _OPEN if inside else _RUBBLE
                break

    def _boundaries(self) -> None:
        rng, w = self.rng, self.w
        for _ in range(self.boundaries):
            horizontal = bool(rng.random() < 0.5)
            along, across = (self.w, self.h) if horizontal else (self.h, self.w)
            length = int(rng.integers(min(6, along), min(15, along) + 1))
            thick = 2 if rng.random() < 0.3 else 1
            start = int(rng.integers(0, along - length + 1))
            if rng.random() < 0.4:  # C's boundaries run from an edge
                start = 0 if rng.random() < 0.5 else along - length
            offset = int(rng.integers(1, across - thick))
            for a in range(start, start + length):
                for b in range(offset, offset + thick):
                    self.g[b * w + a if horizontal else a * w + b] = _RUBBLE

    def _clutter(self) -> None:
        cfg, n, g, w, h = self.cfg, self.n, self.g, self.w, self.h
        want = {_RUBBLE: round(cfg.rubble_density * n), _CLIMB: round(cfg.climbable_density * n)}
        have = {_RUBBLE: g.count(_RUBBLE), _CLIMB: g.count(_CLIMB)}
        # Draw everything up front: 2n blobs are more than the budgets can need, and one
        # vector draw is far cheaper than thousands of scalar ones.
        blobs = 2 * n
        xs = self.rng.integers(0, w, blobs).tolist()
        ys = self.rng.integers(0, h, blobs).tolist()
        sizes = self.rng.choice([1, 2, 3, 4], blobs, p=[0.35, 0.3, 0.2, 0.15]).tolist()
        picks = self.rng.random(blobs).tolist()
        steps = self.rng.integers(0, 4, (blobs, 4)).tolist()
        for b in range(blobs):
            need_r, need_c = want[_RUBBLE] - have[_RUBBLE], want[_CLIMB] - have[_CLIMB]
            if need_r <= 0 and need_c <= 0:
                break
            kind = _RUBBLE if picks[b] * (max(need_r, 0) + max(need_c, 0)) < need_r else _CLIMB
            x, y = xs[b], ys[b]
            for step in steps[b][: sizes[b]]:
                if g[y * w + x] == _OPEN:
                    g[y * w + x] = kind
                    have[kind] += 1
                dx, dy = ((0, -1), (1, 0), (0, 1), (-1, 0))[step]
                x, y = min(max(x + dx, 0), w - 1), min(max(y + dy, 0), h - 1)

    def _clear_anchors(self) -> list[tuple[int, int]]:
        """The start cells (as in A, B, C: two southern corners, middle of the north edge)."""
        rng, w, h = self.rng, self.w, self.h
        anchors = [
            (0, h - 1 - int(rng.integers(0, 2))),
            (w - 1, h - 1 - int(rng.integers(0, 2))),
            (w // 2 + int(rng.integers(-1, 2)), int(rng.integers(0, 2))),
        ]
        for x, y in anchors:
            i = y * w + x
            for j in (i, *self.nbrs[i]):  # room to turn and leave, never boxed in
                self.g[j] = _OPEN
        return anchors

    def _connect(self, root_xy: tuple[int, int]) -> None:
        """Tunnel every passable pocket to the root's region along its cheapest path.

        Dijkstra from the root: stepping on passable cells costs 0, on rubble 1 plus a
        random jitter, so each pocket gets one entrance (through a one-cell wall, one cell)
        at a random place along its wall.
        """
        g, nbrs, n = self.g, self.nbrs, self.n
        root = root_xy[1] * self.w + root_xy[0]
        cost = (1 + 0.5 * self.rng.random(n)).tolist()
        climb = (self.rng.random(n) < self.cfg.climbable_door_share).tolist()
        dist = [math.inf] * n
        parent = [-1] * n
        dist[root] = 0.0
        heap = [(0.0, root)]
        while heap:
            d, i = heapq.heappop(heap)
            if d > dist[i]:
                continue
            for j in nbrs[i]:
                nd = d if g[j] <= _CLIMB else d + cost[j]
                if nd < dist[j]:
                    dist[j], parent[j] = nd, i
                    heapq.heappush(heap, (nd, j))
        done = [False] * n
        done[root] = True
        for i in range(n):
            if g[i] > _CLIMB or done[i]:
                continue
            chain = []
            while not done[i]:
                chain.append(i)
                i = parent[i]
            for j in chain:
                done[j] = True
                if g[j] == _RUBBLE:
                    g[j] = _CLIMB if climb[j] else _OPEN

    def _start(self, x: int, y: int) -> Pose:
        """A start facing a passable cell (open floor if there is one), as the shipped ones."""
        ahead = {
            d: self.g[(y + d.dy) * self.w + x + d.dx]
            for d in Heading
            if 0 <= x + d.dx < self.w and 0 <= y + d.dy < self.h
        }
        choices = [d for d, k in ahead.items() if k == _OPEN] or list(ahead)
        return Pose(x, y, choices[int(self.rng.integers(0, len(choices)))])

    # -- objects ---------------------------------------------------------------------------
    def _reach_around(self, i: int) -> int:
        return sum(self.reach[j] for j in self.nbrs[i])

    def _simple(self, i: int) -> bool:
        """Whether making reachable cell ``i`` impassable keeps the reachable area connected.

        True when its passable 4-neighbours all lie on one run of passable cells around it:
        any path through ``i`` can then go round it.
        """
        x, y = i % self.w, i // self.w
        ring = [
            0 <= x + dx < self.w and 0 <= y + dy < self.h and self.reach[(y + dy) * self.w + x + dx]
            for dx, dy in _RING
        ]
        if all(ring):
            return True
        if not any(ring[0::2]):
            return False
        first_gap = ring.index(False)
        runs, in_run, touches = 0, False, False
        for k in range(1, 9):
            cell = (first_gap + k) % 8
            if ring[cell]:
                in_run, touches = True, touches or cell % 2 == 0
            else:
                runs += in_run and touches
                in_run, touches = False, False
        return runs == 1

    def _can_take(self, i: int) -> bool:
        """Whether an object may go on cell ``i`` without hiding anything or cutting the area."""
        if self.near_start[i]:
            return False
        if self.g[i] == _RUBBLE:
            return self._reach_around(i) > 0
        if not self.reach[i] or not self._simple(i):
            return False
        # A placed object must keep a reachable neighbour other than this cell.
        return all(self.g[j] <= _RUBBLE or self._reach_around(j) > 1 for j in self.nbrs[i])

    def _put(self, i: int, kind: int) -> None:
        self.g[i] = kind
        self.reach[i] = False

    def _in_order(self, cells: list[int], weights: np.ndarray | None = None) -> list[int]:
        """``cells`` in a random order, heavier first on average (Efraimidis–Spirakis keys)."""
        if not cells:
            return []
        if weights is None:
            return [cells[k] for k in self.rng.permutation(len(cells)).tolist()]
        keys = np.log(self.rng.random(len(cells))) / weights
        return [cells[k] for k in np.argsort(-keys, kind="stable").tolist()]

    def _top_up_rubble(self) -> None:
        """Put back the rubble the tunnels and start corners took, next to rubble first."""
        missing = round(self.cfg.rubble_density * self.n) - self.g.count(_RUBBLE)
        cells = [i for i in range(self.n) if self.g[i] == _OPEN and not self.near_start[i]]
        if missing <= 0 or not cells:
            return
        weights = np.array([1 + 3 * any(self.g[j] == _RUBBLE for j in self.nbrs[i]) for i in cells])
        for i in self._in_order(cells, weights.astype(float)):
            if missing == 0:
                break
            if self._simple(i):
                self._put(i, _RUBBLE)
                missing -= 1

    def _place_drops(self) -> None:
        placed: list[int] = []
        cells = [i for i in range(self.n) if self.g[i] == _OPEN]
        for i in self._in_order(cells):
            if len(placed) == self.drops:
                break
            # An open-floor hazard the robot can drive into from at least two sides.
            x, y = i % self.w, i // self.w
            if (
                self._reach_around(i) >= 2
                and self._can_take(i)
                and all(max(abs(x - j % self.w), abs(y - j // self.w)) > 1 for j in placed)
            ):
                self._put(i, _DROP)
                placed.append(i)

    def _place_victims(self, starts: tuple[Pose, ...]) -> None:
        w, h, reach = self.w, self.h, self.reach
        dist = self._distances([s.y * w + s.x for s in starts])
        far = max(max(dist), 1)
        cells, scores = [], []
        for i in range(self.n):
            around = self._reach_around(i)
            # Rubble niches bordering the area, and dead ends of it: the hard-to-reach places.
            if self.near_start[i] or not (
                (self.g[i] == _RUBBLE and around > 0) or (reach[i] and around == 1)
            ):
                continue
            x, y = i % w, i // w
            enclosed = 4 - around  # the grid's edge encloses like rubble
            corner = min(x, w - 1 - x) <= 1 and min(y, h - 1 - y) <= 1
            in_room = self.room[i] or any(self.room[j] for j in self.nbrs[i])
            steps = min(dist[j] for j in self.nbrs[i] if reach[j] and j != i) + 1
            cells.append(i)
            scores.append(1.2 * (enclosed - 1) + 1.5 * in_room + 1.5 * corner + 2.0 * steps / far)
        target = int(self.rng.integers(self.victims_low, self.victims_high + 1))
        spacing = self.cfg.victim_spacing
        placed: list[int] = []
        for i in self._in_order(cells, np.exp(np.array(scores))):
            if len(placed) == target:
                break
            x, y = i % w, i // w
            if (self.g[i] == _RUBBLE or self._reach_around(i) == 1) and (
                self._can_take(i)
                and all(abs(x - j % w) + abs(y - j // w) >= spacing for j in placed)
            ):
                self._put(i, _VICTIM)
                placed.append(i)
        # Stochastic rounding keeps the expected buried share exact for any victim count.
        share = self.cfg.buried_share * len(placed)
        buried = int(share) + int(self.rng.random() < share - int(share))
        for k in self.rng.choice(len(placed), buried, replace=False).tolist():
            self.g[placed[k]] = _BURIED

    def _place_others(self, kind: int, count: int) -> None:
        """Hot objects and decoys: anywhere the robot meets them, rubble niche or open floor."""
        cells = [i for i in range(self.n) if self.g[i] in (_OPEN, _RUBBLE)]
        placed = 0
        for i in self._in_order(cells):
            if placed == count:
                break
            if self._can_take(i):
                self._put(i, kind)
                placed += 1

    def _distances(self, sources: list[int]) -> list[int]:
        """Steps from the nearest source to each reachable cell (-1 elsewhere)."""
        dist = [-1] * self.n
        queue = deque(s for s in sources if self.reach[s])
        for s in queue:
            dist[s] = 0
        while queue:
            i = queue.popleft()
            for j in self.nbrs[i]:
                if self.reach[j] and dist[j] < 0:
                    dist[j] = dist[i] + 1
                    queue.append(j)
        return dist


def _overlap(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> bool:
    return a[0] <= b[2] and b[0] <= a[2] and a[1] <= b[3] and b[1] <= a[3]


def _violations(scene: Scene, config: GeneratorConfig) -> list[str]:
    """Which guarantees ``scene`` breaks (empty when it may be returned)."""
    problems = []
    reach = scene.reachable
    h, w = reach.shape

    def touches(x: int, y: int) -> bool:
        return any(
            0 <= x + d.dx < w and 0 <= y + d.dy < h and reach[y + d.dy, x + d.dx] for d in Heading
        )

    cells = {(s.x, s.y) for s in scene.starts}
    if len(cells) != len(scene.starts):
        problems.append("two starts share a cell")
    if any(scene.kind(x, y) is not CellKind.OPEN for x, y in cells):
        problems.append("a start is not on open floor")
    first = scene.reachable_from(scene.starts[0])
    if not all(first[y, x] for x, y in cells):
        problems.append("the starts are not connected")
    if not all(touches(x, y) for x, y in scene.victims):
        problems.append("a victim does not border the reachable area")
    for y, x in zip(*np.nonzero(scene.grid == _DROP), strict=True):
        if not touches(int(x), int(y)):
            problems.append("a drop does not border the reachable area")
        if any(max(abs(int(x) - sx), abs(int(y) - sy)) <= 1 for sx, sy in cells):
            problems.append("a drop is next to a start")
    low, high = config.reachable_share
    if not low <= reach.mean() <= high:
        problems.append(f"reachable share {reach.mean():.2f} is outside {low}..{high}")
    return problems
