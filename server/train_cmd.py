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
import queue as queues
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, fields
from multiprocessing import get_context
from pathlib import Path
from typing import Annotated, Any, NoReturn

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from server.deliberation.policy import Policy
from server.lab.convergence import convergence_trial, moving_average, settled_trial
from server.lab.seeds import parse_seeds
from server.lab.training import (
    EvaluationRecord,
    TrainingConfig,
    TrainingRun,
    TrialRecord,
    train,
)
from server.policy_files import write_policy
from server.train_report import print_over_seeds

__all__ = ["train_command", "write_curves_png", "write_eval_csv"]

out = Console(soft_wrap=True)
err = Console(stderr=True, soft_wrap=True)

WINDOW = 20
"""Trials in the moving average of the plotted curves."""
_DEFAULTS = TrainingConfig()
CONVERGENCE_WINDOW = 10
"""Trials in the moving average the convergence trial is read from: short, so that it
tells when a learner got there rather than how long the average takes to catch up."""


def _train_worker(args: tuple[tuple[int, str], TrainingConfig, Any]) -> TrainingRun:
    key, config, queue = args

    def progress(record: TrialRecord) -> None:
        if queue is not None:
            queue.put(key)

    return train(key[1], config, progress=progress)  # type: ignore[arg-type]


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


def train_command(
    trials: Annotated[int, typer.Option(help="Training trials, a new random scene each.")] = 1800,
    seed: Annotated[
        int | None, typer.Option(help="Seed of the scenes and the learners (default 0).")
    ] = None,
    seeds: Annotated[
        str | None,
        typer.Option(
            help="Several seeds, e.g. 0-4 or 0,3,7: one policy each (STEM-seedS.npz), and "
            "convergence and final reward as mean ± σ over them. Not with --seed."
        ),
    ] = None,
    out_path: Annotated[
        Path, typer.Option("--out", help="Policy file to write (.npz, both learners).")
    ] = Path("policy.npz"),
    learners: Annotated[
        str, typer.Option(help="Comma-separated: maxq, flat, maxq-paper (default maxq,flat).")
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
    bad = [n for n in names if n not in ("maxq", "flat", "maxq-paper")]
    if bad or not names:
        _refuse(f"--learners {learners!r}: expected maxq and/or flat (or maxq-paper)")
    if seeds is not None and seed is not None:
        _refuse("give --seed or --seeds, not both (--seeds 3 trains seed 3 alone)")
    try:
        seed_list = parse_seeds(seeds) if seeds is not None else [seed or 0]
        configs = {
            s: TrainingConfig(
                trials=trials,
                seed=s,
                width=size,
                height=size,
                max_steps=max_steps,
                eval_scenes=eval_scenes,
                eval_dense=eval_dense,
                eval_every=eval_every,
            )
            for s in seed_list
        }
    except ValueError as error:
        _refuse(str(error))
    if out_path.parent and not out_path.parent.exists():
        _refuse(f"--out {out_path}: directory {out_path.parent} is missing")

    trained = _train_all(names, configs, jobs)
    summary: dict[str, Any] = {"seeds": seed_list, "by_seed": {}}
    for s in seed_list:
        runs = [trained[(s, n)] for n in names]
        path = out_path if seeds is None else _seed_path(out_path, s)
        meta = {
            "trials": trials,
            "seed": s,
            "scene_size": size,
            "max_steps": max_steps,
            "eval_scenes": eval_scenes,
            "eval_dense": eval_dense,
            "eval_every": eval_every,
            "steps_done": {r.learner: r.steps_done for r in runs},
            "stored_values": {r.learner: r.stored_values for r in runs},
        }
        figures = _write_seed(path, runs, meta)
        summary["by_seed"][str(s)] = {"meta": meta, "learners": figures}
        if seeds is None:
            summary = {"meta": meta, "learners": figures}
            _print_one(runs, figures, meta)
        stem = path.with_suffix("")
        evals = f", {stem}-eval.csv" if eval_scenes else ""
        out.print(
            f"policy: {path}\ncurves: {stem}-curves.csv{evals}, {stem}-curves.png",
            highlight=False,
        )
    if seeds is not None:
        summary["over_seeds"] = print_over_seeds(out, names, summary["by_seed"], trials, size)
    if json_path is not None:
        json_path.write_text(json.dumps(summary, indent=2) + os.linesep)


def _refuse(message: str) -> NoReturn:
    err.print(f"[bold red]error:[/] {message}", highlight=False)
    raise typer.Exit(2)


def _seed_path(out_path: Path, seed: int) -> Path:
    """``policy.npz`` → ``policy-seed3.npz``."""
    return out_path.with_name(f"{out_path.stem}-seed{seed}{out_path.suffix or '.npz'}")


def _train_all(
    names: list[str], configs: dict[int, TrainingConfig], jobs: int
) -> dict[tuple[int, str], TrainingRun]:
    """Every learner on every seed, in ``jobs`` processes when there is more than one."""
    work = [(s, n) for s in configs for n in names]
    trials = next(iter(configs.values())).trials
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
    )
    label = {key: f"training {key[1]}" + (f" seed {key[0]}" if len(configs) > 1 else "")
             for key in work}  # fmt: skip
    with Progress(*columns, console=err) as progress:
        bars = {key: progress.add_task(label[key], total=trials) for key in work}
        if jobs <= 1 or len(work) == 1:
            return {
                key: train(
                    key[1],  # type: ignore[arg-type]
                    configs[key[0]],
                    progress=lambda r, key=key: progress.advance(bars[key]),  # type: ignore[misc]
                )
                for key in work
            }
        ctx = get_context("spawn")
        with ctx.Manager() as manager:
            queue = manager.Queue()
            with ProcessPoolExecutor(max_workers=min(jobs, len(work)), mp_context=ctx) as ex:
                futures = {
                    key: ex.submit(_train_worker, (key, configs[key[0]], queue)) for key in work
                }
                while not all(f.done() for f in futures.values()):
                    try:
                        key = queue.get(timeout=0.2)
                    except queues.Empty:
                        continue
                    progress.advance(bars[key])
                while not queue.empty():
                    progress.advance(bars[queue.get()])
                return {key: futures[key].result() for key in work}


def _write_seed(path: Path, runs: list[TrainingRun], meta: dict[str, Any]) -> dict[str, Any]:
    """One seed's policy, curves (CSV, PNG) and figures per learner."""
    write_policy(path, Policy({r.learner: r.tables for r in runs}, meta))
    stem = path.with_suffix("")
    write_curves_csv(Path(f"{stem}-curves.csv"), runs)
    if meta["eval_scenes"]:
        write_eval_csv(Path(f"{stem}-eval.csv"), runs)
    write_curves_png(Path(f"{stem}-curves.png"), runs)
    return {run.learner: _figures(run) for run in runs}


def _figures(run: TrainingRun) -> dict[str, Any]:
    """A learner's stored values, training convergence and final figures, and the greedy
    evaluation's settling (when it evaluated)."""
    rewards = [r.reward for r in run.records]
    conv = convergence_trial(rewards, window=CONVERGENCE_WINDOW)
    tail = run.records[-max(1, len(run.records) // 10) :]
    figures: dict[str, Any] = {
        "stored_values": run.stored_values,
        "convergence_trial": conv + 1 if conv < len(rewards) else None,
        "final_reward": sum(r.reward for r in tail) / len(tail),
        "final_steps": sum(r.steps for r in tail) / len(tail),
        "final_fully_explored": sum(r.fully_explored for r in tail) / len(tail),
    }
    if run.evaluations:
        settling = settled_trial(run.evaluations, len(run.records))
        figures["evaluation"] = {**asdict(settling), "last": asdict(run.evaluations[-1])}
    return figures


def _print_one(runs: list[TrainingRun], figures: dict[str, Any], meta: dict[str, Any]) -> None:
    """One seed's tables: training, and the greedy evaluation."""
    trials, size, seed = meta["trials"], meta["scene_size"], meta["seed"]
    eval_scenes, eval_dense = meta["eval_scenes"], meta["eval_dense"]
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
        f"0–{min(eval_dense, trials)}, then every {meta['eval_every']}"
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
    for run in runs:
        f = figures[run.learner]
        conv = f["convergence_trial"]
        if "evaluation" in f:
            ev, last = f["evaluation"], f["evaluation"]["last"]
            greedy_table.add_row(
                run.learner,
                _bracket(ev["settled"], ev["before"]),
                "never" if ev["reached"] is None else str(ev["reached"]),
                f"{ev['final']:.0f}",
                f"{ev['threshold']:.0f}",
                f"{last['fully_explored']} of {last['scenes']}",
                f"{last['steps']:.0f}",
            )
        table.add_row(
            run.learner,
            f"{run.stored_values:,}",
            "never" if conv is None else str(conv),
            f"{f['final_reward']:.0f}",
            f"{f['final_steps']:.0f}",
            f"{f['final_fully_explored']:.0%}",
        )
    out.print(table)
    if eval_scenes:
        out.print(greedy_table)


def _bracket(settled: int | None, before: int | None) -> str:
    """A settling trial and, where the checkpoints are sparse, the one before it."""
    if settled is None:
        return "never"
    if before is None or before == settled - 1:
        return str(settled)
    return f"{settled} (not yet at {before})"
