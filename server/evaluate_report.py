"""What ``hri-console evaluate`` prints: a table per scene (each case's measures with their
spread) and the summary with the paper's statistics."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from rich.console import Console
from rich.table import Table

if TYPE_CHECKING:
    from server.lab.attribution import Attribution
    from server.lab.cluster_stats import BlockedTest
    from server.lab.evaluation import RunRecord
    from server.lab.evaluation_stats import PairedTest, SceneSummary, Spread, Summary

__all__ = [
    "print_attribution",
    "print_outcome",
    "print_scene",
    "print_summary",
    "print_tests",
]


def _num(value: float, spec: str = ".1f") -> str:
    return "n/a" if math.isnan(value) else format(value, spec)


def _pm(s: Spread, spec: str = ".0f") -> str:
    if math.isnan(s.sd):
        return _num(s.mean, spec)
    return f"{_num(s.mean, spec)} ± {_num(s.sd, spec)}"


def _p(value: float) -> str:
    return "n/a" if math.isnan(value) else f"{value:.3g}"


def print_scene(out: Console, scene: SceneSummary) -> None:
    """The table of one scene's cases and its statistics."""
    table = Table(title=f"scene {scene.scene}")
    for column in (
        "case",
        "runs",
        "steps ± σ",
        "fully explored",
        "coverage",
        "collisions",
        "victims",
        "false tags",
        "HC requests",
    ):
        table.add_column(column, justify="left" if column == "case" else "right")
    for case in (*scene.cases, scene.overall):
        table.add_row(
            case.case,
            str(case.runs),
            _pm(case.steps),
            f"{case.fully_explored}/{case.runs}",
            f"{_num(100 * case.coverage.mean)} %",
            _num(case.collisions.mean, ".2f"),
            f"{_num(case.victims_found.mean)}/{case.victims_total}",
            _num(case.false_tags.mean, ".2f"),
            _num(case.hc_requests.mean),
            end_section=case is scene.cases[-1],
        )
    out.print(table)
    print_tests(out, scene.anova, scene.tests, unit="start")
    for note in scene.notes:
        out.print(f"  {note}", highlight=False)


def print_tests(
    out: Console, anova: BlockedTest, tests: tuple[PairedTest, ...], *, unit: str
) -> None:
    """The cases compared, blocked by ``unit``, and the travel case's t-tests, each p with
    the number of clusters it rests on (repeats are averaged within a cluster first)."""
    line = (
        f"  cases blocked by {unit}, {anova.clusters} clusters × {len(anova.cases)} cases "
        f"(repeats averaged): repeated-measures ANOVA F({anova.df_between}, "
        f"{anova.df_within}) = {_num(anova.f, '.3f')}, p = {_p(anova.p)}; Friedman "
        f"χ² = {_num(anova.chi2, '.3f')}, p = {_p(anova.friedman_p)} "
        f"(n = {anova.clusters} clusters)"
    )
    out.print(line + (f"  ({anova.note})" if anova.note else ""), highlight=False)
    for test in tests:
        line = (
            f"  paired t-test by {unit}, {test.case} < {test.other}: mean difference "
            f"{_num(test.mean_difference)} steps, t({test.df}) = {_num(test.t, '.3f')}, "
            f"one-tailed p = {_p(test.p)} (n = {test.clusters} clusters)"
        )
        out.print(line + (f"  ({test.note})" if test.note else ""), highlight=False)


def print_summary(out: Console, summary: Summary, records: list[RunRecord]) -> None:
    """Every scene's table, then the outcome over all runs."""
    for scene in summary.scenes:
        print_scene(out, scene)
    if summary.pooled is not None:
        out.print(f"all {len(summary.scenes)} scenes together:", highlight=False)
        print_tests(out, summary.pooled, summary.pooled_tests, unit="scene × start")
    print_outcome(out, summary, records, tests=False)


def print_outcome(
    out: Console, summary: Summary, records: list[RunRecord], *, tests: bool = True
) -> None:
    """One line: the outcome over all runs; with ``tests``, the comparison of the cases
    over every cluster (pooled over the scenes, or the one scene's)."""
    explored = sum(r.fully_explored for r in records)
    found = sum(r.victims_found for r in records)
    total = sum(r.victims_total for r in records)
    out.print(
        f"{summary.controller}: {len(records)} runs, {explored} fully explored, "
        f"{sum(r.collision_total for r in records)} collisions, {found}/{total} victims "
        f"found, {total - found} missed, {sum(r.false_tags for r in records)} false tags, "
        f"{sum(r.hc_requests for r in records)} HC requests",
        highlight=False,
    )
    if not tests or (summary.pooled is None and not summary.scenes):
        return
    if len({r.case for r in records}) < 2:
        return
    if summary.pooled is not None:
        print_tests(out, summary.pooled, summary.pooled_tests, unit="scene × start")
    elif summary.scenes:
        scene = summary.scenes[0]
        print_tests(out, scene.anova, scene.tests, unit="start")


def print_attribution(out: Console, attribution: Attribution) -> None:
    """The attribution table: every controller on the same runs, against plain
    nearest-frontier and the best hand rule, paired by scene × start cluster."""
    from server.lab.attribution import ALPHA, MAX_SCENE_COLUMNS

    best = attribution.best_rule or "best hand rule"
    shown = attribution.scenes if len(attribution.scenes) <= MAX_SCENE_COLUMNS else ()
    wide = Console(file=out.file, width=max(out.width, 170), soft_wrap=True)
    table = Table(
        title="attribution: the same runs; differences are mean ± s.e. over scene × start "
        "clusters (repeats and cases averaged in each), two-sided paired t-test"
    )
    columns = (
        "controller",
        "runs",
        "steps",
        *shown,
        "explored",
        "victims",
        "vs frontier",
        f"vs {best}",
        "runs = it",
    )
    for column in columns:
        table.add_column(
            column, justify="left" if column == "controller" else "right", no_wrap=True
        )
    for r in attribution.rows:
        table.add_row(r.controller + (" (rule)" if r.hand_rule else ""), *r.cells(shown))
    wide.print(table)
    for r in attribution.rows:
        if r.hand_rule or r.vs_best_rule is None:
            continue
        if r.credited:
            verdict = "did the whole task with fewer steps than the best hand rule: learned"
        elif not r.complete:
            verdict = "did not do the whole task in every run: its steps are no gain"
        elif r.rules_missing:
            verdict = (
                f"compared with {attribution.best_rule} only: {', '.join(r.rules_missing)} "
                "(the rule without learning) was not run, so no lead is credited to learning "
                "(--controller attribution runs every hand rule)"
            )
        else:
            verdict = (
                f"no significant lead over the best hand rule (two-sided p ≥ {ALPHA} or "
                "more steps): no gain credited to learning"
            )
        out.print(f"  {r.controller}: {verdict}", highlight=False)
