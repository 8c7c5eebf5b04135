"""Each weight's criterion in the evaluation records (issue 16, point 6): what the probe
counts on hand-made poses and grids, that real runs carry the criteria, and the paired
cluster test of each case against equal weights."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy import stats

from server.deliberation.cells import CellBelief as B
from server.deliberation.exploration import ExplorationWeights
from server.deliberation.planning import Plan, Target, TargetKind
from server.deliberation.targeting import DirectionPicker, ExplorationState
from server.lab.evaluation import EvaluationConfig, RunRecord, plan_runs, run_one, select_cases
from server.lab.evaluation_criteria import (
    CRITERIA,
    CriteriaProbe,
    ProbedPicker,
    frontier_length,
)
from server.lab.evaluation_effects import (
    effects_table,
    main,
    records_from_json,
    weight_effects,
)
from sim import parse_scene
from sim.geometry import Heading, Pose
from sim.scene import CellKind
from sim.scene_io import load_scene, shipped_scene_path

SCENE = """\
# scene: strip
# cell_m: 0.9165
# start: 0 1 E
.....
.cc..
.....
"""


def test_the_frontier_is_the_explored_areas_perimeter() -> None:
    grid = np.full((4, 4), B.UNKNOWN, dtype=np.uint8)
    assert frontier_length(grid) == 0  # nothing explored: no perimeter yet
    grid[0, 0] = B.OPEN_VISITED
    assert frontier_length(grid) == 3  # (1, 0), (0, 1), (1, 1)
    grid[0:2, 0:2] = B.OPEN_VISITED
    assert frontier_length(grid) == 5
    grid[:, :] = B.NON_CLIMBABLE
    assert frontier_length(grid) == 0


def test_the_probe_counts_climbs_turns_and_targets() -> None:
    probe = CriteriaProbe(parse_scene(SCENE))
    for pose in (
        Pose(0, 1, Heading.E),
        Pose(1, 1, Heading.E),  # onto climbable
        Pose(2, 1, Heading.E),  # climbable again
        Pose(2, 1, Heading.S),  # a turn
        Pose(2, 1, Heading.N),  # a half turn: two
        Pose(2, 0, Heading.N),  # open
        Pose(2, 0, Heading.N),  # nothing (a slip)
        Pose(2, 1, Heading.N),  # back onto climbable
    ):
        probe.saw(pose)
    grid = np.full((3, 5), B.OPEN_VISITED, dtype=np.uint8)

    def plan(cell: tuple[int, int], cost: int) -> Plan:
        actions = tuple([None] * cost)  # only the length counts here
        return Plan(Target(cell, TargetKind.ENTER), actions, Pose(*cell, Heading.N))  # type: ignore[arg-type]

    for cell, cost in (((1, 1), 2), ((1, 1), 1), ((4, 1), 4), ((4, 2), 2)):
        probe.chose(grid, plan(cell, cost))
    probe.chose(grid, None)
    got = probe.measures()
    assert set(got) == set(CRITERIA)
    assert got["climb_moves"] == 3 and got["turns"] == 3
    assert got["targets"] == 3  # a kept target is one target
    assert got["target_steps"] == pytest.approx((2 + 4 + 2) / 3)
    assert got["target_jump"] == pytest.approx((3 + 1) / 2)
    assert got["frontier_mean"] == 0.0


def test_the_probed_picker_reports_committed_choices_only() -> None:
    grid = np.full((3, 3), B.OPEN_VISITED, dtype=np.uint8)
    grid[0, 1] = B.OPEN_UNVISITED
    probe = CriteriaProbe(parse_scene(SCENE))
    picker = ProbedPicker(DirectionPicker(), probe)
    state = ExplorationState(ExplorationWeights())
    looked = picker.plan(grid, Pose(1, 1, Heading.N), state, commit=False)
    assert looked is not None and probe.targets == [] and probe.frontier == []
    plan = picker.plan(grid, Pose(1, 1, Heading.N), state)
    assert plan is not None and probe.targets == [(1, 0)] and probe.frontier == [1]


def test_runs_carry_the_criteria_and_the_terrain_weight_climbs_less(tmp_path: Path) -> None:
    """Real runs on the shipped scene A from its first start: with equal weights the robot
    drives over climbable rubble on the way more often than with a high w_l (80 against 67
    moves onto climbable cells when this was written); the JSON and the table carry it."""
    scene = load_scene(shipped_scene_path("A"))
    config = EvaluationConfig(
        "frontier-rule", cases=select_cases("equal,terrain"), repeats=1, operator="oracle"
    )
    records = [run_one(scene, spec, config) for spec in plan_runs([scene], config)[:2]]
    assert [(r.start, r.case) for r in records] == [(0, "equal"), (0, "terrain")]
    for r in records:
        assert r.fully_explored and r.targets > 100 and r.turns > 100 and r.frontier_mean > 0
        assert r.climb_moves >= int((scene.grid == CellKind.CLIMBABLE).sum())
    equal, terrain = records
    assert terrain.climb_moves < equal.climb_moves - 5
    path = tmp_path / "runs.json"
    path.write_text(json.dumps({"runs": [r.as_dict() for r in records]}))
    assert records_from_json(path) == records
    effects = weight_effects(records)
    climb = next(e for e in effects if e.measure == "climb_moves")
    assert climb.named and climb.test.clusters == 1
    assert climb.test.mean_difference == terrain.climb_moves - equal.climb_moves
    assert "**climb_moves**" in effects_table(effects)


def record(case: str, start: int, **criteria: Any) -> RunRecord:
    return RunRecord(
        scene="S",
        start=start,
        case=case,
        repeat=0,
        controller="maxq",
        seed=0,
        max_steps=3000,
        steps=100,
        fully_explored=True,
        coverage=1.0,
        collisions={},
        victims_found=1,
        victims_total=1,
        false_tags=0,
        hc_requests=0,
        operator_moves=0,
        exited=True,
        fell=False,
        reward=0.0,
        **criteria,
    )


def test_each_case_is_paired_with_equal_weights_by_cluster(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    equal = [10, 12, 9, 14]
    terrain = [7, 10, 8, 9]
    records = [record("equal", s, climb_moves=v) for s, v in enumerate(equal)]
    records += [record("terrain", s, climb_moves=v) for s, v in enumerate(terrain)]
    effect = next(e for e in weight_effects(records) if e.measure == "climb_moves")
    assert effect.test.clusters == 4
    assert effect.baseline_mean == pytest.approx(np.mean(equal))
    assert effect.test.mean_difference == pytest.approx(np.mean(terrain) - np.mean(equal))
    assert effect.test.p == pytest.approx(stats.ttest_rel(terrain, equal).pvalue)
    with pytest.raises(ValueError, match="no run of the 'equal' case"):
        weight_effects(records[4:])
    path = tmp_path / "runs.json"
    path.write_text(json.dumps({"runs": [r.as_dict() for r in records]}))
    main([str(path)])
    out = capsys.readouterr().out
    assert "| terrain | **climb_moves** | 11.25 | 8.50 | -2.75 ± 0.85 |" in out
    assert "| 4 | 4 / 0 / 0 |" in out


def test_the_command_prints_and_writes_each_weights_effect(tmp_path: Path) -> None:
    from tests.server.lab.test_evaluation import TINY, invoke

    scene = tmp_path / "tiny.txt"
    scene.write_text(TINY, encoding="utf-8")
    out_json = tmp_path / "runs.json"
    args = ["--scenes", str(scene), "--cases", "equal,travel", "--repeats", "1"]
    code, out, err = invoke(*args, "--controller", "frontier-rule", "--json", str(out_json))
    assert code == 0, err
    assert "Each weight against equal weights" in out
    assert "| travel | **turns** |" in out and "| 2 |" in out  # two starts: two clusters
    data = json.loads(out_json.read_text())
    assert "| travel | **turns** |" in data["summary"]["weight_effects_markdown"]
    assert {"climb_moves", "turns", "frontier_mean"} <= set(data["runs"][0])
    # One case: nothing to compare, no table.
    code, out, err = invoke("--scenes", str(scene), "--cases", "travel", "--repeats", "1")
    assert code == 0, err
    assert "Each weight against equal weights" not in out
