"""Policy files (versioned, checked) and the training loop."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from server.cli import app
from server.deliberation.baselines.flat_q import FlatQTable
from server.deliberation.controller import Controller
from server.deliberation.maxq.learner import MaxQTables
from server.deliberation.policy import Policy, PolicyError
from server.lab.convergence import convergence_trial, moving_average, settled_trial
from server.lab.training import (
    EvaluationRecord,
    TrainingConfig,
    eval_scene_seed,
    evaluation_checkpoints,
    train,
    trial_scene_seed,
)
from server.policy_files import read_policy, write_policy


def test_policy_round_trip_keeps_every_table(tmp_path: Path) -> None:
    maxq, flat = MaxQTables(), FlatQTable()
    rng = np.random.default_rng(0)
    for table in maxq.V.values():
        table[...] = rng.normal(size=table.shape)
    flat.Q[...] = rng.normal(size=flat.Q.shape)
    path = write_policy(tmp_path / "p.npz", Policy({"maxq": maxq, "flat": flat}, {"trials": 3}))
    back = read_policy(path)
    assert back.meta == {"trials": 3}
    for name, table in maxq.arrays().items():
        np.testing.assert_array_equal(back.maxq_tables().arrays()[name], table)
    assert isinstance(back.tables["flat"], FlatQTable)
    np.testing.assert_array_equal(back.tables["flat"].Q, flat.Q)


def test_missing_corrupt_and_wrong_version_policies_are_refused(tmp_path: Path) -> None:
    with pytest.raises(PolicyError, match="no such policy file"):
        read_policy(tmp_path / "none.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip at all")
    with pytest.raises(PolicyError, match=r"bad\.npz: not a policy file"):
        read_policy(bad)
    good = Policy({"maxq": MaxQTables()}).to_bytes()
    truncated = tmp_path / "cut.npz"
    truncated.write_bytes(good[: len(good) // 2])
    with pytest.raises(PolicyError, match=r"cut\.npz"):
        read_policy(truncated)
    buffer = io.BytesIO()
    np.savez(buffer, format=np.array("usar-hri-policy"), version=np.array(99))
    old = tmp_path / "old.npz"
    old.write_bytes(buffer.getvalue())
    with pytest.raises(PolicyError, match="version 99"):
        read_policy(old)
    buffer = io.BytesIO()
    arrays = {f"maxq/{k}": v for k, v in MaxQTables().arrays().items()}
    arrays["maxq/V.forward"] = np.zeros(3)
    np.savez(buffer, format=np.array("usar-hri-policy"), version=np.array(1), **arrays)
    shape = tmp_path / "shape.npz"
    shape.write_bytes(buffer.getvalue())
    with pytest.raises(PolicyError, match=r"V\.forward.*shape"):
        read_policy(shape)


def test_a_policy_without_maxq_cannot_drive() -> None:
    policy = Policy({"flat": FlatQTable()})
    with pytest.raises(PolicyError, match="no MAXQ tables"):
        Controller(8, 8, cell_m=0.9, policy=policy)


def test_training_is_reproducible_and_learns() -> None:
    config = TrainingConfig(trials=4, width=10, height=10, max_steps=300, eval_scenes=0)
    a = train("maxq", config)
    b = train("maxq", config)
    assert [r.reward for r in a.records] == [r.reward for r in b.records]
    assert a.steps_done > 0
    assert any(np.any(t != 0) for t in a.tables.arrays().values())
    flat = train("flat", config)
    assert flat.stored_values > 10 * a.stored_values


@pytest.mark.parametrize("learner", ["maxq", "flat"])
def test_evaluating_leaves_training_bit_for_bit_the_same(learner: str) -> None:
    small = {"trials": 4, "width": 10, "height": 10, "max_steps": 200}
    plain = train(learner, TrainingConfig(**small, eval_scenes=0))  # type: ignore[arg-type]
    seen: list[EvaluationRecord] = []
    evaluated = train(
        learner,  # type: ignore[arg-type]
        TrainingConfig(**small, eval_scenes=2, eval_dense=2, eval_every=3),
        on_evaluation=seen.append,
    )
    assert plain.evaluations == []
    assert [e.trial for e in evaluated.evaluations] == [0, 1, 2, 3, 4]
    assert seen == evaluated.evaluations
    # Every trial after a checkpoint chose and learned as without it: the tables, the
    # schedule's step counter and (through the epsilon-greedy choices) the RNG are untouched.
    assert evaluated.records == plain.records
    assert evaluated.steps_done == plain.steps_done
    a, b = plain.tables.arrays(), evaluated.tables.arrays()
    assert a.keys() == b.keys()
    assert all(np.array_equal(a[k], b[k]) for k in a)
    first = evaluated.evaluations[0]
    assert first.scenes == 2 and first.learner == learner
    assert 0.0 <= first.coverage <= 1.0 and first.reward_min <= first.reward


def test_evaluation_checkpoints_and_held_out_scenes() -> None:
    points = evaluation_checkpoints(1800, dense=30, every=100)
    assert points[:31] == list(range(31)) and points[31:] == list(range(100, 1801, 100))
    assert len(points) == 49
    assert evaluation_checkpoints(5, dense=2, every=10) == [0, 1, 2, 5]
    assert evaluation_checkpoints(3, dense=30, every=100) == [0, 1, 2, 3]
    training = {trial_scene_seed(seed, t) for seed in range(5) for t in range(100_000)}
    held_out = {eval_scene_seed(seed, i) for seed in range(5) for i in range(1000)}
    assert not training & held_out and len(held_out) == 5000
    with pytest.raises(ValueError, match="eval_scenes"):
        TrainingConfig(eval_scenes=-1)
    with pytest.raises(ValueError, match="eval_every"):
        TrainingConfig(eval_every=0)


def _curve(points: list[tuple[int, float]]) -> list[EvaluationRecord]:
    return [EvaluationRecord(t, "maxq", 1, r, r, 0.0, 1.0, 0.0, 1, 0, 0, 0) for t, r in points]


def test_settled_trial_reads_reached_and_stays() -> None:
    # Final level: the mean of the checkpoints after 90 % of the 100 trials, (100 + 100) / 2.
    curve = _curve([(0, -10.0), (1, 96.0), (2, 50.0), (3, 95.0), (10, 99.0), (95, 100), (100, 100)])
    s = settled_trial(curve, 100)
    assert s.final == 100.0 and s.threshold == pytest.approx(95.0)
    assert (s.reached, s.settled, s.before) == (1, 3, 2)
    # A negative final level: the threshold lies 5 % of |F| below it, not above.
    s = settled_trial(_curve([(0, -5000.0), (1, -1040.0), (2, -1000.0)]), 2)
    assert s.threshold == pytest.approx(-1050.0) and (s.reached, s.settled) == (1, 1)
    # A curve that ends below its own final level never settles.
    s = settled_trial(_curve([(0, 0.0), (95, 100.0), (100, 50.0)]), 100)
    assert s.final == 75.0 and s.reached == 95 and s.settled is None
    with pytest.raises(ValueError):
        settled_trial([], 10)


def test_training_config_is_checked() -> None:
    with pytest.raises(ValueError, match="trials"):
        TrainingConfig(trials=0)
    with pytest.raises(ValueError, match="8 to 60"):
        TrainingConfig(width=100)
    with pytest.raises(ValueError, match="learner"):
        train("deep", TrainingConfig(trials=1))  # type: ignore[arg-type]


def test_convergence_trial_on_a_known_curve() -> None:
    rewards = [0.0] * 10 + [100.0] * 90
    assert moving_average([1.0, 3.0, 5.0], 2) == [1.0, 2.0, 4.0]
    # With a window of 1, 95 % of the rise from 0 to 100 is first reached at trial 10.
    assert convergence_trial(rewards, window=1) == 10
    assert convergence_trial([5.0] * 10, window=3) == 0
    with pytest.raises(ValueError):
        convergence_trial([])


def test_train_command_writes_policy_curves_and_png(tmp_path: Path) -> None:
    out = tmp_path / "policy.npz"
    result = CliRunner().invoke(
        app,
        [
            "train",
            "--trials",
            "3",
            "--size",
            "8",
            "--max-steps",
            "120",
            "--jobs",
            "1",
            "--eval-scenes",
            "2",
            "--eval-every",
            "2",
            "--eval-dense",
            "1",
            "--out",
            str(out),
            "--json",
            str(tmp_path / "s.json"),
        ],
    )
    assert result.exit_code == 0, result.output
    policy = read_policy(out)
    assert set(policy.tables) == {"maxq", "flat"}
    assert (tmp_path / "policy-curves.csv").read_text().count("\n") == 1 + 2 * 3
    assert (tmp_path / "policy-curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # Checkpoints after 0, 1, 2 and 3 trials, per learner.
    evaluations = (tmp_path / "policy-eval.csv").read_text().splitlines()
    assert evaluations[0].startswith("trial,learner,scenes,reward")
    assert len(evaluations) == 1 + 2 * 4
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["meta"]["eval_scenes"] == 2
    assert set(summary["learners"]["flat"]["evaluation"]) >= {"final", "threshold", "settled"}
    assert "Greedy evaluation on 2 held-out scenes" in result.output
    assert "40,320" in result.output  # flat Q's table size, printed


def test_train_command_refuses_bad_input(tmp_path: Path) -> None:
    runner = CliRunner()
    result = runner.invoke(app, ["train", "--learners", "deep", "--out", str(tmp_path / "p")])
    assert result.exit_code == 2 and "maxq and/or flat" in result.output
    result = runner.invoke(app, ["train", "--out", str(tmp_path / "missing" / "p.npz")])
    assert result.exit_code == 2 and "missing" in result.output


def test_the_shipped_policy_loads_and_drives() -> None:
    from server.policy_files import shipped_policy

    policy = shipped_policy()
    tables = policy.maxq_tables()
    assert tables.stored_values <= 4288
    assert any(np.any(t != 0) for t in tables.arrays().values()), "a trained policy"
    assert policy.meta.get("trials", 0) >= 1
    Controller(20, 20, cell_m=0.9165, policy=policy)
