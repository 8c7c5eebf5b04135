"""The learning curves ``hri-console train`` writes: one CSV row per learner and trial, one per
greedy-evaluation checkpoint, and a PNG like the paper's Fig. 7a."""

from __future__ import annotations

import csv
from collections.abc import Iterable
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

from server.lab.convergence import convergence_trial, moving_average, settled_trial
from server.lab.training import EvaluationRecord, TrainingRun, TrialRecord

__all__ = [
    "CONVERGENCE_WINDOW",
    "WINDOW",
    "write_curves_csv",
    "write_curves_png",
    "write_eval_csv",
]

WINDOW = 20
"""Trials in the moving average of the plotted curves."""
CONVERGENCE_WINDOW = 10
"""Trials in the moving average the convergence trial is read from: short, so that it
tells when a learner got there rather than how long the average takes to catch up."""


def _write_rows(path: Path, record_type: type, records: Iterable[Any]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=[field.name for field in fields(record_type)])
        writer.writeheader()
        for record in records:
            writer.writerow(asdict(record))


def write_curves_csv(path: Path, runs: list[TrainingRun]) -> None:
    """One row per learner and trial."""
    _write_rows(path, TrialRecord, (record for run in runs for record in run.records))


def write_eval_csv(path: Path, runs: list[TrainingRun]) -> None:
    """One row per learner and evaluation checkpoint."""
    _write_rows(path, EvaluationRecord, (record for run in runs for record in run.evaluations))


def write_curves_png(path: Path, runs: list[TrainingRun], *, window: int = WINDOW) -> None:
    """Left: reward per training trial (moving average) of each learner, like the paper's
    Fig. 7a. Right (when the run evaluated): the greedy policy's mean reward on the held-out
    scenes against the trials trained (log scale past 10, where the checkpoints thin out)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    evaluated = any(run.evaluations for run in runs)
    fig, axes = plt.subplots(
        1, 2 if evaluated else 1, figsize=(13.5 if evaluated else 7.5, 4.4), dpi=120, squeeze=False
    )
    ax = axes[0][0]
    colours = {"maxq": "#1f77b4", "flat": "#d62728", "maxq-paper": "#2ca02c"}
    labels = {"maxq": "MAXQ", "flat": "flat Q-learning", "maxq-paper": "MAXQ, paper's state"}
    for run in runs:
        rewards = [r.reward for r in run.records]
        trials = range(1, len(rewards) + 1)
        ax.plot(trials, rewards, color=colours[run.learner], alpha=0.15, linewidth=0.6)
        ax.plot(
            trials,
            moving_average(rewards, window),
            color=colours[run.learner],
            linewidth=1.8,
            label=f"{labels[run.learner]} ({run.stored_values:,} values)",
        )
        conv = convergence_trial(rewards, window=CONVERGENCE_WINDOW)
        if conv < len(rewards):
            ax.axvline(conv + 1, color=colours[run.learner], linestyle=":", linewidth=1)
    ax.set_xlabel("trial (a new random scene each)")
    ax.set_ylabel("total reward per trial")
    ax.set_title(
        f"Training (epsilon-greedy; moving average over {window} trials; dotted: 95 % reached)",
        fontsize=10,
    )
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    if evaluated:
        ev = axes[0][1]
        last = max(len(run.records) for run in runs)
        scenes = 0
        for run in runs:
            if not run.evaluations:
                continue
            scenes = run.evaluations[0].scenes
            xs = [e.trial for e in run.evaluations]
            ev.plot(
                xs,
                [e.reward for e in run.evaluations],
                color=colours[run.learner],
                linewidth=1.6,
                marker="o",
                markersize=2.5,
                label=labels[run.learner],
            )
            settling = settled_trial(run.evaluations, len(run.records))
            ev.axhline(settling.threshold, color=colours[run.learner], linestyle="--", lw=0.7)
            if settling.settled is not None:
                ev.axvline(settling.settled, color=colours[run.learner], linestyle=":", lw=1)
        ev.set_xscale("symlog", linthresh=10, linscale=1.0)
        ev.set_xlim(0, last * 1.05)
        ev.set_xlabel("trials trained (linear to 10, log beyond)")
        ev.set_ylabel(f"greedy reward, mean of {scenes} held-out scenes")
        ev.set_title(
            "Greedy evaluation (dashed: 95 % of final; dotted: reached and stays)", fontsize=10
        )
        ev.grid(alpha=0.3)
        ev.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
