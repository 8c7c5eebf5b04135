"""Reading a learning curve: when did a learner converge?

Two readings, one per curve that ``training.train`` records. On the epsilon-greedy
*training* curve, ``convergence_trial``: the first trial at which the moving-average reward
has covered a share of its rise. On the greedy *evaluation* curve, ``settled_trial``: the
checkpoint from which the reward stays at or above a share of its final level
(``final_evaluation_reward``). Pure arithmetic over the records.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from server.lab.training import EvaluationRecord

__all__ = [
    "Settling",
    "convergence_trial",
    "final_evaluation_reward",
    "moving_average",
    "settled_trial",
]


def moving_average(values: list[float], window: int) -> list[float]:
    """The trailing mean over ``window`` values (shorter at the start)."""
    out: list[float] = []
    total = 0.0
    for i, v in enumerate(values):
        total += v
        if i >= window:
            total -= values[i - window]
        out.append(total / min(i + 1, window))
    return out


def convergence_trial(rewards: list[float], *, window: int = 50, share: float = 0.95) -> int:
    """The first trial at which the moving-average reward has covered ``share`` of the way
    from its first value to its final level (the mean of the last tenth of the trials).

    Rewards start negative, so "95 % of the final reward" is read as 95 % of the rise from
    the start to the end: the convention that makes the figure independent of the reward's
    zero point. Returns ``len(rewards)`` if it never does.
    """
    if not rewards:
        raise ValueError("no rewards to measure convergence on")
    if not 0 < share <= 1:
        raise ValueError(f"share = {share!r}: must lie in (0, 1]")
    smooth = moving_average(rewards, window)
    tail = max(1, len(rewards) // 10)
    final = float(np.mean(rewards[-tail:]))
    first = smooth[0]
    goal = first + share * (final - first)
    rising = final >= first
    for i, v in enumerate(smooth):
        if (v >= goal) if rising else (v <= goal):
            return i
    return len(rewards)


def final_evaluation_reward(evaluations: list[EvaluationRecord], trials: int) -> float:
    """A learner's final evaluation level: the mean reward of its checkpoints in the last
    tenth of training (after more than 90 % of ``trials``; at least the last checkpoint)."""
    if not evaluations:
        raise ValueError("no evaluation checkpoints")
    late = [e.reward for e in evaluations if e.trial > 0.9 * trials] or [evaluations[-1].reward]
    return float(np.mean(late))


@dataclass(frozen=True, slots=True)
class Settling:
    """When an evaluation curve reached its final level: ``reached`` is the first
    checkpoint at or above ``threshold``, ``settled`` the first from which every later
    checkpoint is (``None``: never); ``before`` is the checkpoint preceding ``settled``, so
    the true settling trial lies in (``before``, ``settled``]."""

    final: float
    threshold: float
    reached: int | None
    settled: int | None
    before: int | None


def settled_trial(
    evaluations: list[EvaluationRecord], trials: int, *, share: float = 0.95
) -> Settling:
    """The trial at which the greedy evaluation reward reaches, and from then on never falls
    below, ``share`` of the final level ``F`` (``final_evaluation_reward``).

    The threshold is ``F − (1 − share)·|F|``: for a positive final level (a learner that
    explores) exactly ``share · F``, "95 % of the final reward". For a negative one it is
    the level ``(1 − share)·|F|`` below ``F`` (``share · F`` would lie above a negative
    final and could never be reached by a curve that ends there), and near zero the band
    shrinks to nothing — a final level near zero is reported, not glossed: ``F`` and the
    threshold come with the answer. No smoothing: each checkpoint is already a mean over
    the held-out scenes of a deterministic greedy run. The untrained checkpoint (trial 0)
    counts like any other, so a curve that starts and stays at its final level settles at 0.
    """
    if not 0 < share <= 1:
        raise ValueError(f"share = {share!r}: must lie in (0, 1]")
    final = final_evaluation_reward(evaluations, trials)
    threshold = final - (1 - share) * abs(final)
    reached = next((e.trial for e in evaluations if e.reward >= threshold), None)
    settled: int | None = None
    before: int | None = None
    for i in range(len(evaluations) - 1, -1, -1):
        if evaluations[i].reward < threshold:
            break
        settled = evaluations[i].trial
        before = evaluations[i - 1].trial if i > 0 else None
    return Settling(final, threshold, reached, settled, before)
