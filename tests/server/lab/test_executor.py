"""The local executor: worker processes that stream outcomes, and what a dead worker costs.
(tests/server/lab/test_executor_ray.py runs the same on a local Ray instance.)"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from server.lab.executor import LocalExecutor, Outcome, make_executor
from tests.server.lab import _executor_work as w


def test_outcomes_stream_in_finishing_order_and_return_in_the_units_order():
    seen: list[Outcome] = []
    outcomes = LocalExecutor(2).run(w.square, [0, 1, 2, 3], context=1.0, on_outcome=seen.append)
    assert [o.result for o in outcomes] == [0, 1, 4, 9]
    assert [o.index for o in outcomes] == [0, 1, 2, 3]
    assert seen[-1].index == 0  # it slept: the others came back first
    assert all(o.ok and o.attempts == 1 for o in outcomes)


def test_the_context_is_set_up_once_per_worker():
    outcomes = LocalExecutor(2).run(w.offset, [1, 2, 3], context=5, setup=w.add_ten)
    assert [o.result for o in outcomes] == [16, 17, 18]


def test_a_units_own_exception_is_its_result_at_once_and_the_others_run():
    outcomes = LocalExecutor(2).run(w.refuse_three, list(range(6)))
    failed = [o for o in outcomes if not o.ok]
    assert [o.index for o in failed] == [3]
    assert failed[0].error == "ValueError: unit 3 is refused"
    assert isinstance(failed[0].exception, ValueError)
    assert failed[0].attempts == 1  # deterministic: not run again
    assert [o.result for o in outcomes if o.ok] == [0, 1, 2, 4, 5]


def test_a_setup_that_fails_fails_every_unit_with_its_error():
    outcomes = LocalExecutor(1).run(w.offset, [1, 2], context=0, setup=w.broken_setup)
    assert [o.error for o in outcomes] == ["RuntimeError: no scenes here"] * 2


def test_a_worker_killed_mid_unit_costs_the_unit_one_attempt_then_it_fails(tmp_path: Path):
    units = ["ok-1", "once-a", "ok-2", "always-b", "ok-3"]
    with w.Killer(tmp_path) as killer:
        outcomes = LocalExecutor(2).run(w.waits_to_be_killed, units, context=str(tmp_path))
    by_unit = {o.unit: o for o in outcomes}
    assert by_unit["once-a"].result == "once-a done on attempt 2"
    assert by_unit["once-a"].attempts == 2
    failed = by_unit["always-b"]
    assert not failed.ok and failed.attempts == 2
    assert failed.error == "its worker process died (SIGKILL), on each of its 2 attempts"
    assert [by_unit[u].result for u in ("ok-1", "ok-2", "ok-3")] == [
        "ok-1 done",
        "ok-2 done",
        "ok-3 done",
    ]
    assert sorted(killer.killed) == ["always-b.1.pid", "always-b.2.pid", "once-a.1.pid"]


def test_an_exception_in_on_outcome_ends_the_batch_and_stops_the_workers(tmp_path: Path):
    executor = LocalExecutor(2)

    pid_file = tmp_path / "always-x.1.pid"

    def stop(outcome: Outcome) -> None:
        deadline = time.monotonic() + 30
        while not pid_file.exists() and time.monotonic() < deadline:
            time.sleep(0.01)  # until always-x is under way in the other worker
        raise KeyboardInterrupt

    units = ["ok-1", "always-x", "ok-2"]
    with pytest.raises(KeyboardInterrupt):
        executor.run(w.waits_to_be_killed, units, context=str(tmp_path), on_outcome=stop)
    # The worker that held always-x was stopped, not left sleeping.
    with pytest.raises(ProcessLookupError):
        os.kill(int(pid_file.read_text()), 0)


@pytest.mark.parametrize(
    ("name", "options", "message"),
    [
        ("dask", {}, "--executor 'dask': expected one of local, ray"),
        ("local", {"address": "auto"}, "--ray-address is for --executor ray"),
        ("local", {"workers": 0}, "workers = 0: must be a whole number, at least 1"),
        ("ray", {"address": "10.0.0.1:6379"}, "give 'auto'"),
    ],
)
def test_a_bad_executor_choice_is_refused(name: str, options: dict, message: str):
    with pytest.raises(ValueError, match=message):
        make_executor(name, **options)
