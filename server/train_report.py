"""What ``hri-console train`` prints: one seed's tables (training, greedy evaluation), and with
``--seeds`` every learner's figures as mean ± σ over the seeds (``server.lab.seeds``)."""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

from rich.console import Console
from rich.table import Table

from server.lab.convergence import convergence_trial, settled_trial
from server.lab.seeds import over_seeds
from server.lab.training import TrainingRun
from server.train_curves import CONVERGENCE_WINDOW

__all__ = ["figures_of", "print_one", "print_over_seeds"]


def print_over_seeds(
    out: Console, names: list[str], by_seed: dict[str, Any], trials: int, size: int
) -> dict[str, Any]:
    """The figures of every learner as mean ± σ over the seeds (printed and returned)."""
    table = Table(
        title=f"Training, {trials} trials on {size}×{size} scenes, over {len(by_seed)} seeds "
        f"({', '.join(by_seed)}): mean ± σ"
    )
    columns = (
        "learner",
        "stored values",
        "training: 95 % at trial",
        "final reward",
        "final steps",
        "greedy: 95 % reached and stays",
        "greedy final reward",
    )
    for col in columns:
        table.add_column(col, justify="right")
    result: dict[str, Any] = {}
    for name in names:
        figs = [seed["learners"][name] for seed in by_seed.values()]
        evals = [f.get("evaluation") for f in figs]
        figures = {
            "convergence_trial": over_seeds([f["convergence_trial"] for f in figs]),
            "final_reward": over_seeds([f["final_reward"] for f in figs]),
            "final_steps": over_seeds([f["final_steps"] for f in figs]),
        }
        if all(e is not None for e in evals):
            figures["settled_trial"] = over_seeds([e["settled"] for e in evals if e])
            figures["evaluation_final"] = over_seeds([e["final"] for e in evals if e])
        table.add_row(
            name,
            f"{figs[0]['stored_values']:,}",
            *(figures[k].text() for k in ("convergence_trial", "final_reward", "final_steps")),
            *(figures[k].text() if k in figures else "–" for k in ("settled_trial",
                                                                   "evaluation_final")),
        )  # fmt: skip
        result[name] = {k: asdict(v) for k, v in figures.items()}
    Console(file=out.file, width=max(out.width, 130), soft_wrap=True).print(table)
    return result


def figures_of(run: TrainingRun) -> dict[str, Any]:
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


def print_one(
    out: Console, runs: list[TrainingRun], figures: dict[str, Any], meta: dict[str, Any]
) -> None:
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
