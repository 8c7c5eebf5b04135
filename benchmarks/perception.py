"""How well and how fast the robot perceives: terrain classes and victim calls on simulated frames.

Terrain: 1,000 noisy depth frames per true class (open, climbable, non-climbable, drop), each
the cell ahead of a robot on a passable cell of a generated scene, through
``classify_terrain``; non-climbable frames are the kinds as they occur (rubble heaps, the
walls beyond the grid, victims, decoys, hot objects). Figures: per-class accuracy and the
confusion matrix. Victims: 1,000 noisy thermal frames per case, the robot in the cell next
to the source and facing it (visible victim, buried victim, decoy, hot object) or facing open
floor, with nothing else warm in view, through ``estimate_victim`` and ``call``. Figures: the
share of the expected call (tag, ask, dismiss, dismiss, dismiss), the range of ``p`` per case,
and the mean ``p`` of a victim straight ahead 1–4 cells away. Poses cycle over generated
scenes (at most 20 poses of a class or case from one scene); a pose seen again gets fresh
sensor noise.

Speed, single core, frames/s, against baselines measured in the same run: ``classify_terrain``
against a plain ``numpy.linalg.lstsq`` plane fit over the returns (the fit alone, no
classification), ``estimate_victim`` against the same h and s found with
``scipy.ndimage.label``. Targets: every class and case ≥ 99 % right; both functions
≥ 5,000 frames/s, so that perception never slows the simulator's 5,000 sensed steps/s.

Victims that can be mistaken (``_perception_mistakes``): on generated scenes with warm
objects in the human band, cooled and partly buried victims and a real sensor (``--heat
mixed``, and the shipped make-up ``plain`` for contrast), the ROC and precision / recall of
``p = f(h, s)`` over candidates, and victims found, missed and false tags of the robot alone,
with the lab's console-only operator and with the oracle. ``--only mistakes`` runs this part
alone.

    python benchmarks/perception.py [--frames 1000] [--seconds 2] [--json PATH]
        [--only all|mistakes] [--heat mixed,plain] [--mistake-scenes 30]
        [--mistake-frames 3] [--run-scenes 10]
"""

from __future__ import annotations

import os

# One core: keep numpy's thread pools from spreading a figure over several.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import itertools  # noqa: E402
import sys  # noqa: E402
from collections.abc import Callable, Iterator  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.progress import Progress  # noqa: E402
from rich.table import Table  # noqa: E402
from scipy import ndimage  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import calls_per_second, report  # noqa: E402
from _perception_mistakes import show as show_mistakes  # noqa: E402
from _perception_mistakes import study as mistake_study  # noqa: E402

import sim  # noqa: E402
from server.deliberation.terrain import TerrainClass, classify_terrain  # noqa: E402
from server.deliberation.victims import VictimCall, call, estimate_victim  # noqa: E402
from sim import CellKind, Heading, Pose  # noqa: E402
from sim.sensors import Sensors, ThermalSensor  # noqa: E402

ACCURACY_TARGET = 0.99
SPEED_TARGET = 5_000.0
AMBIENT_K = 293.0

TRUE_CLASS = {
    CellKind.OPEN: TerrainClass.OPEN,
    CellKind.CLIMBABLE: TerrainClass.CLIMBABLE,
    CellKind.RUBBLE: TerrainClass.NON_CLIMBABLE,  # heaps, and the walls beyond the grid
    CellKind.VICTIM: TerrainClass.NON_CLIMBABLE,
    CellKind.BURIED_VICTIM: TerrainClass.NON_CLIMBABLE,
    CellKind.DECOY: TerrainClass.NON_CLIMBABLE,
    CellKind.HOT: TerrainClass.NON_CLIMBABLE,
    CellKind.DROP: TerrainClass.DROP,
}
VICTIM_CASES = {
    "visible victim": (CellKind.VICTIM, VictimCall.TAG),
    "buried victim": (CellKind.BURIED_VICTIM, VictimCall.ASK),
    "decoy": (CellKind.DECOY, VictimCall.DISMISS),
    "hot object": (CellKind.HOT, VictimCall.DISMISS),
    "open floor": (CellKind.OPEN, VictimCall.DISMISS),
}


@dataclasses.dataclass
class World:
    """One generated scene with its sensors (noise seeded by the scene's seed)."""

    scene: sim.Scene
    sensors: Sensors


def worlds() -> Iterator[World]:
    """Generated 20 × 20 scenes, seeds 0, 1, 2, … (their cell side is the shipped 0.9165 m)."""
    for seed in itertools.count():
        scene = sim.generate_scene(seed=seed, name=f"perception-{seed}")
        yield World(scene, Sensors(scene, seed=10_000 + seed, noise=True))


def nothing_else_warm(world: World, pose: Pose, target: tuple[int, int] | None) -> bool:
    """Whether the noise-free thermal frame from ``pose`` shows no heat but ``target``'s."""
    if target is None:
        thermal = world.sensors.thermal
    else:
        grid = world.scene.grid.copy()
        grid[target[1], target[0]] = CellKind.OPEN
        thermal = ThermalSensor(dataclasses.replace(world.scene, grid=grid))
    return float(thermal.clean(pose).max()) < AMBIENT_K + 0.5


def collect(
    frames: int, max_scenes: int, progress: Progress
) -> tuple[dict[TerrainClass, list[np.ndarray]], dict[str, list[np.ndarray]], dict, float]:
    """Depth frames per true terrain class and thermal frames per victim case.

    Scenes are scanned until every class and case has ``frames`` distinct poses (or
    ``max_scenes`` were scanned), taking at most ``frames // 50`` poses of a class or case
    from one scene so that many scenes contribute. Each depth pose is read once; thermal
    poses are read round-robin, with fresh noise, until there are ``frames`` frames.
    """
    per_scene = max(1, frames // 50)
    depth_poses: dict[TerrainClass, list[tuple[World, Pose]]] = {c: [] for c in TerrainClass}
    heat_poses: dict[str, list[tuple[World, Pose]]] = {c: [] for c in VICTIM_CASES}
    kind_case = {kind: case for case, (kind, _) in VICTIM_CASES.items()}
    kinds: dict[str, dict[str, int]] = {c.value: {} for c in TerrainClass}
    task = progress.add_task("scanning scenes", total=max_scenes)
    scenes, cell_mm = 0, 0.0
    for world in itertools.islice(worlds(), max_scenes):
        scenes += 1
        progress.advance(task)
        scene = world.scene
        cell_mm = scene.cell_m * 1000.0
        taken: dict[object, int] = {}
        poses = [
            Pose(x, y, heading)
            for y in range(scene.height)
            for x in range(scene.width)
            if scene.kind(x, y).passable
            for heading in Heading
        ]
        order = np.random.default_rng(scenes).permutation(len(poses))
        for i in order:
            pose = poses[int(i)]
            ahead = pose.ahead()
            kind = scene.kind(*ahead)
            cls = TRUE_CLASS[kind]
            if len(depth_poses[cls]) < frames and taken.get(cls, 0) < per_scene:
                depth_poses[cls].append((world, pose))
                taken[cls] = taken.get(cls, 0) + 1
                wall = not scene.in_bounds(*ahead)
                name = "wall" if wall else kind.name.lower()
                kinds[cls.value][name] = kinds[cls.value].get(name, 0) + 1
            case = kind_case.get(kind)
            if (
                case is not None
                and len(heat_poses[case]) < frames
                and taken.get(case, 0) < per_scene
                and nothing_else_warm(world, pose, None if kind is CellKind.OPEN else ahead)
            ):
                heat_poses[case].append((world, pose))
                taken[case] = taken.get(case, 0) + 1
        if all(len(v) >= frames for v in depth_poses.values()) and all(
            len(v) >= frames for v in heat_poses.values()
        ):
            break
    progress.update(task, completed=max_scenes)
    depth = {
        c: [w.sensors.read(p).depth_mm for w, p in itertools.islice(itertools.cycle(v), frames)]
        for c, v in depth_poses.items()
    }
    thermal = {
        c: [w.sensors.read(p).thermal_k for w, p in itertools.islice(itertools.cycle(v), frames)]
        for c, v in heat_poses.items()
    }
    sources = {
        "scenes": scenes,
        "distinct_depth_poses": {c.value: len(v) for c, v in depth_poses.items()},
        "depth_cell_kinds": kinds,
        "distinct_thermal_poses": {c: len(v) for c, v in heat_poses.items()},
    }
    return depth, thermal, sources, cell_mm


def distance_curve(repeats: int = 50) -> dict[str, dict[int, float]]:
    """Mean p of a victim straight ahead, 1–4 cells away down an open corridor."""
    out: dict[str, dict[int, float]] = {}
    for char, name in (("V", "visible victim"), ("v", "buried victim")):
        out[name] = {}
        for distance in (1, 2, 3, 4):
            rows = [f".{char}."] + ["..."] * (distance + 1)
            scene = sim.parse_scene(
                f"# scene: corridor\n# start: 1 {distance} N\n" + "\n".join(rows) + "\n"
            )
            sensors = Sensors(scene, seed=distance, noise=True)
            pose = Pose(1, distance, Heading.N)
            ps = [estimate_victim(sensors.read(pose).thermal_k).p for _ in range(repeats)]
            out[name][distance] = float(np.mean(ps))
    return out


def rate(work: Callable[[np.ndarray], object], frames: list[np.ndarray], seconds: float) -> float:
    """Frames of ``frames`` (cycled) through ``work`` per second over about ``seconds``."""
    for frame in frames[:50]:
        work(frame)  # warm up
    cycle = itertools.cycle(frames)
    return calls_per_second(lambda: work(next(cycle)), seconds, batch=100)


def lstsq_plane(cell_mm: float) -> Callable[[np.ndarray], object]:
    """Baseline: the plane fit alone, with ``numpy.linalg.lstsq`` over the returns."""
    rows, cols = 24, 32
    u = ((np.arange(cols) + 0.5) / cols - 0.5) * cell_mm
    v = (0.5 - (np.arange(rows) + 0.5) / rows) * cell_mm
    uu, vv = np.meshgrid(u, v)
    design = np.column_stack([uu.ravel(), vv.ravel(), np.ones(rows * cols)])

    def fit(depth_mm: np.ndarray) -> object:
        d = depth_mm.ravel().astype(np.float64)
        valid = d > 0
        return np.linalg.lstsq(design[valid], 1000.0 - d[valid], rcond=None)

    return fit


def scipy_heat(thermal_k: np.ndarray) -> tuple[bool, float]:
    """Baseline: h and s of the same largest 8-connected human-band region (hot rims
    dropped) with ``scipy.ndimage``."""
    above = thermal_k > 313.0
    band = (thermal_k >= 303.0) & ~above
    band &= ~ndimage.binary_dilation(above, structure=np.ones((3, 3), bool))
    labels, count = ndimage.label(band, structure=np.ones((3, 3), bool))
    if count == 0:
        return False, 0.0
    largest = int(np.bincount(labels.ravel())[1:].max())
    return largest >= 4, largest / thermal_k.size


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=1000, help="frames per class and case")
    parser.add_argument("--seconds", type=float, default=2.0, help="time per speed figure")
    parser.add_argument("--max-scenes", type=int, default=400, help="generated scenes to scan")
    parser.add_argument("--json", metavar="PATH", help="write the results as JSON")
    parser.add_argument("--only", choices=("all", "mistakes"), default="all")
    parser.add_argument("--heat", default="mixed,plain", help="generated heat mixes, in order")
    parser.add_argument("--mistake-scenes", type=int, default=30, help="scenes of candidates")
    parser.add_argument("--mistake-frames", type=int, default=3, help="frames per look")
    parser.add_argument("--run-scenes", type=int, default=10, help="scenes of runs (× 3 starts)")
    args = parser.parse_args()
    heats = tuple(h.strip() for h in args.heat.split(","))
    for heat in heats:
        if heat not in ("mixed", "plain"):
            parser.error(f"--heat {args.heat!r}: {heat!r} is not a heat mix; give mixed, plain")
    for name in ("mistake_scenes", "mistake_frames", "run_scenes"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be at least 1")
    with Progress(transient=True) as progress:
        mistakes = mistake_study(
            heats, args.mistake_scenes, args.mistake_frames, args.run_scenes, progress
        )
    mistake_rows = show_mistakes(Console(), mistakes)
    if args.only == "mistakes":
        report("perception", mistake_rows, {"mistakes": mistakes}, {}, args.json)
        return 0

    with Progress(transient=True) as progress:
        depth, thermal, sources, cell_mm = collect(args.frames, args.max_scenes, progress)

    # Terrain: confusion matrix, true class × predicted class.
    classes = list(TerrainClass)
    matrix = {t.value: {p.value: 0 for p in classes} for t in classes}  # [true][predicted]
    for true, frames in depth.items():
        for frame in frames:
            matrix[true.value][classify_terrain(frame, cell_mm=cell_mm).terrain.value] += 1
    accuracy = {t.value: matrix[t.value][t.value] / len(depth[t]) for t in classes}

    table = Table(title="terrain: true class (rows) × classify_terrain (columns)")
    table.add_column("true \\ predicted")
    for p in classes:
        table.add_column(p.value, justify="right")
    for t in classes:
        table.add_row(t.value, *(f"{matrix[t.value][p.value]:,}" for p in classes))
    Console().print(table)

    # Victims: the call per case, and the range of p.
    calls: dict[str, dict[str, int]] = {}
    p_range: dict[str, tuple[float, float]] = {}
    correct: dict[str, float] = {}
    for case, frames in thermal.items():
        expected = VICTIM_CASES[case][1]
        ps = [estimate_victim(f).p for f in frames]
        counted = {c.value: 0 for c in VictimCall}
        for probability in ps:
            counted[call(probability).value] += 1
        calls[case] = counted
        p_range[case] = (min(ps), max(ps))
        correct[case] = counted[expected.value] / len(frames)
    table = Table(title="victims: the robot next to the source, facing it")
    for column in ("case", "expected", "tag", "ask", "dismiss", "p min", "p max"):
        table.add_column(column, justify="left" if column in ("case", "expected") else "right")
    for case, counted in calls.items():
        low, high = p_range[case]
        table.add_row(
            case,
            VICTIM_CASES[case][1].value,
            *(f"{counted[c.value]:,}" for c in VictimCall),
            f"{low:.3f}",
            f"{high:.3f}",
        )
    Console().print(table)
    by_distance = distance_curve()
    table = Table(title="mean p of a victim straight ahead, by distance (cells)")
    table.add_column("case")
    for d in (1, 2, 3, 4):
        table.add_column(str(d), justify="right")
    for name, curve in by_distance.items():
        table.add_row(name, *(f"{curve[d]:.3f}" for d in (1, 2, 3, 4)))
    Console().print(table)

    # Speed.
    depth_pool = [f for frames in depth.values() for f in frames[:500]]
    thermal_pool = [f for frames in thermal.values() for f in frames[:500]]
    terrain_fps = rate(lambda f: classify_terrain(f, cell_mm=cell_mm), depth_pool, args.seconds)
    lstsq_fps = rate(lstsq_plane(cell_mm), depth_pool, args.seconds)
    victim_fps = rate(estimate_victim, thermal_pool, args.seconds)
    scipy_fps = rate(scipy_heat, thermal_pool, args.seconds)
    # The baseline must agree with estimate_victim, or it measures something else.
    for frame in thermal_pool:
        mine, theirs = estimate_victim(frame), scipy_heat(frame)
        assert (mine.human, mine.size) == theirs, "baseline disagrees with estimate_victim"

    rows: list[tuple[str, float, str, str]] = []
    for t in classes:
        rows.append((f"terrain accuracy: {t.value}", 100 * accuracy[t.value], "%", "target ≥ 99"))
    for case, share in correct.items():
        rows.append(
            (
                f"victim call: {case} → {VICTIM_CASES[case][1].value}",
                100 * share,
                "%",
                "target ≥ 99",
            )
        )
    rows += mistake_rows
    rows += [
        ("classify_terrain", terrain_fps, "frames/s", f"target ≥ {SPEED_TARGET:,.0f}"),
        ("baseline: numpy lstsq plane fit", lstsq_fps, "frames/s", "the fit alone"),
        ("estimate_victim", victim_fps, "frames/s", f"target ≥ {SPEED_TARGET:,.0f}"),
        ("baseline: scipy.ndimage.label", scipy_fps, "frames/s", "same h and s"),
    ]
    report(
        "perception",
        rows,
        figures={
            "frames_per_class": args.frames,
            "sources": sources,
            "terrain_confusion": matrix,
            "terrain_accuracy": accuracy,
            "victim_calls": calls,
            "victim_call_accuracy": correct,
            "victim_p_range": {c: list(r) for c, r in p_range.items()},
            "victim_p_by_distance": by_distance,
            "mistakes": mistakes,
            "classify_terrain_frames_per_s": terrain_fps,
            "estimate_victim_frames_per_s": victim_fps,
            "targets": {
                "accuracy": ACCURACY_TARGET,
                "frames_per_s": SPEED_TARGET,
            },
        },
        baseline={
            "numpy_lstsq_plane_fit_frames_per_s": lstsq_fps,
            "scipy_label_heat_frames_per_s": scipy_fps,
        },
        json_path=args.json,
    )
    ok = (
        min(accuracy.values()) >= ACCURACY_TARGET
        and min(correct.values()) >= ACCURACY_TARGET
        and terrain_fps >= SPEED_TARGET
        and victim_fps >= SPEED_TARGET
    )
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
