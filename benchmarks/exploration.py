"""How the controllers explore the benchmark scenes A, B, C: the paper's evaluation protocol.

Every scene × start × weighting case × repeat is one semi-autonomous run with the simulated
operator answering the prompts (``server.lab.evaluation``); every controller meets
the same seeds, so the same wheel slips. Figures per controller × scene: mean steps (σ), the
share of runs fully explored, coverage, collisions, victims found / total, false tags and HC
requests. Targets (issue 3), checked on the subject controller (MAXQ unless ``--subject``
says otherwise): every run fully explored, no collision, every victim found, no false tag,
mean steps ≤ 900 on each scene, and the subject's mean steps over all runs no more than
nearest-frontier's over the same runs. Baselines measured in the same run (issue 16's
attribution, ``server.lab.attribution``): plain nearest frontier; nearest-frontier's brain
with MAXQ's target rule (``frontier-rule``: the rule, no learning); MAXQ over all-zero tables
(``maxq-untrained``); flat Q when the policy holds it. The attribution table pairs them by
scene × start cluster and credits a lead to learning only where it beats the best hand
rule. Scenes A, B, C as the package ships them (``sim/scenes``, kept equal to the team's
copies by ``tests/sim/test_shared_scenes.py``), or the scene files of ``--scenes DIR``; the
policy from ``--policy``, else the shipped one.

The paper's protocol has 6 repeats; 1 by default here keeps the run to a few minutes.

    python benchmarks/exploration.py [--repeats 1] [--cases all] [--controllers auto]
        [--subject maxq] [--policy FILE] [--max-steps 3000] [--jobs 1] [--json PATH]
        [--scenes DIR]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _one_core  # noqa: F401 — before numpy: one core per process of the pool
from _common import report
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

import sim
from server.deliberation.policy import Policy, PolicyError
from server.evaluate_report import print_attribution
from server.lab.attribution import attribute
from server.lab.evaluation import (
    ATTRIBUTION,
    CONTROLLERS,
    EvaluationConfig,
    RunRecord,
    evaluate,
    select_cases,
)
from server.lab.evaluation_stats import Summary, summarize
from server.policy_files import read_policy, shipped_policy

SCENES = ("A", "B", "C")
STEPS_TARGET = 900.0


def load_benchmark_scenes(directory: str | None = None) -> tuple[list[sim.Scene], str]:
    """Scenes A, B, C as the package ships them (or every scene file in ``directory``), and
    where they came from."""
    if directory is None:
        return [sim.resolve_scene(n) for n in SCENES], "the package's scenes"
    from server.app import load_scenes

    return [scene for scene, _ in load_scenes([directory])], directory


def controllers_to_run(spec: str, policy: Policy | None) -> list[str]:
    """``auto``: the attribution's controllers (``ATTRIBUTION``), flat only when the policy
    holds flat Q; else the names."""
    if spec == "auto":
        names = list(ATTRIBUTION)
        if policy is None or "flat" not in policy.tables:
            names.remove("flat")
        return names
    names = [n.strip() for n in spec.split(",")]
    for name in names:
        if name not in CONTROLLERS:
            raise SystemExit(f"--controllers {spec!r}: {name!r} is not one of {CONTROLLERS}")
    return list(dict.fromkeys(names))


def fmt(value: float, spec: str = ".1f") -> str:
    return "n/a" if math.isnan(value) else format(value, spec)


def print_table(summaries: dict[str, Summary], problems: dict[str, str]) -> None:
    """The table of controllers × scenes."""
    table = Table(title="exploration: controllers × scenes (all starts and cases)")
    for column in (
        "controller",
        "scene",
        "runs",
        "steps ± σ",
        "fully explored",
        "coverage",
        "collisions",
        "victims found",
        "false tags",
        "HC requests",
    ):
        table.add_column(column, justify="left" if column in ("controller", "scene") else "right")
    for name, summary in summaries.items():
        for scene in summary.scenes:
            s = scene.overall
            steps = fmt(s.steps.mean, ".0f")
            if not math.isnan(s.steps.sd):
                steps += f" ± {s.steps.sd:.0f}"
            table.add_row(
                name,
                scene.scene,
                str(s.runs),
                steps,
                f"{s.fully_explored}/{s.runs}",
                f"{fmt(100 * s.coverage.mean)} %",
                str(round(s.collisions.mean * s.runs)),
                f"{round(s.victims_found.mean * s.runs)}/{s.victims_total * s.runs}",
                str(round(s.false_tags.mean * s.runs)),
                fmt(s.hc_requests.mean),
                end_section=scene is summary.scenes[-1],
            )
    console = Console(width=max(Console().width, 130), soft_wrap=True)
    console.print(table)
    for name, problem in problems.items():
        console.print(f"[bold]{name}[/]: not run: {problem}", highlight=False)


def mean_steps(runs: list[RunRecord]) -> float:
    """The mean steps of ``runs``."""
    return sum(r.steps for r in runs) / len(runs)


def check_rows(
    subject: str,
    summaries: dict[str, Summary],
    records: dict[str, list[RunRecord]],
    problems: dict[str, str],
) -> tuple[list[tuple[str, float, str, str]], list[dict[str, Any]]]:
    """The report's rows and the checks (name, value, target, passed)."""
    rows: list[tuple[str, float, str, str]] = []
    checks: list[dict[str, Any]] = []

    def add(
        measure: str, value: float, unit: str, target: str, passed: bool, checked: bool
    ) -> None:
        if not checked:  # a baseline's figure: shown against the target, not checked
            rows.append(
                (measure, value, unit, f"baseline: {'meets' if passed else 'misses'} {target}")
            )
            return
        rows.append((measure, value, unit, f"target {target}: {'pass' if passed else 'MISS'}"))
        checks.append({"measure": measure, "value": value, "target": target, "passed": passed})

    if subject in problems or subject not in summaries:
        why = problems.get(subject, "not among --controllers")
        rows.append((f"{subject}: not run (see above)", math.nan, "", "target: runs: MISS"))
        checks.append(
            {"measure": f"{subject} runs", "value": why, "target": "run", "passed": False}
        )
    for name, summary in summaries.items():
        runs = records[name]
        is_subject = name == subject
        explored = 100 * sum(r.fully_explored for r in runs) / len(runs)
        found = 100 * sum(r.victims_found for r in runs) / sum(r.victims_total for r in runs)
        collisions = sum(r.collision_total for r in runs)
        false_tags = sum(r.false_tags for r in runs)
        add(
            f"{name}: runs fully explored",
            explored,
            "%",
            "= 100",
            explored == 100,
            is_subject,
        )
        add(f"{name}: collisions", collisions, "", "= 0", collisions == 0, is_subject)
        add(f"{name}: victims found", found, "%", "= 100", found == 100, is_subject)
        add(f"{name}: false tags", false_tags, "", "= 0", false_tags == 0, is_subject)
        for scene in summary.scenes:
            mean = scene.overall.steps.mean
            add(
                f"{name}: mean steps on {scene.scene}",
                mean,
                "steps",
                f"≤ {STEPS_TARGET:.0f}",
                mean <= STEPS_TARGET,
                is_subject,
            )
    if subject != "frontier" and subject in summaries and "frontier" in summaries:
        difference = mean_steps(records[subject]) - mean_steps(records["frontier"])
        add(
            f"{subject} − frontier: mean steps, all runs",
            difference,
            "steps",
            "≤ 0",
            difference <= 0,
            True,
        )
        for scene in summaries[subject].scenes:
            other = summaries["frontier"].scene(scene.scene)
            rows.append(
                (
                    f"{subject} − frontier: mean steps on {scene.scene}",
                    scene.overall.steps.mean - other.overall.steps.mean,
                    "steps",
                    "per scene, informative",
                )
            )
    return rows, checks


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1, help="runs of each scene×start×case")
    parser.add_argument("--cases", default="all", help="all, or e.g. equal,travel")
    parser.add_argument(
        "--controllers", default="auto", help="auto (the attribution's five) or a list"
    )
    parser.add_argument("--scenes", metavar="DIR", help="scene files instead of A, B, C")
    parser.add_argument("--subject", default="maxq", help="the controller the targets are for")
    parser.add_argument("--policy", metavar="FILE", help="policy file (default: shipped)")
    parser.add_argument("--max-steps", type=int, help="step limit of a run (default: 3000)")
    parser.add_argument("--seed", type=int, default=0, help="base seed of the runs")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes")
    parser.add_argument("--json", metavar="PATH", help="write the results as JSON")
    parser.add_argument(
        "--operator",
        choices=("console", "oracle"),
        default="console",
        help="who answers the prompts: console (sees only the console, errs) or oracle",
    )
    args = parser.parse_args()
    if args.subject not in CONTROLLERS:
        raise SystemExit(f"--subject {args.subject!r}: not one of {CONTROLLERS}")
    try:
        cases = select_cases(args.cases)
    except ValueError as exc:
        raise SystemExit(str(exc)) from None

    scenes, source = load_benchmark_scenes(args.scenes)
    policy: Policy | None = None
    policy_problem = ""
    try:
        policy = read_policy(args.policy) if args.policy else shipped_policy()
    except PolicyError as exc:
        policy_problem = str(exc)
    names = controllers_to_run(args.controllers, policy)

    problems: dict[str, str] = {}
    configs: dict[str, EvaluationConfig] = {}
    for name in names:
        config = EvaluationConfig(
            controller=name,  # type: ignore[arg-type]
            cases=cases,
            repeats=args.repeats,
            max_steps=args.max_steps,
            seed=args.seed,
            operator=args.operator,
        )
        if config.needs_policy:
            if policy is None:
                problems[name] = policy_problem
                continue
            try:
                policy.brain(name)
            except PolicyError as exc:
                problems[name] = str(exc)
                continue
        configs[name] = config
    runs_each = sum(len(s.starts) for s in scenes) * len(cases) * args.repeats
    records: dict[str, list[RunRecord]] = {}
    with Progress(transient=True) as progress:
        task = progress.add_task("runs", total=runs_each * len(configs))
        for name, config in configs.items():
            progress.update(task, description=name)
            records[name] = evaluate(
                scenes,
                config,
                policy=policy,
                jobs=args.jobs,
                progress=lambda _record: progress.advance(task),
            )
    summaries = {name: summarize(runs) for name, runs in records.items()}
    Console(soft_wrap=True).print(
        f"scenes from {source}; {len(cases)} case(s) × {args.repeats} repeat(s) × every start: "
        f"{runs_each} runs per controller"
    )
    print_table(summaries, problems)
    attribution = attribute(records) if records else None
    if attribution is not None:
        print_attribution(Console(soft_wrap=True), attribution)
    rows, checks = check_rows(args.subject, summaries, records, problems)
    if attribution is not None and args.subject in records and attribution.best_rule:
        test = attribution.row(args.subject).vs_best_rule
        if test is not None:
            rows.append(
                (
                    f"{args.subject} − {attribution.best_rule} (best hand rule), by cluster",
                    test.mean_difference,
                    "steps",
                    ("p n/a" if math.isnan(test.p) else f"p = {test.p:.2g}")
                    + f" over {test.clusters} scene × start clusters; "
                    + ("learned" if attribution.row(args.subject).credited else "not credited"),
                )
            )
    report(
        "exploration",
        rows,
        figures={
            "scenes": source,
            "cases": [name for name, _ in cases],
            "repeats": args.repeats,
            "max_steps": args.max_steps,
            "seed": args.seed,
            "subject": args.subject,
            "controllers": {n: s.as_dict()["scenes"] for n, s in summaries.items()},
            "attribution": None if attribution is None else attribution.as_dict(),
            "not_run": problems,
            "checks": checks,
            "targets": {
                "fully_explored_share": 1.0,
                "collisions": 0,
                "victims_found_share": 1.0,
                "false_tags": 0,
                "mean_steps_per_scene": STEPS_TARGET,
                "subject_minus_frontier_mean_steps": 0.0,
            },
        },
        baseline={n: s.as_dict()["scenes"] for n, s in summaries.items() if n != args.subject},
        json_path=args.json,
    )
    return 0 if checks and all(c["passed"] for c in checks) else 1


if __name__ == "__main__":
    raise SystemExit(main())
