"""``maxq-paper`` in the lab: trained by ``train`` (and ``hri-console train --learners
maxq-paper``), evaluated by the protocol (and ``hri-console evaluate --controller
maxq-paper``), on tiny scenes so that it stays fast."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from server.cli import app
from server.deliberation.maxq.learner import MaxQTables
from server.deliberation.maxq_paper import PaperTables
from server.deliberation.maxq_paper.state import NAVIGATE_SPACE, CellClass, Direction
from server.deliberation.policy import Policy, PolicyError
from server.lab.evaluation import EvaluationConfig, evaluate, select_cases
from server.lab.training import TrainingConfig, train
from server.policy_files import read_policy, write_policy
from sim import parse_scene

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


def _forward_values(tables: PaperTables, ahead: CellClass) -> np.ndarray:
    """V(forward, s) over the states with ``ahead`` as C_1 and D_E ahead, where learned."""
    values = tables.V["forward"].reshape(NAVIGATE_SPACE.sizes)
    chosen = values[int(ahead), ..., int(Direction.AHEAD)]
    return chosen[chosen != 0]


CONFIG = TrainingConfig(trials=3, width=8, height=8, max_steps=150, eval_scenes=0)


@pytest.fixture(scope="module")
def trained() -> PaperTables:
    run = train("maxq-paper", CONFIG)
    assert run.stored_values == 93_379
    assert [r.learner for r in run.records] == ["maxq-paper"] * 3
    assert isinstance(run.tables, PaperTables)
    return run.tables


def test_a_few_trials_learn_table_i_forward_into_new_cells_and_not_into_walls(
    trained: PaperTables,
):
    new, blocked = (
        _forward_values(trained, CellClass.NEW),
        _forward_values(trained, CellClass.BLOCKED),
    )
    assert new.size and blocked.size
    assert new.mean() > 5  # +15 into a new cell in D_E (0 elsewhere, or a slip)
    assert blocked.max() < 0  # a collision, −20


def test_training_is_reproducible(trained: PaperTables):
    again = train("maxq-paper", CONFIG)
    for name, table in trained.arrays().items():
        assert np.array_equal(table, again.tables.arrays()[name]), name


def test_the_protocol_evaluates_it_from_a_copy_and_repeatably(trained: PaperTables):
    scene = parse_scene(TINY)
    policy = Policy({"maxq-paper": trained})
    before = {k: v.copy() for k, v in trained.arrays().items()}
    config = EvaluationConfig(
        controller="maxq-paper", cases=select_cases("equal"), repeats=1, max_steps=150
    )
    records = evaluate([scene], config, policy=policy)
    assert [(r.start, r.controller) for r in records] == [(0, "maxq-paper"), (1, "maxq-paper")]
    assert all(0 < r.steps <= 150 for r in records)
    assert all(r.coverage > 0.1 for r in records)  # it explores (3 trials: little)
    assert evaluate([scene], config, policy=policy) == records
    for name, table in trained.arrays().items():
        assert np.array_equal(table, before[name]), f"evaluation changed {name}"
    with pytest.raises(PolicyError, match="no maxq-paper tables"):
        evaluate([scene], config, policy=Policy({"maxq": MaxQTables()}))


def test_the_commands_train_and_evaluate_it(tmp_path: Path):
    out = tmp_path / "paper.npz"
    runner = CliRunner()
    result = runner.invoke(
        app,
        ["train", "--learners", "maxq-paper", "--trials", "2", "--size", "8", "--max-steps",
         "80", "--jobs", "1", "--eval-scenes", "1", "--eval-dense", "1", "--eval-every", "2",
         "--out", str(out)],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "93,379" in result.output
    assert set(read_policy(out).tables) == {"maxq-paper"}
    assert (tmp_path / "paper-curves.csv").read_text().count("maxq-paper") == 2
    scene = tmp_path / "tiny.txt"
    scene.write_text(TINY, encoding="utf-8")
    report = tmp_path / "out.json"
    result = runner.invoke(
        app,
        ["evaluate", "--scenes", str(scene), "--controller", "maxq-paper", "--policy", str(out),
         "--cases", "equal", "--repeats", "1", "--max-steps", "40", "--json", str(report)],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    runs = json.loads(report.read_text())["runs"]
    assert {r["controller"] for r in runs} == {"maxq-paper"} and len(runs) == 2
    other = write_policy(tmp_path / "maxq.npz", Policy({"maxq": MaxQTables()}))
    result = runner.invoke(
        app,
        ["evaluate", "--scenes", str(scene), "--controller", "maxq-paper", "--policy",
         str(other), "--cases", "equal", "--repeats", "1", "--max-steps", "40"],
    )  # fmt: skip
    assert result.exit_code != 0 and "no maxq-paper tables" in result.output


def test_the_shipped_policy_carries_the_trained_paper_tables():
    from server.policy_files import shipped_policy

    policy = shipped_policy()
    assert policy.maxq_tables().stored_values <= 4288  # the product's, untouched
    paper = policy.tables["maxq-paper"]
    assert isinstance(paper, PaperTables) and paper.stored_values == 93_379
    assert any(np.any(t != 0) for t in paper.arrays().values()), "trained tables"
    assert policy.meta["maxq-paper"]["trials"] == 200
