"""Attribution (issue 16, point 1): what of a controller's figures is learned, what written down.

The same runs (same scenes, starts, cases, repeats and seeds: ``evaluation.plan_runs``) of
the hand rules and the learners side by side (``evaluation.ATTRIBUTION``): plain nearest
frontier; nearest-frontier's brain with MAXQ's target rule (``frontier-rule``: the rule,
no learning); MAXQ as shipped; MAXQ over all-zero tables (``maxq-untrained``); flat Q.
Every controller is compared with plain nearest-frontier and with the best hand rule (the
hand rule with the fewest mean steps on these runs), paired by scene × start cluster
(``cluster_stats.paired_clusters``: repeats and cases averaged within a cluster first), and
its runs that took exactly the best rule's steps are counted. A learner's lead over the
best hand rule is credited to learning only when it is significant over the clusters
(``credited``). Pure arithmetic over ``RunRecord``s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from server.lab.cluster_stats import ClusterTest, paired_clusters
from server.lab.evaluation import HAND_RULES, RunRecord
from server.lab.evaluation_stats import strict_json

__all__ = ["ALPHA", "MAX_SCENE_COLUMNS", "Attribution", "AttributionRow", "attribute", "describe"]

ALPHA = 0.05
"""The two-sided level at which a learner's lead over the best hand rule is credited."""
MAX_SCENE_COLUMNS = 4
"""Up to this many scenes, the tables give each scene's mean steps a column."""


@dataclass(frozen=True, slots=True)
class AttributionRow:
    """One controller's runs: totals, mean steps overall and per scene, and the paired
    cluster tests against plain nearest-frontier (``vs_frontier``) and the best hand rule
    (``vs_best_rule``); ``same_as_best_rule`` runs took exactly that rule's steps."""

    controller: str
    hand_rule: bool
    runs: int
    clusters: int
    steps: float
    steps_by_scene: dict[str, float]
    fully_explored: int
    collisions: int
    victims_found: int
    victims_total: int
    false_tags: int
    hc_requests: float
    same_as_best_rule: int
    vs_frontier: ClusterTest | None
    vs_best_rule: ClusterTest | None
    rules_missing: tuple[str, ...] = ()
    """The hand rules (``HAND_RULES``) that were not run beside it: while one is missing, a
    lead over the others is not credited to learning (the rule alone may have it)."""

    @property
    def complete(self) -> bool:
        """Every run explored the scene fully, found every victim and tagged nothing else:
        only then are fewer steps a gain (a robot that exits at once takes none)."""
        return (
            self.fully_explored == self.runs
            and self.victims_found == self.victims_total
            and self.false_tags == 0
        )

    @property
    def credited(self) -> bool:
        """A learner that did the whole task in every run and needs fewer steps than the
        best hand rule, significantly over the clusters (two-sided p < ``ALPHA``): only
        then is a lead credited to learning."""
        test = self.vs_best_rule
        return (
            not self.hand_rule
            and not self.rules_missing
            and self.complete
            and test is not None
            and not math.isnan(test.p)
            and test.mean_difference < 0
            and test.p < ALPHA
        )

    def cells(self, scenes: Sequence[str]) -> list[str]:
        """The row's figures after its name, as the tables show them: runs, mean steps,
        steps on each of ``scenes``, explored, victims, the two tests, runs = best rule."""
        return [
            str(self.runs),
            f"{self.steps:.1f}",
            *(f"{self.steps_by_scene.get(s, math.nan):.1f}" for s in scenes),
            f"{self.fully_explored}/{self.runs}",
            f"{self.victims_found}/{self.victims_total}",
            describe(self.vs_frontier),
            describe(self.vs_best_rule),
            f"{self.same_as_best_rule}/{self.runs}",
        ]


@dataclass(frozen=True, slots=True)
class Attribution:
    """The attribution table: a row per controller, in the order given."""

    rows: tuple[AttributionRow, ...]
    best_rule: str | None
    scenes: tuple[str, ...]

    def row(self, controller: str) -> AttributionRow:
        """The row of ``controller``."""
        for row in self.rows:
            if row.controller == controller:
                return row
        raise KeyError(controller)

    def as_dict(self) -> dict[str, Any]:
        """Plain JSON-able values; NaN becomes ``None``."""
        rows = {}
        for row in self.rows:
            data = asdict(row)
            data["complete"] = row.complete
            data["credited"] = row.credited
            rows[row.controller] = strict_json(data)
        return {"best_rule": self.best_rule, "scenes": list(self.scenes), "controllers": rows}

    def markdown(self) -> str:
        """The table as markdown (for ``docs/benchmarks.md``)."""
        best = self.best_rule or "best hand rule"
        shown = self.scenes if len(self.scenes) <= MAX_SCENE_COLUMNS else ()
        head = [
            "controller",
            "runs",
            "mean steps",
            *shown,
            "fully explored",
            "victims",
            "vs frontier, by cluster",
            f"vs {best}, by cluster",
            f"runs = {best}",
        ]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for r in self.rows:
            cells = [r.controller, *r.cells(shown)]
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines)


def describe(test: ClusterTest | None) -> str:
    """``−42.1 ± 3.2 (p = 0.01, n = 9)``: mean difference ± s.e., two-sided p, clusters."""
    if test is None:
        return "–"
    if test.clusters and test.lower == test.higher == 0:
        return f"0 in every cluster (n = {test.clusters})"
    small = abs(test.mean_difference) < 0.1  # show a difference of 2 steps in 90 clusters
    spec = "+.2f" if small else "+.1f"
    se = "" if math.isnan(test.se) else f" ± {format(test.se, spec[1:])}"
    p = "n/a" if math.isnan(test.p) else f"{test.p:.2g}"
    return f"{format(test.mean_difference, spec)}{se} (p = {p}, n = {test.clusters})"


def _key(r: RunRecord) -> tuple[str, int, str, int, int]:
    return (r.scene, r.start, r.case, r.repeat, r.seed)


def attribute(records: Mapping[str, Sequence[RunRecord]]) -> Attribution:
    """The attribution table of ``records`` (controller → its runs). ``ValueError`` when
    the controllers did not run the same plan (scene, start, case, repeat, seed)."""
    if not records:
        raise ValueError("no controllers to attribute")
    plans = {name: sorted(_key(r) for r in runs) for name, runs in records.items()}
    first_name, first = next(iter(plans.items()))
    for name, plan in plans.items():
        if not plan:
            raise ValueError(f"{name}: no runs")
        if plan != first:
            raise ValueError(
                f"{name} and {first_name} did not run the same plan (scene, start, case, "
                "repeat, seed): attribution compares the same runs only"
            )
    scenes = tuple(dict.fromkeys(r.scene for runs in records.values() for r in runs))
    mean = {name: float(np.mean([r.steps for r in runs])) for name, runs in records.items()}
    rules: list[str] = [name for name in records if name in HAND_RULES]
    missing = tuple(name for name in HAND_RULES if name not in records)
    best = min(rules, key=lambda n: mean[n]) if rules else None
    best_steps = {_key(r): r.steps for r in records[best]} if best else {}
    rows = []
    for name, runs in records.items():
        hand = name in HAND_RULES

        def versus(other: str | None, name: str = name) -> ClusterTest | None:
            if other is None or other not in records or other == name:
                return None
            return paired_clusters(records[name], records[other], names=(name, other))

        rows.append(
            AttributionRow(
                controller=name,
                hand_rule=hand,
                runs=len(runs),
                clusters=len({(r.scene, r.start) for r in runs}),
                steps=mean[name],
                steps_by_scene={
                    s: float(np.mean([r.steps for r in runs if r.scene == s])) for s in scenes
                },
                fully_explored=sum(r.fully_explored for r in runs),
                collisions=sum(r.collision_total for r in runs),
                victims_found=sum(r.victims_found for r in runs),
                victims_total=sum(r.victims_total for r in runs),
                false_tags=sum(r.false_tags for r in runs),
                hc_requests=float(np.mean([r.hc_requests for r in runs])),
                same_as_best_rule=sum(1 for r in runs if best_steps.get(_key(r)) == r.steps),
                vs_frontier=versus("frontier"),
                vs_best_rule=versus(best),
                rules_missing=missing,
            )
        )
    return Attribution(tuple(rows), best, scenes)
