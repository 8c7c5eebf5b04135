"""The evaluation protocol and ``hri-console evaluate``, as researchers use them.
(tests/server/lab/test_evaluation_stats.py has the statistics of the runs.)"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from server.deliberation.baselines.flat_q import FlatQTable
from server.deliberation.exploration import WEIGHTING_CASES, ExplorationWeights
from server.deliberation.maxq.learner import MaxQTables
from server.deliberation.policy import Policy, PolicyError
from server.evaluate_cmd import evaluate as evaluate_command
from server.lab.evaluation import (
    CUSTOM_CASE,
    EvaluationConfig,
    RunRecord,
    evaluate,
    plan_runs,
    run_seed,
    select_cases,
)
from server.policy_files import write_policy
from sim import generate_scene, parse_scene

TINY = """\
# scene: tiny
# cell_m: 0.9165
# start: 1 1 E
# start: 6 6 W
........
.......V
..#c#...
..#..#..
..c..v..
.#.##...
........
R....H..
"""
"""8 × 8: a visible victim, a buried one (the operator is asked), rubble, a decoy, a hot pipe."""

RUN_KEYS = {
    "scene",
    "start",
    "case",
    "repeat",
    "controller",
    "seed",
    "max_steps",
    "steps",
    "fully_explored",
    "coverage",
    "collisions",
    "collision_total",
    "victims_found",
    "victims_total",
    "missed_victims",
    "false_tags",
    "hc_requests",
    "operator_moves",
}


@pytest.fixture
def tiny_file(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.txt"
    path.write_text(TINY, encoding="utf-8")
    return path


def cli() -> typer.Typer:
    app = typer.Typer()
    app.command()(evaluate_command)
    return app


def invoke(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(cli(), list(args), terminal_width=200)
    return result.exit_code, result.stdout, result.stderr


# -- the protocol ------------------------------------------------------------------------------
def test_seeds_depend_on_scene_start_case_and_repeat_only():
    assert run_seed(0, "A", 0, "travel", 0) == 262234102606425  # stable across processes
    keys = [
        (s, st, c, r) for s in "AB" for st in range(3) for c in WEIGHTING_CASES for r in range(6)
    ]
    assert len({run_seed(0, *k) for k in keys}) == len(keys)
    assert run_seed(1, "A", 0, "travel", 0) != run_seed(0, "A", 0, "travel", 0)
    scene = parse_scene(TINY)
    frontier = plan_runs([scene], EvaluationConfig("frontier", repeats=2))
    maxq = plan_runs([scene], EvaluationConfig("maxq", repeats=2))
    assert [r.seed for r in frontier] == [r.seed for r in maxq]  # every controller, same slips
    assert len(frontier) == 2 * 4 * 2


def test_a_frontier_evaluation_is_the_paper_protocol_and_repeatable():
    scene = parse_scene(TINY)
    config = EvaluationConfig("frontier", repeats=1, max_steps=400)
    seen: list[RunRecord] = []
    runs = evaluate([scene], config, progress=seen.append)
    assert [(r.start, r.case) for r in runs] == [(s, c) for s in (0, 1) for c in WEIGHTING_CASES]
    assert seen == runs
    for run in runs:
        assert run.fully_explored and run.coverage == 1.0
        assert (run.victims_found, run.victims_total, run.false_tags) == (2, 2, 0)
        assert run.collision_total == 0
        assert run.hc_requests >= 1  # the buried victim is uncertain: the operator is asked
    assert evaluate([scene], config) == runs


def test_runs_in_worker_processes_equal_runs_in_one():
    scene = parse_scene(TINY)
    config = EvaluationConfig("frontier", cases=select_cases("equal,travel"), repeats=1)
    assert evaluate([scene], config, jobs=2) == evaluate([scene], config)


def test_learned_controllers_run_from_a_policy_of_fresh_tables():
    scene = parse_scene(TINY)
    policy = Policy({"maxq": MaxQTables(), "flat": FlatQTable()})
    for name in ("maxq", "flat"):
        config = EvaluationConfig(name, cases=select_cases("travel"), repeats=1, max_steps=30)
        runs = evaluate([scene], config, policy=policy)
        assert [r.controller for r in runs] == [name, name]
        assert all(r.steps <= 30 and r.victims_total == 2 for r in runs)
    with pytest.raises(PolicyError, match="needs a policy"):
        evaluate([scene], EvaluationConfig("maxq"))
    with pytest.raises(PolicyError, match="no flat-Q table"):
        evaluate([scene], EvaluationConfig("flat"), policy=Policy({"maxq": MaxQTables()}))


def test_the_step_limit_grows_with_the_scene():
    small, big = generate_scene(20, 20, seed=1), generate_scene(40, 40, seed=1)
    assert EvaluationConfig("frontier").step_limit(small) == 3000
    assert EvaluationConfig("frontier").step_limit(big) == 4 * 40 * 40
    assert EvaluationConfig("frontier", max_steps=50).step_limit(big) == 50


def test_cases_are_chosen_by_name_and_custom_weights_add_one():
    assert [n for n, _ in select_cases("all")] == list(WEIGHTING_CASES)
    chosen = select_cases("travel, equal,travel", custom=ExplorationWeights(2, 3, 4))
    assert [n for n, _ in chosen] == ["travel", "equal", CUSTOM_CASE]
    with pytest.raises(ValueError, match="'speed' is not a weighting case"):
        select_cases("equal,speed")
    with pytest.raises(ValueError, match="repeats = 0"):
        EvaluationConfig("frontier", repeats=0)


# -- the command -------------------------------------------------------------------------------
def test_the_command_evaluates_a_scene_file_and_writes_the_json(tiny_file: Path, tmp_path: Path):
    out = tmp_path / "out.json"
    code, stdout, stderr = invoke(
        "--scenes", str(tiny_file), "--controller", "frontier", "--repeats", "1", "--json", str(out)
    )
    assert code == 0, stderr
    assert "scene tiny" in stdout
    assert "cases blocked by start, 2 clusters × 4 cases" in stdout
    assert "paired t-test by start, travel < equal" in stdout and "(n = 2 clusters)" in stdout
    data = json.loads(out.read_text())
    assert set(data) == {"runs", "summary"}
    assert len(data["runs"]) == 2 * 4
    for run in data["runs"]:
        assert set(run) >= RUN_KEYS
        assert 0.0 <= run["coverage"] <= 1.0 and isinstance(run["collisions"], dict)
    summary = data["summary"]
    assert summary["controller"] == "frontier"
    assert summary["config"]["scenes"][0]["source"] == str(tiny_file)
    scene = summary["scenes"]["tiny"]
    assert set(scene["cases"]) == set(WEIGHTING_CASES)
    for case in scene["cases"].values():
        for measure in ("steps", "coverage", "collisions", "victims_found"):
            assert set(case[measure]) == {"n", "mean", "sd", "note"}
        assert case["runs"] == 2 and case["victims_total"] == 2
    assert {"f", "p", "df_between", "df_within", "clusters", "friedman_p"} <= set(scene["anova"])
    assert set(scene["travel_tests"]) == {"equal", "terrain", "neighbours"}


def test_a_directory_means_every_scene_file_in_it(tmp_path: Path):
    for name in ("one", "two"):
        (tmp_path / f"{name}.txt").write_text(TINY.replace("scene: tiny", f"scene: {name}"))
    (tmp_path / "notes.md").write_text("not a scene")
    out = tmp_path / "out.json"
    code, _, stderr = invoke(
        "--scenes", str(tmp_path), "--controller", "frontier", "--cases", "travel",
        "--repeats", "1", "--json", str(out),
    )  # fmt: skip
    assert code == 0, stderr
    assert sorted(json.loads(out.read_text())["summary"]["scenes"]) == ["one", "two"]


def test_a_maxq_policy_file_is_used(tiny_file: Path, tmp_path: Path):
    policy = write_policy(tmp_path / "p.npz", Policy({"maxq": MaxQTables()}))
    out = tmp_path / "out.json"
    code, _, stderr = invoke(
        "--scenes", str(tiny_file), "--controller", "maxq", "--policy", str(policy),
        "--cases", "equal,travel", "--repeats", "1", "--max-steps", "20", "--json", str(out),
    )  # fmt: skip
    assert code == 0, stderr
    data = json.loads(out.read_text())
    assert {r["controller"] for r in data["runs"]} == {"maxq"}
    assert data["summary"]["config"]["policy"] == str(policy)


def _policy_version(version: int) -> bytes:
    with np.load(io.BytesIO(Policy({"maxq": MaxQTables()}).to_bytes())) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["version"] = np.array(version)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["--controller", "greedy"],
            "--controller 'greedy': 'greedy' is not a controller; give one of maxq, flat, "
            "frontier, frontier-rule, maxq-untrained",
        ),
        (["--cases", "equal,fast"], "'fast' is not a weighting case"),
        (["--repeats", "0"], "--repeats 0: must be at least 1"),
        (["--max-steps", "0"], "--max-steps 0: must be at least 1"),
        (["--jobs", "0"], "--jobs 0: must be at least 1"),
        (["--weights", "1,0,20"], "exploration weight w_p = 0.0 must be a positive finite number"),
        (["--weights", "1,x,20"], "--weights '1,x,20': 'x' is not a number"),
        (["--weights", "1,20"], "give three numbers w_l,w_p,w_q"),
        (["--coefficients", "l=4,4,2"], "breaks the paper's rule l1 > l2 > l3 > 1 (eq. 8)"),
        (["--coefficients", "q=5,4,3,1"], "q4 = 1 is not greater than 1"),
        (["--coefficients", "z=1"], "'z=1' is not NAME=V1,V2"),
        (["--json", "/nonexistent/dir/out.json"], "the directory /nonexistent/dir does not exist"),
    ],
)
def test_bad_options_are_refused_before_anything_runs(
    tiny_file: Path, args: list[str], message: str
):
    base = ["--scenes", str(tiny_file), "--controller", "frontier"]
    code, stdout, stderr = invoke(*base, *args)
    assert code == 2
    assert message in stderr
    assert "Evaluating" not in stdout


def test_bad_scenes_are_refused_with_file_line_and_column(tmp_path: Path, tiny_file: Path):
    broken = tmp_path / "broken.txt"
    broken.write_text(TINY.replace("..c..v..", "..c..x.."))
    code, stdout, stderr = invoke(
        "--scenes", str(tiny_file), str(broken), "--controller", "frontier"
    )
    assert code == 2 and "Evaluating" not in stdout
    assert f"{broken}:9:6: unknown cell character 'x'" in stderr

    code, _, stderr = invoke("--scenes", str(tmp_path / "gone.txt"), "--controller", "frontier")
    assert code == 2 and f"{tmp_path / 'gone.txt'}: no such scene file or directory" in stderr

    empty = tmp_path / "empty"
    empty.mkdir()
    code, _, stderr = invoke("--scenes", str(empty), "--controller", "frontier")
    assert code == 2 and f"{empty}: no *.txt scene files in this directory" in stderr

    twin = tmp_path / "twin.txt"
    twin.write_text(TINY)
    code, _, stderr = invoke("--scenes", str(tiny_file), str(twin), "--controller", "frontier")
    assert code == 2 and f"{twin} and {tiny_file} both hold scene 'tiny'" in stderr


def test_bad_policies_are_refused_with_what_and_where(tmp_path: Path, tiny_file: Path):
    def refused(policy: Path, controller: str = "maxq") -> str:
        code, stdout, stderr = invoke(
            "--scenes", str(tiny_file), "--controller", controller, "--policy", str(policy)
        )
        assert code == 2 and "Evaluating" not in stdout
        return stderr

    missing = tmp_path / "missing.npz"
    assert f"{missing}: no such policy file" in refused(missing)
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(b"these are not the tables you are looking for")
    assert f"{corrupt}: not a policy file" in refused(corrupt)
    old = tmp_path / "old.npz"
    old.write_bytes(_policy_version(7))
    assert f"{old}: policy version 7, this console reads version 1" in refused(old)
    maxq_only = write_policy(tmp_path / "maxq.npz", Policy({"maxq": MaxQTables()}))
    assert "no flat-Q table" in refused(maxq_only, "flat")


def test_the_console_has_the_evaluate_command():
    from server.cli import app

    result = CliRunner().invoke(app, ["evaluate", "--help"], terminal_width=200)
    assert result.exit_code == 0
    assert "--controller" in result.stdout and "--repeats" in result.stdout


def test_evaluate_refuses_a_bad_executor_before_any_run(tmp_path: Path):
    (tmp_path / "tiny.txt").write_text(TINY, encoding="utf-8")
    base = ["--scenes", str(tmp_path / "tiny.txt"), "--controller", "frontier"]
    for extra, message in [
        (["--executor", "slurm"], "--executor 'slurm': expected one of local, ray"),
        (["--ray-address", "auto"], "--ray-address is for --executor ray"),
    ]:
        code, stdout, stderr = invoke(*base, *extra)
        assert code == 2 and message in stderr, stderr
        assert "Evaluating" not in stdout
