"""The victim-call slot's comparison (issue 16, point 2): the learned call against the hand
rules on the same runs, on the objective (``slot_training.OBJECTIVE``), paired by scene ×
start cluster (``cluster_stats.paired_clusters``; repeats averaged in a cluster first).

Every slot ran the same plan (``evaluation.plan_runs``: same scenes, starts, case, repeat,
seeds), so the differences are the slot's. ``best_rule`` is named by the caller: the hand
rule that did best on the *training* scenes, not on these. Pure arithmetic over records.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from server.lab.cluster_stats import ClusterTest, paired_clusters
from server.lab.evaluation import RunRecord
from server.lab.slot_training import objective

__all__ = ["SlotRow", "compare_slots", "markdown"]


@dataclass(frozen=True, slots=True)
class SlotRow:
    """One slot's runs: totals and means, and its objective against the best rule's."""

    slot: str
    runs: int
    clusters: int
    objective: float
    victims_found: int
    victims_total: int
    false_tags: int
    robot_false_tags: int
    operator_s: float
    hc_requests: float
    steps: float
    vs_best: ClusterTest | None
    vs_paper: ClusterTest | None


def _key(r: RunRecord) -> tuple[str, int, str, int, int]:
    return (r.scene, r.start, r.case, r.repeat, r.seed)


def compare_slots(
    records: Mapping[str, Sequence[RunRecord]], *, best_rule: str, paper: str = "paper"
) -> list[SlotRow]:
    """A row per slot (in ``records``' order). ``ValueError`` when the slots did not run
    the same plan or ``best_rule`` has no runs."""
    if best_rule not in records:
        raise ValueError(f"best rule {best_rule!r} has no runs")
    plans = {name: sorted(_key(r) for r in runs) for name, runs in records.items()}
    first = plans[best_rule]
    for name, plan in plans.items():
        if plan != first:
            raise ValueError(f"{name} and {best_rule} did not run the same plan")
    rows = []
    for name, runs in records.items():

        def versus(
            other: str, name: str = name, runs: Sequence[RunRecord] = runs
        ) -> ClusterTest | None:
            if other == name or other not in records:
                return None
            return paired_clusters(runs, records[other], names=(name, other), measure=objective)

        rows.append(
            SlotRow(
                slot=name,
                runs=len(runs),
                clusters=len({(r.scene, r.start) for r in runs}),
                objective=float(np.mean([objective(r) for r in runs])),
                victims_found=sum(r.victims_found for r in runs),
                victims_total=sum(r.victims_total for r in runs),
                false_tags=sum(r.false_tags for r in runs),
                robot_false_tags=sum(r.robot_false_tags for r in runs),
                operator_s=float(np.mean([r.operator_s for r in runs])),
                hc_requests=float(np.mean([r.hc_requests for r in runs])),
                steps=float(np.mean([r.steps for r in runs])),
                vs_best=versus(best_rule),
                vs_paper=versus(paper),
            )
        )
    return rows


def _describe(test: ClusterTest | None) -> str:
    if test is None:
        return "–"
    se = "" if math.isnan(test.se) else f" ± {test.se:.3f}"
    p = "n/a" if math.isnan(test.p) else f"{test.p:.2g}"
    return (
        f"{test.mean_difference:+.3f}{se} (p = {p}, n = {test.clusters}; "
        f"better in {test.higher}, worse in {test.lower})"
    )


def markdown(rows: Sequence[SlotRow], *, best_rule: str) -> str:
    """The comparison as a markdown table (for ``docs/benchmarks.md``)."""
    head = [
        "slot",
        "runs",
        "objective per run",
        "victims found",
        "false tags (robot's)",
        "operator s per run",
        "prompts per run",
        "steps per run",
        f"objective vs {best_rule}, by cluster",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [
            r.slot + (" (best hand rule on training)" if r.slot == best_rule else ""),
            str(r.runs),
            f"{r.objective:.3f}",
            f"{r.victims_found}/{r.victims_total}",
            f"{r.false_tags} ({r.robot_false_tags})",
            f"{r.operator_s:.1f}",
            f"{r.hc_requests:.2f}",
            f"{r.steps:.1f}",
            _describe(r.vs_best),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def as_dict(rows: Sequence[SlotRow]) -> list[dict[str, Any]]:
    """JSON-able rows (NaN as ``None``)."""
    from dataclasses import asdict

    from server.lab.evaluation_stats import strict_json

    return [strict_json(asdict(r)) for r in rows]
