"""The scene generator: every scene keeps the guarantees training relies on, deterministically."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.generator import (
    MAX_SIZE,
    MIN_SIZE,
    GeneratorConfig,
    SceneGenerationError,
    generate_scene,
    generate_scenes,
)
from sim.scene import CellKind, Scene
from sim.scene_io import format_scene, load_scene, parse_scene

SIZES = st.integers(MIN_SIZE, MAX_SIZE)
SEEDS = st.integers(0, 2**32 - 1)


def borders(mask: np.ndarray, x: int, y: int) -> bool:
    """Whether cell (x, y) is 4-adjacent to a cell of ``mask``."""
    h, w = mask.shape
    steps = ((1, 0), (-1, 0), (0, 1), (0, -1))
    return any(0 <= x + dx < w and 0 <= y + dy < h and mask[y + dy, x + dx] for dx, dy in steps)


def faced_from(scene: Scene, x: int, y: int) -> int:
    """How many reachable cells the robot can face cell (x, y) from."""
    steps = ((1, 0), (-1, 0), (0, 1), (0, -1))
    return sum(
        bool(scene.in_bounds(x + dx, y + dy) and scene.reachable[y + dy, x + dx])
        for dx, dy in steps
    )


def assert_guarantees(scene: Scene) -> None:
    """The hard guarantees of ``generate_scene``, checked from the scene alone."""
    reach = scene.reachable
    cells = [(s.x, s.y) for s in scene.starts]
    assert len(scene.starts) == 3
    assert len(set(cells)) == 3, "starts must be distinct cells"
    for start in scene.starts:
        assert scene.kind(start.x, start.y) is CellKind.OPEN
        region = scene.reachable_from(start)
        assert all(region[y, x] for x, y in cells), f"{start} does not reach every start"
        assert scene.kind(*start.ahead()).passable, f"{start} faces a wall"
    for x, y in scene.victims:
        assert borders(reach, x, y), f"victim at {x},{y} cannot be faced from a reachable cell"
    for y, x in zip(*np.nonzero(scene.grid == CellKind.DROP), strict=True):
        assert borders(reach, int(x), int(y)), f"drop at {x},{y} is no hazard"
        assert all(max(abs(int(x) - sx), abs(int(y) - sy)) > 1 for sx, sy in cells)
    assert 0.55 <= reach.mean() <= 0.80


@settings(max_examples=40, deadline=None)
@given(width=SIZES, height=SIZES, seed=SEEDS)
def test_every_scene_keeps_the_guarantees_and_round_trips(width: int, height: int, seed: int):
    scene = generate_scene(width, height, seed=seed)
    assert scene.grid.shape == (height, width)
    assert scene.seed == seed
    assert scene.name == f"gen-{width}x{height}-s{seed}"
    assert_guarantees(scene)
    assert scene.victims, "every scene has something to find"
    assert parse_scene(format_scene(scene)) == scene


@pytest.mark.parametrize(("width", "height"), [(8, 8), (60, 60), (8, 60), (60, 8)])
def test_sizes_at_both_ends_work(width: int, height: int):
    for seed in range(3):
        scene = generate_scene(width, height, seed=seed)
        assert scene.grid.shape == (height, width)
        assert_guarantees(scene)
        assert len(scene.victims) >= 3


@settings(max_examples=15, deadline=None)
@given(width=SIZES, height=SIZES, seed=SEEDS)
def test_same_arguments_give_the_same_scene(width: int, height: int, seed: int):
    first = generate_scene(width, height, seed=seed)
    again = generate_scene(width, height, seed=seed)
    assert first == again
    assert format_scene(first) == format_scene(again)


def test_different_seeds_give_different_scenes():
    grids = {generate_scene(seed=seed).grid.tobytes() for seed in range(30)}
    assert len(grids) == 30


def test_20x20_scenes_have_the_papers_make_up():
    for seed in range(40):
        scene = generate_scene(seed=seed)
        counts = scene.counts()
        assert 7 <= len(scene.victims) <= 8
        assert counts[CellKind.BURIED_VICTIM] >= 1
        assert (counts[CellKind.DECOY], counts[CellKind.HOT], counts[CellKind.DROP]) == (1, 1, 2)
        assert 0.20 <= counts[CellKind.RUBBLE] / 400 <= 0.30, "dense non-climbable rubble"
        assert counts[CellKind.CLIMBABLE] > 0
        # Hard-to-reach places: like A, B and C, a victim is faced from one or two cells.
        faces = [faced_from(scene, x, y) for x, y in scene.victims]
        assert np.mean(faces) <= 2.0


def test_20x20_scenes_have_an_isolated_region_entered_through_one_cell():
    for seed in range(4):
        scene = generate_scene(seed=seed)
        total = int(scene.reachable.sum())
        start_cells = {(s.x, s.y) for s in scene.starts}
        cut_off = 0
        for y, x in zip(*np.nonzero(scene.reachable), strict=True):
            if (int(x), int(y)) in start_cells:
                continue
            grid = scene.grid.copy()
            grid[y, x] = CellKind.RUBBLE
            blocked = Scene(name="probe", grid=grid, starts=scene.starts)
            cut_off = max(cut_off, total - 1 - int(blocked.reachable.sum()))
        assert cut_off >= 6, f"seed {seed}: no region of 6+ cells behind a single entrance"


def test_config_sets_the_counts():
    bare = GeneratorConfig(victims=(3, 3), decoys=0, hot_objects=0, drops=0)
    scene = generate_scene(seed=1, config=bare)
    counts = scene.counts()
    assert len(scene.victims) == 3
    assert counts[CellKind.DECOY] == counts[CellKind.HOT] == counts[CellKind.DROP] == 0
    assert_guarantees(scene)

    unscaled = generate_scene(60, 60, seed=1, config=GeneratorConfig(scale_counts=False))
    assert 7 <= len(unscaled.victims) <= 8
    assert len(generate_scene(60, 60, seed=1).victims) > 40, "by default counts scale with area"


def test_a_name_can_be_given():
    assert generate_scene(seed=3, name="training-3").name == "training-3"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"width": 7}, "width 7 is out of range; allowed: 8..60"),
        ({"width": 61}, "width 61 is out of range; allowed: 8..60"),
        ({"height": 0}, "height 0 is out of range; allowed: 8..60"),
        ({"seed": -1}, "seed -1 is out of range; allowed: 0 or more"),
        ({"name": "two\nlines"}, "name 'two\\\\nlines' is not a usable scene name"),
        ({"name": ""}, "name '' is not a usable scene name"),
    ],
)
def test_bad_arguments_name_themselves(kwargs: dict[str, object], message: str):
    arguments: dict[str, object] = {"width": 20, "height": 20, "seed": 0} | kwargs
    with pytest.raises(ValueError, match=message):
        generate_scene(**arguments)  # type: ignore[arg-type]


def test_non_integer_size_is_a_type_error():
    with pytest.raises(TypeError, match="width must be an integer"):
        generate_scene(20.5, 20, seed=0)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"victims": (9, 3)}, r"victims \(9, 3\) is out of range"),
        ({"victims": 7}, r"victims 7 is not a pair; give \(low, high\)"),
        ({"buried_share": 1.5}, "buried_share 1.5 is out of range; allowed: 0..1"),
        ({"drops": -1}, "drops -1 is out of range; allowed: 0 or more"),
        ({"rubble_density": 0.9}, "rubble_density 0.9 is out of range; allowed: 0..0.45"),
        ({"reachable_share": (0.9, 0.5)}, r"reachable_share \(0.9, 0.5\) is out of range"),
        ({"rubble_density": 0.02}, "rubble_density 0.02 and the object counts leave about"),
    ],
)
def test_impossible_configs_are_refused(kwargs: dict[str, object], message: str):
    with pytest.raises(ValueError, match=message):
        GeneratorConfig(**kwargs)  # type: ignore[arg-type]


def test_a_scene_that_cannot_meet_the_guarantees_is_never_returned():
    # Valid knobs, but reachable area this narrow is (almost) never hit: it must fail loudly.
    tight = GeneratorConfig(rubble_density=0.2, reachable_share=(0.76, 0.765), max_attempts=3)
    with pytest.raises(SceneGenerationError, match="met the guarantees in 3 attempts"):
        generate_scene(seed=0, config=tight)


def test_generate_scenes_writes_loadable_files(tmp_path: Path):
    out = tmp_path / "nested" / "scenes"
    paths = generate_scenes(out, count=3, width=12, height=30, seed=5)
    assert paths == [out / f"scene-{seed}.txt" for seed in (5, 6, 7)]
    for seed, path in zip((5, 6, 7), paths, strict=True):
        assert load_scene(path) == generate_scene(12, 30, seed=seed)


def test_generate_scenes_refuses_bad_counts(tmp_path: Path):
    with pytest.raises(ValueError, match="count 0 is out of range; allowed: 1 or more"):
        generate_scenes(tmp_path, count=0, width=20, height=20, seed=0)
    assert not list(tmp_path.iterdir())
