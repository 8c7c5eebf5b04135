"""What ``hri-console train --seeds`` prints over the seeds: every learner's figures as
mean ± σ (``server.lab.seeds``)."""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

from rich.console import Console
from rich.table import Table

from server.lab.seeds import over_seeds

__all__ = ["print_over_seeds"]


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
