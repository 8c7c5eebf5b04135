"""``hri-console train``: MAXQ and flat Q-learning on freshly generated scenes.

Writes the policy file (both learners' tables), the learning curves as CSV and as a PNG like
the paper's Fig. 7a, and prints each learner's stored values and convergence. Two curves per
learner: the training curve (each epsilon-greedy trial's reward, ``<stem>-curves.csv``) and
the greedy evaluation curve (the frozen policy on held-out scenes at checkpoints,
``<stem>-eval.csv``); the PNG draws one panel each.
"""

from __future__ import annotations

import json
import os
import queue as queues
import threading
from collections.abc import Callable
from multiprocessing import get_context
from pathlib import Path
from typing import Annotated, Any, NoReturn

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from server.cli_options import ExecutorOption, RayAddressOption
from server.deliberation.policy import Policy
from server.lab.errors import LabError
from server.lab.executor import Executor, Outcome, make_executor
from server.lab.seeds import parse_seeds
from server.lab.sweep_train import TrainUnit, train_units
from server.lab.training import (
    TrainingConfig,
    TrainingRun,
    train,
)
from server.policy_files import write_policy
from server.train_curves import write_curves_csv, write_curves_png, write_eval_csv
from server.train_report import figures_of, print_one, print_over_seeds

__all__ = ["train_command"]

out = Console(soft_wrap=True)
err = Console(stderr=True, soft_wrap=True)

_DEFAULTS = TrainingConfig()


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
    jobs: Annotated[
        int | None,
        typer.Option(
            help="local: learner × seed units trained in parallel processes (2); "
            "ray: most units at once (default: the cluster's CPUs)."
        ),
    ] = None,
    executor: ExecutorOption = "local",
    ray_address: RayAddressOption = None,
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

    if jobs is not None and jobs < 1:
        _refuse(f"--jobs {jobs}: must be at least 1")
    try:
        chosen = _executor(executor, jobs, ray_address, units=len(names) * len(seed_list))
    except ValueError as error:
        _refuse(str(error))

    summary: dict[str, Any] = {"seeds": seed_list, "by_seed": {}}
    done: dict[int, dict[str, Any]] = {}

    def seed_done(s: int, runs: list[TrainingRun]) -> None:
        """A seed's learners all trained: its files now, so an interrupted run keeps it."""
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
        done[s] = {
            "path": path,
            "runs": runs,
            "meta": meta,
            "figures": _write_seed(path, runs, meta),
        }

    try:
        _train_all(names, configs, chosen, seed_done)
    except LabError as error:
        err.print(f"[bold red]error:[/] {error}", highlight=False)
        if done:
            kept = ", ".join(str(entry["path"]) for entry in done.values())
            err.print(f"kept the seeds that finished: {kept}", highlight=False)
        raise typer.Exit(1) from None
    for s in seed_list:
        entry = done[s]
        path, runs, meta, figures = entry["path"], entry["runs"], entry["meta"], entry["figures"]
        summary["by_seed"][str(s)] = {"meta": meta, "learners": figures}
        if seeds is None:
            summary = {"meta": meta, "learners": figures}
            print_one(out, runs, figures, meta)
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


def _executor(name: str, jobs: int | None, address: str | None, *, units: int) -> Executor | None:
    """Where the units run: ``None`` for this process (local with one job, or one unit),
    else the executor (``ValueError`` names a bad choice)."""
    if name == "local":
        workers = 2 if jobs is None else jobs
        if address is None and (workers <= 1 or units == 1):
            return None
        return make_executor("local", workers=min(workers, units), address=address)
    return make_executor(name, workers=jobs, address=address)


def _train_all(
    names: list[str],
    configs: dict[int, TrainingConfig],
    executor: Executor | None,
    seed_done: Callable[[int, list[TrainingRun]], None],
) -> None:
    """Every learner on every seed, here or on ``executor``; ``seed_done`` hears each seed
    whose learners all finished, as it finishes. A ``LabError`` when some unit failed."""
    work = [(s, n) for s in configs for n in names]
    base = next(iter(configs.values()))
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
    )
    label = {key: f"training {key[1]}" + (f" seed {key[0]}" if len(configs) > 1 else "")
             for key in work}  # fmt: skip
    runs: dict[tuple[int, str], TrainingRun] = {}

    def finished(key: tuple[int, str], run: TrainingRun) -> None:
        runs[key] = run
        if all((key[0], n) in runs for n in names):
            seed_done(key[0], [runs[(key[0], n)] for n in names])

    with Progress(*columns, console=err) as progress:
        bars = {key: progress.add_task(label[key], total=base.trials) for key in work}
        if executor is None:
            for key in work:
                bar = bars[key]
                run = train(
                    key[1],  # type: ignore[arg-type]
                    configs[key[0]],
                    progress=lambda _record, bar=bar: progress.advance(bar),  # type: ignore[misc]
                )
                finished(key, run)
            return

        def heard(outcome: Outcome[TrainUnit, TrainingRun]) -> None:
            key = (outcome.unit.seed, outcome.unit.learner)
            progress.update(bars[key], completed=base.trials)
            if outcome.result is not None:
                finished(key, outcome.result)

        seeds = list(configs)
        if executor.name != "local":
            train_units(executor, names, seeds, base, on_outcome=heard)  # type: ignore[arg-type]
            return
        with get_context("spawn").Manager() as manager:
            queue = manager.Queue()
            stop = threading.Event()
            drain = threading.Thread(target=_drain, args=(queue, progress, bars, stop))
            drain.start()
            try:
                train_units(
                    executor,
                    names,  # type: ignore[arg-type]
                    seeds,
                    base,
                    on_outcome=heard,
                    trials_heard=queue,
                )
            finally:
                stop.set()
                drain.join()


def _drain(queue: Any, progress: Progress, bars: dict[Any, Any], stop: threading.Event) -> None:
    """Advance the bars by the trials the local workers report, until ``stop``."""
    while not stop.is_set():
        try:
            key = queue.get(timeout=0.2)
        except queues.Empty:
            continue
        except (EOFError, OSError):
            return  # the manager went away
        task = bars[tuple(key)]
        if not progress.tasks[task].finished:
            progress.advance(task)


def _write_seed(path: Path, runs: list[TrainingRun], meta: dict[str, Any]) -> dict[str, Any]:
    """One seed's policy, curves (CSV, PNG) and figures per learner."""
    write_policy(path, Policy({r.learner: r.tables for r in runs}, meta))
    stem = path.with_suffix("")
    write_curves_csv(Path(f"{stem}-curves.csv"), runs)
    if meta["eval_scenes"]:
        write_eval_csv(Path(f"{stem}-eval.csv"), runs)
    write_curves_png(Path(f"{stem}-curves.png"), runs)
    return {run.learner: figures_of(run) for run in runs}
