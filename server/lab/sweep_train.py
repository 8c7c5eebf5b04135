"""Training on an executor (issue 17): a unit is one learner trained on one seed.

A seed's training depends on its ``TrainingConfig`` only (the seed is the unit's, never the
worker's), so the tables and curves are the same on every executor. ``train_units`` hands
each finished seed to ``on_outcome`` as it comes back; the caller writes the seed's policy
file then, so that an interrupted run keeps the seeds it finished.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from server.lab.errors import LabError
from server.lab.executor import Executor, Outcome
from server.lab.training import Learner, TrainingConfig, TrainingRun, train

__all__ = ["TrainBatch", "TrainUnit", "TrainingFailedError", "train_units", "work_train"]


class TrainingFailedError(LabError):
    """Some seeds did not train; the message names them and says why."""


@dataclass(frozen=True, slots=True)
class TrainUnit:
    """One learner on one seed."""

    learner: Learner
    seed: int


@dataclass(frozen=True, slots=True)
class TrainBatch:
    """What every worker gets once: the training settings (each unit puts in its seed) and,
    on this machine's processes, a queue (a ``multiprocessing`` manager's) that hears
    ``(seed, learner)`` after every trial, for the progress bars. Ray's workers get none."""

    config: TrainingConfig
    trials_heard: Any = None


def work_train(batch: TrainBatch, unit: TrainUnit) -> TrainingRun:
    """One unit in a worker: the batch's config with the unit's seed."""
    queue = batch.trials_heard
    key = (unit.seed, unit.learner)
    progress = None if queue is None else (lambda _record: queue.put(key))
    return train(unit.learner, replace(batch.config, seed=unit.seed), progress=progress)


def train_units(
    executor: Executor,
    learners: Sequence[Learner],
    seeds: Sequence[int],
    config: TrainingConfig,
    *,
    on_outcome: Callable[[Outcome[TrainUnit, TrainingRun]], None] | None = None,
    trials_heard: Any = None,
) -> dict[tuple[int, str], TrainingRun]:
    """Every learner on every seed; the runs by (seed, learner). ``TrainingFailedError`` after
    the others finished, when some seed failed (its worker died twice, or it raised).
    ``trials_heard``: a queue that hears ``(seed, learner)`` after each trial (``TrainBatch``)."""
    units = [TrainUnit(learner, seed) for seed in seeds for learner in learners]
    heard: Callable[[Outcome[Any, Any]], None] | None = on_outcome
    batch = TrainBatch(config, trials_heard)
    outcomes = executor.run(work_train, units, context=batch, on_outcome=heard)
    failed = [o for o in outcomes if not o.ok]
    if failed:
        raise TrainingFailedError(
            "; ".join(f"{o.unit.learner} seed {o.unit.seed}: {o.error}" for o in failed)
        )
    return {(o.unit.seed, o.unit.learner): o.result for o in outcomes if o.result is not None}
