"""Several training seeds (issue 16, point 8): ``--seeds`` is parsed (ranges, lists), each
seed trains and writes its own policy, and convergence and final reward are reported as
mean ± σ over the seeds."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from typer.testing import CliRunner

from server import train_cmd
from server.cli import app
from server.deliberation.policy import Policy
from server.lab.executor import Outcome
from server.lab.seeds import over_seeds, parse_seeds
from server.policy_files import read_policy


def test_seeds_are_ranges_and_lists():
    assert parse_seeds("0-4") == [0, 1, 2, 3, 4]
    assert parse_seeds("0,3,7") == [0, 3, 7]
    assert parse_seeds(" 0-2, 9 ") == [0, 1, 2, 9]
    assert parse_seeds("5") == [5]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("0-x", "'0-x' is not a seed or a range"),
        ("", "'' is not a seed"),
        ("4-2", "runs backwards"),
        ("1,0-2", "seed 1 is given twice"),
        ("0-1000", "more than 100 seeds"),
    ],
)
def test_bad_seeds_say_what_and_how(text: str, message: str):
    with pytest.raises(ValueError, match=message):
        parse_seeds(text)


def test_a_figure_over_seeds_is_mean_and_sample_sd_and_counts_the_undefined():
    figure = over_seeds([10, 14, None, 12])
    assert (figure.seeds, figure.defined, figure.mean) == (4, 3, 12.0)
    assert figure.sd == pytest.approx(2.0)
    assert figure.text() == "12 ± 2 (3 of 4 seeds; 1 never)"
    assert over_seeds([None, None]).text() == "never"
    assert math.isnan(over_seeds([7]).sd) and over_seeds([7]).text() == "7"


TINY_TRAINING = ["--trials", "2", "--size", "8", "--max-steps", "80", "--eval-scenes", "1",
                 "--eval-dense", "1", "--eval-every", "2"]  # fmt: skip


def test_train_on_two_tiny_seeds_writes_a_policy_each_and_the_spread(tmp_path: Path):
    out = tmp_path / "policy.npz"
    result = CliRunner().invoke(
        app,
        [
            "train",
            *TINY_TRAINING,
            "--seeds",
            "0-1",
            "--jobs",
            "1",
            "--out",
            str(out),
            "--json",
            str(tmp_path / "s.json"),
        ],
        terminal_width=200,
    )
    assert result.exit_code == 0, result.output
    assert not out.exists()  # one file per seed instead
    for seed in (0, 1):
        policy = read_policy(tmp_path / f"policy-seed{seed}.npz")
        assert set(policy.tables) == {"maxq", "flat"} and policy.meta["seed"] == seed
        assert (tmp_path / f"policy-seed{seed}-curves.csv").exists()
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["seeds"] == [0, 1] and set(summary["by_seed"]) == {"0", "1"}
    rewards = [summary["by_seed"][s]["learners"]["maxq"]["final_reward"] for s in ("0", "1")]
    final = summary["over_seeds"]["maxq"]["final_reward"]
    assert final["seeds"] == 2 and final["mean"] == pytest.approx(sum(rewards) / 2)
    assert final["sd"] == pytest.approx(abs(rewards[0] - rewards[1]) / math.sqrt(2))
    assert "over 2 seeds (0, 1): mean ± σ" in result.output
    assert set(summary["over_seeds"]["flat"]) >= {"convergence_trial", "settled_trial"}


def test_seed_and_seeds_together_are_refused(tmp_path: Path):
    result = CliRunner().invoke(
        app, ["train", "--seed", "1", "--seeds", "0-1", "--out", str(tmp_path / "p.npz")]
    )
    assert result.exit_code == 2 and "not both" in result.output
    result = CliRunner().invoke(app, ["train", "--seeds", "3-1", "--out", str(tmp_path / "p")])
    assert result.exit_code == 2 and "runs backwards" in result.output


def test_train_on_local_worker_processes_gives_the_in_process_tables(tmp_path: Path):
    """``--executor local --jobs 2``: the learners train in worker processes, each seed's
    file written as it finishes, with the tables of the same training in this process."""
    for jobs in ("1", "2"):
        args = ["train", *TINY_TRAINING, "--seeds", "0-1", "--jobs", jobs, "--executor", "local"]
        result = CliRunner().invoke(
            app, [*args, "--out", str(tmp_path / f"j{jobs}.npz")], terminal_width=200
        )
        assert result.exit_code == 0, result.output
    for seed in (0, 1):
        here, there = (read_policy(tmp_path / f"j{j}-seed{seed}.npz") for j in ("1", "2"))
        assert set(here.tables) == {"maxq", "flat"}
        for learner in ("maxq", "flat"):
            assert Policy({learner: here.tables[learner]}).to_bytes() == (
                Policy({learner: there.tables[learner]}).to_bytes()
            )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--executor", "local", "--ray-address", "auto"], "--ray-address is for --executor ray"),
        (["--executor", "slurm"], "--executor 'slurm': expected one of local, ray"),
        (["--jobs", "0"], "--jobs 0: must be at least 1"),
    ],
    ids=["ray-address-without-ray", "unknown-executor", "no-jobs"],
)
def test_bad_executor_choices_are_refused_before_any_training(
    tmp_path: Path, args: list[str], message: str
):
    out = tmp_path / "p.npz"
    result = CliRunner().invoke(
        app, ["train", *TINY_TRAINING, *args, "--out", str(out)], terminal_width=200
    )
    assert result.exit_code == 2 and message in result.output, result.output
    assert not out.exists()


class _LosesTheSecondSeed:
    """An executor whose worker dies (twice) on every unit of seed 1."""

    name = "fake"
    retries = 1

    def run(self, work, units, *, context=None, setup=None, on_outcome=None):
        outcomes = []
        for index, unit in enumerate(units):
            if unit.seed == 1:
                died = "its worker process died (SIGKILL), on each of its 2 attempts"
                outcome = Outcome(index, unit, None, died, attempts=2)
            else:
                outcome = Outcome(index, unit, work(context, unit))
            outcomes.append(outcome)
            on_outcome(outcome)
        return outcomes

    def describe(self) -> str:
        return "a fake"


def test_a_seed_that_fails_is_named_and_the_seeds_that_finished_are_kept(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
):
    monkeypatch.setattr(train_cmd, "_executor", lambda *args, **kwargs: _LosesTheSecondSeed())
    args = ["train", *TINY_TRAINING, "--learners", "maxq", "--seeds", "0-2", "--jobs", "2"]
    result = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "p.npz")], terminal_width=300)
    assert result.exit_code == 1, result.output
    assert "maxq seed 1: its worker process died (SIGKILL)" in result.output
    assert (tmp_path / "p-seed0.npz").exists() and (tmp_path / "p-seed2.npz").exists()
    assert not (tmp_path / "p-seed1.npz").exists()
    assert "kept the seeds that finished" in result.output
