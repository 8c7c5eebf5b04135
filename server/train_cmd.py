"""``hri-console train``: MAXQ and flat Q-learning on freshly generated scenes.

Writes the policy file (both learners' tables), the learning curves as CSV and as a PNG like
the paper's Fig. 7a, and prints each learner's stored values and convergence. Two curves per
learner: the training curve (each epsilon-greedy trial's reward, ``<stem>-curves.csv``) and
the greedy evaluation curve (the frozen policy on held-out scenes at checkpoints,
``<stem>-eval.csv``); the PNG draws one panel each.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, fields
from multiprocessing import get_context
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from server.deliberation.policy import Policy
from server.lab.convergence import convergence_trial, moving_average, settled_trial
from server.lab.training import (
    EvaluationRecord,
    TrainingConfig,
    TrainingRun,
    TrialRecord,
    train,
)
from server.policy_files import write_policy

__all__ = ["train_command", "write_curves_png", "write_eval_csv"]

out = Console(soft_wrap=True)
err = Console(stderr=True, soft_wrap=True)

WINDOW = 20
"""Trials in the moving average of the plotted curves."""
_DEFAULTS = TrainingConfig()
CONVERGENCE_WINDOW = 10
"""Trials in the moving average the convergence trial is read from: short, so that it
tells when a learner got there rather than how long the average takes to catch up."""


def _train_worker(args: tuple[str, TrainingConfig, Any]) -> TrainingRun:
    learner, config, queue = args

    def progress(record: TrialRecord) -> None:
        if queue is not None:
            queue.put((learner, record.trial))

    return train(learner, config, progress=progress)  # type: ignore[arg-type]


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
    colours = {"maxq": "#1f77b4", "flat": "#d62728"}
    labels = {"maxq": "MAXQ", "flat": "flat Q-learning"}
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


def train_command(
    trials: Annotated[int, typer.Option(help="Training trials, a new random scene each.")] = 1800,
    seed: Annotated[int, typer.Option(help="Seed of the scenes and the learners.")] = 0,
    out_path: Annotated[
        Path, typer.Option("--out", help="Policy file to write (.npz, both learners).")
    ] = Path("policy.npz"),
    learners: Annotated[
        str, typer.Option(help="Comma-separated: maxq, flat (both by default).")
    ] = "maxq,flat",
    size: Annotated[int, typer.Option(help="Side of the training scenes, cells (8..60).")] = 20,
    max_steps: Annotated[int, typer.Option(help="Step limit of one trial.")] = 1500,
    jobs: Annotated[int, typer.Option(help="Learners trained in parallel processes.")] = 2,
    eval_scenes: Annotated[
        int, typer.Option(help="Held-out scenes of the greedy evaluation (0: none).")
    ] = _DEFAULTS.eval_scenes,
    eval_dense: Annotated[
        int, typer.Option(help="Evaluate after every trial up to this one...")
    ] = _DEFAULTS.eval_dense,
    eval_every: Annotated[
        int, typer.Option(help="...then after every this many trials (and the last).")
    ] = _DEFAULTS.eval_every,
    json_path: Annotated[
        Path | None, typer.Option("--json", help="Also write a JSON summary here.")
    ] = None,
) -> None:
    """Train MAXQ and flat Q on freshly generated scenes; write the policy and the curves."""
    names = [n.strip() for n in learners.split(",") if n.strip()]
    bad = [n for n in names if n not in ("maxq", "flat")]
    if bad or not names:
        err.print(f"[bold red]error:[/] --learners {learners!r}: expected maxq and/or flat")
        raise typer.Exit(2)
    try:
        config = TrainingConfig(
            trials=trials,
            seed=seed,
            width=size,
            height=size,
            max_steps=max_steps,
            eval_scenes=eval_scenes,
            eval_dense=eval_dense,
            eval_every=eval_every,
        )
    except ValueError as error:
        err.print(f"[bold red]error:[/] {error}", highlight=False)
        raise typer.Exit(2) from None
    if out_path.parent and not out_path.parent.exists():
        err.print(f"[bold red]error:[/] --out {out_path}: directory {out_path.parent} is missing")
        raise typer.Exit(2)

    runs: list[TrainingRun] = []
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
    )
    with Progress(*columns, console=err) as progress:
        bars = {n: progress.add_task(f"training {n}", total=trials) for n in names}
        if jobs > 1 and len(names) > 1:
            ctx = get_context("spawn")
            with ctx.Manager() as manager:
                queue = manager.Queue()
                with ProcessPoolExecutor(max_workers=min(jobs, len(names)), mp_context=ctx) as ex:
                    futures = {n: ex.submit(_train_worker, (n, config, queue)) for n in names}
                    while not all(f.done() for f in futures.values()):
                        try:
                            learner, _ = queue.get(timeout=0.2)
                            progress.advance(bars[learner])
                        except Exception:
                            pass
                    while not queue.empty():
                        learner, _ = queue.get()
                        progress.advance(bars[learner])
                    runs = [futures[n].result() for n in names]
        else:
            for n in names:
                runs.append(
                    train(n, config, progress=lambda r, n=n: progress.advance(bars[n]))  # type: ignore[arg-type,misc]
                )

    meta = {
        "trials": trials,
        "seed": seed,
        "scene_size": size,
        "max_steps": max_steps,
        "eval_scenes": eval_scenes,
        "eval_dense": eval_dense,
        "eval_every": eval_every,
        "steps_done": {r.learner: r.steps_done for r in runs},
        "stored_values": {r.learner: r.stored_values for r in runs},
    }
    policy = Policy({r.learner: r.tables for r in runs}, meta)
    write_policy(out_path, policy)
    stem = out_path.with_suffix("")
    csv_path = Path(f"{stem}-curves.csv")
    png_path = Path(f"{stem}-curves.png")
    eval_path = Path(f"{stem}-eval.csv")
    write_curves_csv(csv_path, runs)
    if eval_scenes:
        write_eval_csv(eval_path, runs)
    write_curves_png(png_path, runs)

    table = Table(title=f"Training, {trials} trials on {size}×{size} scenes (seed {seed})")
    for col in (
        "learner",
        "stored values",
        "training: 95 % at trial",
        "final reward",
        "final steps",
        "fully explored (last 10 %)",
    ):
        table.add_column(col, justify="right")
    greedy_table = Table(
        title=f"Greedy evaluation on {eval_scenes} held-out scenes, checkpoints after trials "
        f"0–{min(eval_dense, trials)}, then every {eval_every}"
    )
    for col in (
        "learner",
        "95 % reached and stays, after trials",
        "first reached",
        "final reward",
        "95 % threshold",
        "last: fully explored",
        "last: steps",
    ):
        greedy_table.add_column(col, justify="right")
    summary: dict[str, Any] = {"meta": meta, "learners": {}}
    for run in runs:
        rewards = [r.reward for r in run.records]
        conv = convergence_trial(rewards, window=CONVERGENCE_WINDOW)
        tail = run.records[-max(1, len(run.records) // 10) :]
        final_reward = sum(r.reward for r in tail) / len(tail)
        final_steps = sum(r.steps for r in tail) / len(tail)
        explored = sum(r.fully_explored for r in tail) / len(tail)
        figures: dict[str, Any] = {
            "stored_values": run.stored_values,
            "convergence_trial": conv + 1 if conv < len(rewards) else None,
            "final_reward": final_reward,
            "final_steps": final_steps,
            "final_fully_explored": explored,
        }
        if run.evaluations:
            settling = settled_trial(run.evaluations, len(run.records))
            last = run.evaluations[-1]
            figures["evaluation"] = {**asdict(settling), "last": asdict(last)}
            greedy_table.add_row(
                run.learner,
                _bracket(settling.settled, settling.before),
                "never" if settling.reached is None else str(settling.reached),
                f"{settling.final:.0f}",
                f"{settling.threshold:.0f}",
                f"{last.fully_explored} of {last.scenes}",
                f"{last.steps:.0f}",
            )
        table.add_row(
            run.learner,
            f"{run.stored_values:,}",
            str(conv + 1) if conv < len(rewards) else "never",
            f"{final_reward:.0f}",
            f"{final_steps:.0f}",
            f"{explored:.0%}",
        )
        summary["learners"][run.learner] = figures
    out.print(table)
    if eval_scenes:
        out.print(greedy_table)
    evals = f", {eval_path}" if eval_scenes else ""
    out.print(f"policy: {out_path}\ncurves: {csv_path}{evals}, {png_path}", highlight=False)
    if json_path is not None:
        json_path.write_text(json.dumps(summary, indent=2) + os.linesep)


def _bracket(settled: int | None, before: int | None) -> str:
    """A settling trial and, where the checkpoints are sparse, the one before it."""
    if settled is None:
        return "never"
    if before is None or before == settled - 1:
        return str(settled)
    return f"{settled} (not yet at {before})"
