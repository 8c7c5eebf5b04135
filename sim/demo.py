"""A scripted tour of a scene that writes what the robot's sensors see as PNG files.

The robot drives (through ``World.step``, so slips and turns are real) to a free neighbour of
each victim, decoy, hot object, drop, climbable and non-climbable cell in turn, faces it and
takes a snapshot: front and rear cameras, the thermal image, the depth profile ahead, and a
map of the scene with the robot's trail, each as its own PNG plus one dashboard per stop.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.geometry import Heading, Pose
from sim.imaging import depth_image, stack, thermal_image, tile, upscale, write_png
from sim.scene import CellKind, Scene
from sim.sensors import Sensors
from sim.world import Move, Outcome, World

__all__ = ["DemoStop", "map_image", "run_demo"]

_MAP_COLOURS = {
    CellKind.OPEN: (205, 200, 190),
    CellKind.CLIMBABLE: (170, 130, 80),
    CellKind.RUBBLE: (70, 60, 55),
    CellKind.DROP: (10, 10, 10),
    CellKind.VICTIM: (40, 200, 60),
    CellKind.BURIED_VICTIM: (120, 220, 120),
    CellKind.HOT: (240, 80, 20),
    CellKind.DECOY: (220, 30, 60),
}
_ORDER = (
    CellKind.VICTIM,
    CellKind.BURIED_VICTIM,
    CellKind.DECOY,
    CellKind.HOT,
    CellKind.DROP,
    CellKind.CLIMBABLE,
    CellKind.RUBBLE,
)


@dataclass(frozen=True, slots=True)
class DemoStop:
    """One snapshot: where the robot stood, what it faced, and the files written."""

    index: int
    pose: Pose
    facing: CellKind
    files: tuple[Path, ...]


def map_image(scene: Scene, trail: list[Pose], *, scale: int = 12) -> np.ndarray:
    """A top-down picture of the scene (row 0 at the top) with the robot's trail."""
    palette = np.array([_MAP_COLOURS[k] for k in CellKind], dtype=np.uint8)
    image = upscale(palette[scene.grid], scale)
    for p in trail[:-1]:
        c = slice(p.y * scale + scale // 3, p.y * scale + 2 * scale // 3)
        image[c, p.x * scale + scale // 3 : p.x * scale + 2 * scale // 3] = (60, 110, 230)
    if trail:
        p = trail[-1]
        y0, x0 = p.y * scale, p.x * scale
        image[y0 + 2 : y0 + scale - 2, x0 + 2 : x0 + scale - 2] = (30, 60, 220)
        # A notch on the side the robot faces.
        cy, cx = y0 + scale // 2, x0 + scale // 2
        ny, nx = cy + p.heading.dy * (scale // 2 - 2), cx + p.heading.dx * (scale // 2 - 2)
        image[min(cy, ny) - 1 : max(cy, ny) + 2, min(cx, nx) - 1 : max(cx, nx) + 2] = 255
    return image


def _path(scene: Scene, start: tuple[int, int], goals: set[tuple[int, int]]) -> list:
    """Shortest 4-connected path over passable cells from ``start`` to any goal."""
    previous: dict[tuple[int, int], tuple[int, int] | None] = {start: None}
    queue = deque([start])
    while queue:
        cell = queue.popleft()
        if cell in goals:
            path = [cell]
            while (back := previous[path[-1]]) is not None:
                path.append(back)
            return path[::-1]
        for d in Heading:
            nxt = (cell[0] + d.dx, cell[1] + d.dy)
            if nxt not in previous and scene.kind(*nxt).passable:
                previous[nxt] = cell
                queue.append(nxt)
    return []


def _face(world: World, heading: Heading) -> Iterator[Pose]:
    while world.pose.heading is not heading:
        turn = (heading - world.pose.heading) % 4
        world.step(Move.ROTATE_RIGHT if turn in (1, 2) else Move.ROTATE_LEFT)
        yield world.pose


def _drive(world: World, path: list[tuple[int, int]]) -> Iterator[Pose]:
    for x, y in path[1:]:
        heading = next(h for h in Heading if (world.pose.x + h.dx, world.pose.y + h.dy) == (x, y))
        yield from _face(world, heading)
        for _ in range(20):  # climbable rubble may make the wheels slip: try again
            if world.step(Move.FORWARD).outcome is not Outcome.STUCK:
                break
        yield world.pose


def _targets(scene: Scene, reachable: np.ndarray) -> list[tuple[CellKind, int, int]]:
    """One cell of each kind worth seeing that a reachable neighbour can face."""
    chosen = []
    for kind in _ORDER:
        ys, xs = np.nonzero(scene.grid == kind)
        for x, y in zip(xs.tolist(), ys.tolist(), strict=True):
            near = [
                (x - d.dx, y - d.dy)
                for d in Heading
                if scene.in_bounds(x - d.dx, y - d.dy) and reachable[y - d.dy, x - d.dx]
            ]
            if near:
                chosen.append((kind, x, y))
                break
    return chosen


def run_demo(
    scene: Scene,
    out_dir: str | Path,
    *,
    start: int = 0,
    seed: int = 0,
    on_stop: Callable[[DemoStop], None] | None = None,
) -> list[DemoStop]:
    """Tour ``scene`` from start ``start`` and write snapshots into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    world = World(scene, start, seed=seed)
    sensors = Sensors(scene, seed=seed)
    trail = [world.pose]
    stops: list[DemoStop] = []
    reachable = scene.reachable_from(world.pose)
    for kind, tx, ty in _targets(scene, reachable):
        goals = {
            (tx - d.dx, ty - d.dy)
            for d in Heading
            if scene.in_bounds(tx - d.dx, ty - d.dy) and reachable[ty - d.dy, tx - d.dx]
        }
        trail.extend(_drive(world, _path(scene, (world.pose.x, world.pose.y), goals)))
        if world.fallen:
            break
        heading = next(h for h in Heading if world.pose.turned(h).ahead() == (tx, ty))
        trail.extend(_face(world, heading))
        stops.append(_snapshot(len(stops), kind, world.pose, scene, sensors, trail, out))
        if on_stop is not None:
            on_stop(stops[-1])
    return stops


def _snapshot(
    index: int,
    kind: CellKind,
    pose: Pose,
    scene: Scene,
    sensors: Sensors,
    trail: list[Pose],
    out: Path,
) -> DemoStop:
    reading = sensors.read(pose)
    views = {
        "front": sensors.camera(pose),
        "rear": sensors.camera(pose, rear=True),
        "thermal": upscale(thermal_image(reading.thermal_k), 8),
        "depth": upscale(depth_image(reading.depth_mm), 8),
        "map": map_image(scene, trail),
    }
    stem = f"{index:02d}-{kind.name.lower()}"
    files = [write_png(out / f"{stem}-{name}.png", image) for name, image in views.items()]
    dashboard = stack(
        [
            tile([upscale(views["front"], 2), upscale(views["rear"], 2)]),
            tile([views["thermal"], views["depth"], views["map"]]),
        ]
    )
    files.append(write_png(out / f"{stem}-dashboard.png", dashboard))
    return DemoStop(index, pose, kind, tuple(files))
