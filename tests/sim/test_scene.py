"""Scene files: the shipped scenes round-trip, every malformed file gets one clear error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import sim
from sim import CellKind, Heading, Pose, SceneFormatError
from sim.coverage import measure_coverage

TINY = "# scene: tiny\n# start: 0 0 E\n..#\n.cV\n"


@pytest.mark.parametrize("name", ["A", "B", "C"])
def test_shipped_scene_round_trips_byte_for_byte(shipped_scenes: Path, name: str, tmp_path: Path):
    original = shipped_scenes / f"{name}.txt"
    scene = sim.load_scene(original)
    saved = sim.save_scene(scene, tmp_path / f"{name}.txt")
    assert sim.load_scene(saved) == scene
    assert saved.read_bytes() == original.read_bytes()


@pytest.mark.parametrize("name", ["A", "B", "C"])
def test_package_ships_the_shipped_scenes(shipped_scenes: Path, name: str):
    assert sim.resolve_scene(name) == sim.load_scene(shipped_scenes / f"{name}.txt")


def test_shipped_scenes_have_the_papers_properties(shipped_scenes: Path):
    for name in "ABC":
        scene = sim.load_scene(shipped_scenes / f"{name}.txt")
        assert (scene.width, scene.height) == (20, 20)
        assert len(scene.starts) == 3
        assert 7 <= len(scene.victims) <= 8
        reachable = scene.reachable
        # Every start reaches every other, and every victim can be faced from a reachable cell.
        for start in scene.starts:
            assert np.array_equal(scene.reachable_from(start), reachable)
        for x, y in scene.victims:
            assert scene.border[y, x]


def test_parse_reads_every_field():
    scene = sim.parse_scene(
        "# scene: two\n# cell_m: 0.5\n# start: 0 1 S\n# start: 3 0 W\n# seed: 7\n.cD.\n.vR.\n"
    )
    assert scene.name == "two" and scene.cell_m == 0.5 and scene.seed == 7
    assert scene.starts == (Pose(0, 1, Heading.S), Pose(3, 0, Heading.W))
    assert scene.kind(1, 0) is CellKind.CLIMBABLE
    assert scene.kind(2, 0) is CellKind.DROP
    assert scene.kind(1, 1) is CellKind.BURIED_VICTIM
    assert scene.kind(-1, 0) is CellKind.RUBBLE  # beyond the grid: a wall
    assert sim.parse_scene(sim.format_scene(scene)) == scene


def test_defaults_and_line_endings():
    scene = sim.parse_scene("# scene: w\r\n# start: 0 0 N\r\n..\r\n..\r\n\r\n")
    assert scene.cell_m == 0.9165 and scene.seed is None and scene.width == 2


MALFORMED = [
    # (file text, line, column, words the message must contain)
    ("# scene: x\n# start: 0 0 N\n.x.\n", 3, 2, "unknown cell character 'x'"),
    ("# scene: x\n# start: 0 0 N\n...\n..\n", 4, 3, "same width"),
    ("# scene: x\n# colour: red\n# start: 0 0 N\n...\n", 2, 3, "unknown header key 'colour'"),
    ("# start: 0 0 N\n...\n", 1, 1, "missing header '# scene"),
    ("# scene:   \n# start: 0 0 N\n...\n", 1, 12, "'scene' is empty"),
    ("# scene: x\n# scene: y\n# start: 0 0 N\n...\n", 2, 3, "given twice"),
    ("# scene: x\n# cell_m: wide\n# start: 0 0 N\n...\n", 2, 11, "not a number"),
    ("# scene: x\n# cell_m: -1\n# start: 0 0 N\n...\n", 2, 11, "positive"),
    ("# scene: x\n# seed: 1.5\n# start: 0 0 N\n...\n", 3 - 1, 9, "not an integer"),
    ("# scene: x\n...\n", 1, 1, "missing header '# start"),
    ("# scene: x\n# start: 0 0\n...\n", 2, 10, "'x y heading'"),
    ("# scene: x\n# start: a 0 N\n...\n", 2, 10, "must be integers"),
    ("# scene: x\n# start: 0 0 Q\n...\n", 2, 10, "not one of N E S W"),
    ("# scene: x\n# start: 5 0 N\n...\n", 2, 10, "outside the 3×1 grid"),
    ("# scene: x\n# start: 1 0 N\n.#.\n", 2, 10, "on a '#' cell"),
    ("# scene: x\n# start: 0 0 N\n# start: 0 0 N\n...\n", 3, 10, "given twice"),
    ("# scene: x\n# start: 0 0 N\n...\n# seed: 3\n", 4, 1, "after the grid"),
    ("# scene: x\n# start: 0 0 N\n...\n\n...\n", 4, 1, "blank line inside the grid"),
    ("# scene: x\n# start: 0 0 N\n", 3, 1, "no grid rows"),
    ("# scene x\n# start: 0 0 N\n...\n", 1, 3, "has no ':'"),
    ("#scene: x\n# start: 0 0 N\n...\n", 1, 2, "looks like a header"),
    ("# scene: x\n# start: 0 0 N\n.. .\n", 3, 3, "unknown cell character ' '"),
]


@pytest.mark.parametrize(("text", "line", "column", "words"), MALFORMED)
def test_malformed_file_gives_one_clear_error(
    tmp_path: Path, text: str, line: int, column: int, words: str
):
    path = tmp_path / "bad.txt"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(SceneFormatError) as caught:
        sim.load_scene(path)
    error = caught.value
    assert (error.line, error.column) == (line, column), str(error)
    assert words in error.message
    assert str(error).startswith(f"{path}:{line}:{column}: ")


def test_not_utf8_names_the_byte_and_place(tmp_path: Path):
    path = tmp_path / "latin1.txt"
    path.write_bytes(b"# scene: caf\xe9\n# start: 0 0 N\n...\n")
    with pytest.raises(SceneFormatError, match=r"latin1.txt:1:13: byte 0xe9 is not UTF-8"):
        sim.load_scene(path)


def test_missing_file_and_unknown_shipped_name(tmp_path: Path):
    with pytest.raises(SceneFormatError, match="no such scene file"):
        sim.load_scene(tmp_path / "nope.txt")
    with pytest.raises(SceneFormatError, match="shipped scenes are A, B, C"):
        sim.shipped_scene_path("Z")
    with pytest.raises(SceneFormatError, match="no such scene file"):
        sim.resolve_scene("Z")


def test_reachable_and_border_follow_scenes_md():
    scene = sim.parse_scene("# scene: r\n# start: 0 0 E\n.c#..\n##V#.\nD.#..\n")
    reachable = {(int(x), int(y)) for y, x in zip(*np.nonzero(scene.reachable), strict=True)}
    assert reachable == {(0, 0), (1, 0)}  # the right-hand pocket is cut off
    border = {(int(x), int(y)) for y, x in zip(*np.nonzero(scene.border), strict=True)}
    assert border == {(2, 0), (0, 1), (1, 1)}


def test_coverage_counts_visits_and_classified_border():
    scene = sim.parse_scene(TINY)
    visited = np.zeros((2, 3), dtype=bool)
    classified = np.zeros((2, 3), dtype=bool)
    visited[0, 0] = True
    before = measure_coverage(scene, visited=visited, classified=classified)
    assert not before.fully_explored and 0 < before.fraction < 1
    visited[scene.reachable] = True
    classified[scene.border] = True
    after = measure_coverage(scene, visited=visited, classified=classified)
    assert after.fully_explored and after.percent == 100.0
    with pytest.raises(ValueError, match=r"shape \(3, 3\)"):
        measure_coverage(scene, visited=np.zeros((3, 3)), classified=classified)
