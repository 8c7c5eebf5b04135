"""``hri-console evaluate``: the paper's evaluation protocol on scene files, with a progress
bar, a table per scene and case, the paper's statistics and, with ``--json``, every run.

    hri-console evaluate --scenes DIR_OR_FILES... --controller maxq|flat|frontier|...
        [--policy FILE] [--cases all|equal,travel,...] [--repeats 6] [--json out.json]
        [--max-steps 3000] [--seed 0] [--jobs 1] [--weights W_L,W_P,W_Q]
        [--executor local|ray] [--ray-address auto|ray://HOST:10001]
        [--coefficients "l=4,3,2 p=5,4,3,2 q=5,4,3,2 d=3,6,12,24"] [--operator console|oracle]
        [--victim-slot paper|alone|ask-all|tag-all|learned|SLOT.json]

``--controller`` takes one controller, several (comma-separated), or ``attribution``: the
hand rules and the learners on the same runs (``server.lab.attribution``), with a table that
says what is learned and what is the rule. Every input is checked before the first run; a
bad one is refused with a message that says what and where, and exit code 2.
``server/cli.py`` registers the command.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from server.cli_options import ExecutorOption, RayAddressOption
from server.cli_output import fail
from server.errors import InputError
from server.evaluate_options import (
    parse_coefficients,
    parse_controllers,
    parse_victim_slot,
    parse_weights,
    runner_of,
)

if TYPE_CHECKING:
    from server.deliberation.policy import Policy
    from server.lab.evaluation import EvaluationConfig, RunRecord
    from sim.scene import Scene

__all__ = ["evaluate", "parse_controllers", "parse_victim_slot"]


def _config_dict(
    config: EvaluationConfig, scenes: list[tuple[Scene, str]], policy: str | None
) -> dict[str, Any]:
    from server.app import scene_facts

    coefficients = config.coefficients
    return {
        "controller": config.controller,
        "policy": policy,
        "cases": {name: {"w_l": w.w_l, "w_p": w.w_p, "w_q": w.w_q} for name, w in config.cases},
        "repeats": config.repeats,
        "max_steps": {scene.name: config.step_limit(scene) for scene, _ in scenes},
        "seed": config.seed,
        "mode": "semi_auto",
        "operator": config.operator,
        "victim_slot": None if config.victim_slot is None else config.victim_slot.name,
        "coefficients": {
            "l": list(coefficients.l),
            "p": list(coefficients.p),
            "q": list(coefficients.q),
            "d": list(coefficients.d),
        },
        "scenes": scene_facts(scenes),
    }


def evaluate(
    scenes: Annotated[
        list[str] | None,
        typer.Option(
            "--scenes",
            help="Scene files (.txt), directories of them, or A, B, C (default: A, B, C). "
            "Repeat the option, or list more scenes after it.",
            show_default=False,
        ),
    ] = None,
    more_scenes: Annotated[
        list[str] | None,
        typer.Argument(
            metavar="SCENES",
            help="More scenes (what a shell glob after --scenes expands to).",
            show_default=False,
        ),
    ] = None,
    controller: Annotated[
        str,
        typer.Option(
            help="maxq, flat, frontier, frontier-rule (frontier's brain, MAXQ's target rule) "
            "or maxq-untrained (all-zero tables); several, comma-separated, or 'attribution' "
            "for all five on the same runs."
        ),
    ] = "maxq",
    policy: Annotated[
        Path | None,
        typer.Option(help="Policy file for maxq and flat (default: the shipped one)."),
    ] = None,
    cases: Annotated[
        str,
        typer.Option(help="all, or a comma-separated list of equal, terrain, neighbours, travel."),
    ] = "all",
    repeats: Annotated[int, typer.Option(help="Runs of every scene × start × case.")] = 6,
    json_path: Annotated[
        Path | None, typer.Option("--json", help="Write {runs, summary} here as JSON.")
    ] = None,
    max_steps: Annotated[
        int | None,
        typer.Option(help="Step limit of a run (default: 3000, or 4 per cell above 750 cells)."),
    ] = None,
    seed: Annotated[int, typer.Option(help="Base seed; each run's seed derives from it.")] = 0,
    jobs: Annotated[
        int | None,
        typer.Option(
            help="local: worker processes (1); ray: most runs at once (the cluster's CPUs)."
        ),
    ] = None,
    weights: Annotated[
        str | None,
        typer.Option(help="Add a case 'custom' with these weights: W_L,W_P,W_Q, e.g. 1,1,20."),
    ] = None,
    coefficients: Annotated[
        str | None,
        typer.Option(help="Exploration coefficients, e.g. 'l=4,3,2 q=6,4,3,2' (eqs. 8–10)."),
    ] = None,
    operator: Annotated[
        str,
        typer.Option(
            help="Who answers the prompts: console (sees only the console, makes mistakes) "
            "or oracle (answers from the scene's truth; for comparison only)."
        ),
    ] = "console",
    executor: ExecutorOption = "local",
    ray_address: RayAddressOption = None,
    victim_slot: Annotated[
        str | None,
        typer.Option(
            help="Who calls a possible victim from its best view (issue 16, point 2): a hand "
            "rule on p (paper, alone, ask-all, tag-all), learned (the shipped table) or a "
            "table file (benchmarks/victim_slot.py writes slot.json). Default: the paper's "
            "rule."
        ),
    ] = None,
) -> None:
    """Run the paper's evaluation: every scene × start × weighting case × repeats."""
    from server.app import load_policy, load_scenes
    from server.deliberation.exploration import ExplorationCoefficients
    from server.deliberation.policy import PolicyError
    from server.evaluate_report import print_attribution, print_outcome, print_summary
    from server.lab.attribution import attribute
    from server.lab.errors import LabError
    from server.lab.evaluation import EvaluationConfig, plan_runs, select_cases
    from server.lab.evaluation import evaluate as run_protocol
    from server.lab.evaluation_stats import summarize
    from sim import SceneFormatError

    out = Console(soft_wrap=True)
    if not out.is_terminal:
        # A file or a pipe has no width: give the tables room instead of rich's 80 columns.
        out = Console(soft_wrap=True, width=120)
    err = Console(stderr=True, soft_wrap=True)
    try:
        names = parse_controllers(controller)
        from server.lab.operators import OPERATORS

        if operator not in OPERATORS:
            raise InputError(f"--operator {operator!r}: give one of {', '.join(OPERATORS)}")
        if repeats < 1:
            raise InputError(f"--repeats {repeats}: must be at least 1")
        if max_steps is not None and max_steps < 1:
            raise InputError(f"--max-steps {max_steps}: must be at least 1")
        if jobs is not None and jobs < 1:
            raise InputError(f"--jobs {jobs}: must be at least 1")
        runner = runner_of(executor, jobs, ray_address)
        custom = None if weights is None else parse_weights(weights)
        try:
            chosen = select_cases(cases, custom=custom)
        except ValueError as exc:
            raise InputError(str(exc)) from None
        coefs = (
            ExplorationCoefficients() if coefficients is None else parse_coefficients(coefficients)
        )
        if json_path is not None and not json_path.parent.is_dir():
            raise InputError(f"--json {json_path}: the directory {json_path.parent} does not exist")
        if json_path is not None and json_path.is_dir():
            raise InputError(f"--json {json_path}: is a directory; give a file name")
        loaded = load_scenes([*(scenes or []), *(more_scenes or [])] or ["A", "B", "C"])
        slot = None if victim_slot is None else parse_victim_slot(victim_slot)
        configs = {
            name: EvaluationConfig(
                controller=name,  # type: ignore[arg-type]
                cases=chosen,
                repeats=repeats,
                max_steps=max_steps,
                seed=seed,
                coefficients=coefs,
                operator=operator,
                victim_slot=slot,
            )
            for name in names
        }
        learned: Policy | None = None
        policy_source: str | None = None
        if any(c.needs_policy for c in configs.values()):
            learned, policy_source = load_policy(policy)
            for name, config in configs.items():
                if config.needs_policy:
                    learned.brain(name)  # refuse a policy without this learner's tables
        elif policy is not None:
            err.print(f"note: {', '.join(names)} use(s) no policy; --policy ignored")
    except (InputError, SceneFormatError, PolicyError) as exc:
        raise fail(exc) from None

    workers = jobs or 1
    where = f" on {workers} processes" if workers > 1 else ""
    if runner is not None and runner.name != "local":
        where = f" on {runner.describe()}"
    scene_list = [s for s, _ in loaded]
    specs = plan_runs(scene_list, next(iter(configs.values())))
    out.print(
        f"Evaluating [bold]{', '.join(names)}[/] on {len(loaded)} scene(s), "
        f"{len(chosen)} case(s) × {repeats} repeat(s): {len(specs)} runs"
        + (" each, the same runs for every controller" if len(names) > 1 else "")
        + where,
        highlight=False,
    )
    records: dict[str, list[RunRecord]] = {}
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        console=err,
        transient=True,
    ) as progress:
        task = progress.add_task("runs", total=len(specs) * len(names))

        def advance(record: RunRecord) -> None:
            progress.update(
                task,
                advance=1,
                description=f"{record.controller}: {record.scene} start {record.start} "
                f"{record.case} #{record.repeat}: {record.steps} steps",
            )

        for name, config in configs.items():
            try:
                records[name] = run_protocol(
                    scene_list,
                    config,
                    policy=learned,
                    jobs=workers,
                    progress=advance,
                    executor=runner,
                )
            except LabError as exc:
                err.print(f"[bold red]error:[/] {exc}", highlight=False)
                raise typer.Exit(1) from None
    summaries = {name: summarize(runs) for name, runs in records.items()}
    data: dict[str, Any]
    if len(names) == 1:
        (name,) = names
        print_summary(out, summaries[name], records[name])
        config_data = _config_dict(configs[name], loaded, policy_source)
        data = {
            "runs": [r.as_dict() for r in records[name]],
            "summary": {**summaries[name].as_dict(), "config": config_data},
        }
        from server.lab.evaluation_effects import effects_markdown

        effects = effects_markdown(records[name])
        if effects is not None:
            out.print(
                "Each weight against equal weights on what it names (bold), paired by scene × "
                "start cluster, two-sided t-test:\n" + effects,
                highlight=False,
                markup=False,
            )
            data["summary"]["weight_effects_markdown"] = effects
    else:
        for name in names:
            print_outcome(out, summaries[name], records[name])
        attribution = attribute(records)
        print_attribution(out, attribution)
        config_data = _config_dict(configs[names[0]], loaded, policy_source)
        config_data["controller"] = names
        data = {
            "runs": [r.as_dict() for name in names for r in records[name]],
            "summaries": {name: summaries[name].as_dict() for name in names},
            "attribution": attribution.as_dict(),
            "attribution_markdown": attribution.markdown(),
            "config": config_data,
        }
    if json_path is not None:
        try:
            json_path.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", "utf-8")
        except OSError as exc:
            raise fail(f"--json {json_path}: cannot write the results ({exc.strerror})") from None
        count = sum(len(v) for v in records.values())
        out.print(f"Wrote {count} runs and the summary to {json_path}", highlight=False)
