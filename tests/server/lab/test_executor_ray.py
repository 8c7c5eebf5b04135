"""The Ray executor on a local Ray instance (``ray.init(num_cpus=2)``): the same outcomes as
the local executor, a sweep and training seeds that give the same results bit for bit on
both, and a Ray worker killed mid-unit. One instance for the module: Ray takes seconds."""

from __future__ import annotations

import json
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
import ray
from ray import cloudpickle
from typer.testing import CliRunner

from server.cli import app
from server.deliberation.policy import Policy
from server.lab import executor_ray
from server.lab.executor import ExecutorError, LocalExecutor
from server.lab.executor_ray import RayExecutor
from server.lab.sweep_train import train_units
from server.lab.training import TrainingConfig
from server.policy_files import read_policy
from tests.server.lab import _executor_work as w
from tests.server.lab.test_evaluation import TINY
from tests.server.lab.test_sweep import write_sweep


@pytest.fixture(scope="module", autouse=True)
def local_ray() -> Iterator[None]:
    # The test helpers travel to Ray's workers by value (they are not an installed package).
    cloudpickle.register_pickle_by_value(sys.modules[w.__name__])
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()
    cloudpickle.unregister_pickle_by_value(sys.modules[w.__name__])


def test_ray_gives_the_local_executors_outcomes():
    units = list(range(6))
    on_ray = RayExecutor().run(w.offset, units, context=5, setup=w.add_ten)
    local = LocalExecutor(2).run(w.offset, units, context=5, setup=w.add_ten)
    assert [o.result for o in on_ray] == [o.result for o in local] == [15 + u for u in units]
    refused = RayExecutor().run(w.refuse_three, units)
    assert [o.error for o in refused if not o.ok] == ["ValueError: unit 3 is refused"]
    assert "2 CPUs" in RayExecutor().describe()


def test_a_ray_worker_killed_mid_unit_costs_the_unit_one_attempt_then_it_fails(tmp_path: Path):
    units = ["ok-1", "once-a", "always-b", "ok-2"]
    with w.Killer(tmp_path) as killer:
        outcomes = RayExecutor().run(w.waits_to_be_killed, units, context=str(tmp_path))
    by_unit = {o.unit: o for o in outcomes}
    assert (by_unit["once-a"].result, by_unit["once-a"].attempts) == ("once-a done on attempt 2", 2)
    failed = by_unit["always-b"]
    assert not failed.ok and failed.attempts == 2
    assert failed.error is not None and failed.error.startswith("its Ray worker died")
    assert failed.error.endswith("on each of its 2 attempts")
    assert by_unit["ok-1"].result == "ok-1 done" and by_unit["ok-2"].result == "ok-2 done"
    assert sorted(killer.killed) == ["always-b.1.pid", "always-b.2.pid", "once-a.1.pid"]


def test_a_sweep_gives_the_same_runs_on_both_executors_bit_for_bit(tmp_path: Path):
    sweep = write_sweep(
        tmp_path, controllers='["frontier", "maxq"]', seeds='"0-1"', cases='"equal"'
    )
    results = {}
    for executor in ("local", "ray"):
        out = tmp_path / f"{executor}.json"
        args = ["sweep", str(sweep), "--executor", executor, "--jobs", "2", "--json", str(out)]
        result = CliRunner().invoke(app, args, terminal_width=200)
        assert result.exit_code == 0, result.output
        results[executor] = json.loads(out.read_text())
    local, on_ray = results["local"], results["ray"]
    assert len(local["runs"]) == 2 * 2 * 2  # seeds × controllers × starts
    assert local["runs"] == on_ray["runs"]
    assert {r["base_seed"] for r in local["runs"]} == {0, 1}
    assert local["summary"]["groups"] == on_ray["summary"]["groups"]
    assert "local Ray instance (2 CPUs)" in on_ray["summary"]["config"]["executor"]


def test_evaluate_gives_the_same_runs_on_ray_as_in_this_process(tmp_path: Path):
    (tmp_path / "tiny.txt").write_text(TINY, encoding="utf-8")
    common = ["evaluate", "--scenes", str(tmp_path / "tiny.txt"), "--controller", "maxq"]
    common += ["--cases", "equal,travel", "--repeats", "1", "--max-steps", "300"]
    runs = {}
    for executor in ("local", "ray"):
        out = tmp_path / f"{executor}.json"
        args = [*common, "--executor", executor, "--json", str(out)]
        result = CliRunner().invoke(app, args, terminal_width=200)
        assert result.exit_code == 0, result.output
        runs[executor] = json.loads(out.read_text())["runs"]
    assert "on a local Ray instance (2 CPUs)" in result.output
    assert len(runs["local"]) == 4 and runs["local"] == runs["ray"]


def test_training_seeds_give_the_same_tables_on_both_executors(tmp_path: Path):
    """``train --executor local|ray``: a unit is one learner on one seed; each seed's policy
    file is the same on both executors, bit for bit in its tables."""
    tiny = ["--trials", "2", "--size", "8", "--max-steps", "100", "--eval-scenes", "0"]
    for executor in ("local", "ray"):
        args = ["train", *tiny, "--learners", "maxq", "--seeds", "0-1", "--jobs", "2"]
        args += ["--executor", executor, "--out", str(tmp_path / f"{executor}.npz")]
        result = CliRunner().invoke(app, args, terminal_width=200)
        assert result.exit_code == 0, result.output
    for seed in (0, 1):
        local, on_ray = (
            read_policy(tmp_path / f"{executor}-seed{seed}.npz") for executor in ("local", "ray")
        )
        assert Policy(local.tables).to_bytes() == Policy(on_ray.tables).to_bytes()
        assert local.meta["steps_done"] == on_ray.meta["steps_done"]
    first, second = (read_policy(tmp_path / f"ray-seed{seed}.npz") for seed in (0, 1))
    assert Policy(first.tables).to_bytes() != Policy(second.tables).to_bytes()  # the unit's seed
    config = TrainingConfig(trials=2, width=8, height=8, max_steps=100, eval_scenes=0)
    seen: list[tuple[int, str]] = []
    train_units(RayExecutor(), ["maxq"], [0], config, on_outcome=lambda o: seen.append(o.unit.seed))
    assert seen == [0]


def test_a_cluster_whose_nodes_run_other_versions_is_refused(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setattr(executor_ray, "_versions", w.which_side)
    monkeypatch.setenv("HRI_TEST_SIDE", "the driver")
    with pytest.raises(ExecutorError, match=r"run \{'side': 'a Ray worker'\}, this machine"):
        RayExecutor().run(w.offset, [1], context=0)
