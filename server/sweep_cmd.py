"""``hri-console sweep``: a grid of evaluations (controllers × policies × seeds × scenes ×
cases × repeats, from a TOML file: ``server.lab.sweep``) on this machine's processes or on a
Ray cluster, written as one JSON of runs like ``evaluate``'s and summarised with the
statistics over scene × start clusters.

    hri-console sweep FILE.toml --json OUT [--executor local|ray] [--jobs N]
        [--ray-address auto|ray://HOST:10001] [--resume]

The JSON file is kept up to date while the sweep runs (``server.lab.sweep_output``): Ctrl-C
leaves the runs done so far in it, and ``--resume`` runs only the rest. A unit whose worker
died is run once more, then reported failed; the sweep goes on, lists the failed units at
the end and exits with code 1. Bad input is refused before anything runs (exit code 2).
``server/cli.py`` registers the command.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from server.cli_options import ExecutorOption, RayAddressOption
from server.cli_output import fail
from server.errors import InputError

if TYPE_CHECKING:
    from server.deliberation.policy import Policy
    from server.lab.sweep import SweepSpec

__all__ = ["sweep"]


def _policies(spec: SweepSpec, err: Console) -> tuple[list[Policy], list[str], dict[str, str]]:
    """The sweep's policies (when a controller uses one), their labels and contents' hashes."""
    from server.app import load_policy
    from server.lab.evaluation import EvaluationConfig
    from server.lab.sweep import SHIPPED
    from server.policy_files import policy_sha256

    needed = any(EvaluationConfig(c).needs_policy for c in spec.controllers)  # type: ignore[arg-type]
    if not needed:
        if spec.policies != (None,):
            err.print("note: no controller of this sweep uses a policy; policies ignored")
        return [], [SHIPPED] * len(spec.policies), {}
    policies, labels, hashes = [], [], {}
    for path in spec.policies:
        policy, _ = load_policy(None if path is None else Path(path))
        label = SHIPPED if path is None else path
        for controller in spec.controllers:
            if EvaluationConfig(controller).needs_policy:  # type: ignore[arg-type]
                policy.brain(controller)  # refuse a policy without this learner's tables
        policies.append(policy)
        labels.append(label)
        hashes[label] = policy_sha256(path)
    return policies, labels, hashes


def sweep(
    file: Annotated[Path, typer.Argument(help="The sweep file (TOML; see docs/cluster.md).")],
    json_path: Annotated[
        Path, typer.Option("--json", help="Write {runs, summary} here, kept up to date.")
    ],
    executor: ExecutorOption = "local",
    jobs: Annotated[
        int | None,
        typer.Option(help="local: worker processes (1); ray: most units at once (2 per CPU)."),
    ] = None,
    ray_address: RayAddressOption = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="Skip the runs already in the --json file.")
    ] = False,
) -> None:
    """Run a sweep of evaluations over a grid, here or on a Ray cluster."""
    from server.app import load_scenes, scene_facts
    from server.deliberation.policy import PolicyError
    from server.lab.errors import LabError
    from server.lab.executor import make_executor
    from server.lab.sweep import read_sweep
    from server.lab.sweep_output import SweepOutput
    from server.lab.sweep_run import plan_sweep, run_sweep
    from sim import SceneFormatError

    out = Console(soft_wrap=True, width=None if Console().is_terminal else 140)
    err = Console(stderr=True, soft_wrap=True)
    try:
        if jobs is not None and jobs < 1:
            raise InputError(f"--jobs {jobs}: must be at least 1")
        if not json_path.parent.is_dir():
            raise InputError(f"--json {json_path}: the directory {json_path.parent} does not exist")
        if json_path.is_dir():
            raise InputError(f"--json {json_path}: is a directory; give a file name")
        if json_path.exists() and not resume:
            raise InputError(
                f"--json {json_path}: exists; give --resume to continue that sweep, or another file"
            )
        spec = read_sweep(file)
        loaded = load_scenes(list(spec.scenes))
        policies, labels, hashes = _policies(spec, err)
        scenes = [scene for scene, _ in loaded]
        plan = plan_sweep(spec, scenes, labels)
        identity = {"sweep": spec.as_dict(), "policies": hashes, "scenes": scene_facts(loaded)}
        chosen = make_executor(executor, workers=jobs, address=ray_address)
        where = chosen.describe()
        output = SweepOutput(json_path, plan, identity, about={"executor": where})
        skip = output.resume() if resume else set()
    except (InputError, SceneFormatError, PolicyError, LabError, ValueError) as exc:
        raise fail(exc) from None

    total = len(plan.units)
    out.print(
        f"Sweep {file}: {len(plan.groups)} group(s) (controller × policy × seed), "
        f"{total} runs on {where}" + (f"; {len(skip)} already in {json_path}" if skip else ""),
        highlight=False,
    )
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn())
    with Progress(*columns, TimeRemainingColumn(), console=err, transient=True) as progress:
        task = progress.add_task("runs", total=total, completed=len(skip))

        reruns = []

        def heard(unit: Any, outcome: Any) -> None:
            output.add(unit, outcome)
            if outcome.ok and outcome.attempts > 1:
                reruns.append(unit)
            group = plan.groups[unit.group]
            done = "failed" if not outcome.ok else f"{outcome.result.steps} steps"
            progress.update(
                task,
                advance=1,
                description=f"{group.controller} seed {group.seed}: {unit.spec.scene} "
                f"start {unit.spec.start} {unit.spec.case} #{unit.spec.repeat}: {done}",
            )

        try:
            run_sweep(plan, scenes, policies, chosen, skip=skip, on_outcome=heard)
        except KeyboardInterrupt:
            output.write()
            err.print(
                f"interrupted: {len(output.runs)} of {total} runs are in {json_path}; run "
                "the same command with --resume to do the rest",
                highlight=False,
            )
            raise typer.Exit(130) from None
        except (LabError, OSError) as exc:
            output.write()
            raise fail(exc, 1) from None
    summary = output.finish()
    _print(out, summary)
    out.print(f"Wrote {len(output.runs)} runs and the summary to {json_path}", highlight=False)
    if reruns:
        out.print(f"{len(reruns)} unit(s) ran again after their worker died", highlight=False)
    if output.failed:
        err.print(f"[bold red]{len(output.failed)} unit(s) failed:[/]", highlight=False)
        for failure in output.failed.values():
            err.print(
                f"  {failure['controller']} seed {failure['base_seed']} scene "
                f"{failure['scene']!r} start {failure['start']} case {failure['case']!r} "
                f"repeat {failure['repeat']} (run seed {failure['seed']}), "
                f"{failure['attempts']} attempt(s): {failure['error']}",
                highlight=False,
                markup=False,
            )
        raise typer.Exit(1)


def _print(out: Console, summary: dict[str, Any]) -> None:
    """A row per group, then each attribution table (markdown, as in docs/benchmarks.md)."""
    table = Table(title="Sweep: each controller × policy × seed over all its runs")
    for column in ("controller", "policy", "seed", "runs", "mean steps", "fully explored"):
        table.add_column(column, justify="left" if column in ("controller", "policy") else "right")
    for group in summary["groups"]:
        steps, explored = "–", "–"
        if group["summary"] is not None:
            overall = [s["all"] for s in group["summary"]["scenes"].values()]
            runs = sum(o["runs"] for o in overall)
            steps = f"{sum(o['steps']['mean'] * o['runs'] for o in overall) / runs:.1f}"
            explored = f"{sum(o['fully_explored'] for o in overall)}/{runs}"
        table.add_row(
            group["controller"],
            group["policy"] or "–",
            str(group["base_seed"]),
            f"{group['runs']}/{group['planned']}",
            steps,
            explored,
        )
    out.print(table)
    for entry in summary["attribution"]:
        policy = f", policy {entry['policy']}" if entry["policy"] else ""
        out.print(f"\nAttribution, seed {entry['base_seed']}{policy}:", highlight=False)
        out.print(entry.get("markdown") or entry.get("note"), highlight=False, markup=False)
