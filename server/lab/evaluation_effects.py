"""Each weight's effect on its criterion (issue 16, point 6), by cluster.

Every weighting case but ``equal`` is compared with the equal-weights case on the same
scene × start clusters (``cluster_stats.paired_clusters``: each cluster's runs averaged,
then a two-sided paired t-test across clusters), for each criterion of
``evaluation_criteria.CRITERIA`` and the steps. ``NAMED`` says which criterion each case's
weight names and in which direction it should move.

    python -m server.lab.evaluation_effects RUNS.json [--controller maxq]

reads the JSON that ``hri-console evaluate --json`` wrote and prints the table in markdown.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path

from server.lab.cluster_stats import ClusterTest, cluster_means, paired_clusters
from server.lab.evaluation import RunRecord
from server.lab.evaluation_criteria import CRITERIA

__all__ = [
    "NAMED",
    "Effect",
    "effects_markdown",
    "effects_table",
    "records_from_json",
    "weight_effects",
]

NAMED: dict[str, tuple[str, ...]] = {
    "terrain": ("climb_moves",),
    "neighbours": ("frontier_mean", "target_jump"),
    "travel": ("turns", "target_steps"),
}
"""The criteria each case's high weight names; each should go down."""

MEASURES: tuple[str, ...] = ("steps", *CRITERIA)


@dataclass(frozen=True, slots=True)
class Effect:
    """One case against the baseline on one measure: the means over the clusters both have
    and the paired test (``test.mean_difference`` = case − baseline)."""

    case: str
    measure: str
    baseline_mean: float
    case_mean: float
    test: ClusterTest

    @property
    def named(self) -> bool:
        """Whether the case's weight names this measure."""
        return self.measure in NAMED.get(self.case, ())


def weight_effects(
    records: Sequence[RunRecord], *, baseline: str = "equal", measures: Sequence[str] = MEASURES
) -> list[Effect]:
    """Every case but ``baseline`` against it, on every measure (``ValueError`` when the
    records hold no run of ``baseline``)."""
    base = [r for r in records if r.case == baseline]
    if not base:
        raise ValueError(f"no run of the {baseline!r} case to compare the other cases with")
    effects = []
    for case in dict.fromkeys(r.case for r in records):
        if case == baseline:
            continue
        runs = [r for r in records if r.case == case]
        for measure in measures:

            def get(record: RunRecord, name: str = measure) -> float:
                return float(getattr(record, name))

            test = paired_clusters(runs, base, names=(case, baseline), measure=get)
            a, b = cluster_means(runs, measure=get), cluster_means(base, measure=get)
            keys = [k for k in a if k in b]
            effects.append(
                Effect(
                    case,
                    measure,
                    sum(b[k] for k in keys) / max(len(keys), 1),
                    sum(a[k] for k in keys) / max(len(keys), 1),
                    test,
                )
            )
    return effects


def _p(p: float) -> str:
    if math.isnan(p):
        return "–"
    return f"{p:.2g}" if p >= 1e-3 else f"{p:.1e}"


def effects_table(effects: Sequence[Effect], *, baseline: str = "equal") -> str:
    """The effects as a markdown table; the measures a case's weight names in bold."""
    lines = [
        f"| case | measure | {baseline} | case | case − {baseline} (± s.e.) | p | clusters "
        "| lower / higher / same |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for e in effects:
        t = e.test
        name = f"**{e.measure}**" if e.named else e.measure
        se = "" if math.isnan(t.se) else f" ± {t.se:.2f}"
        lines.append(
            f"| {e.case} | {name} | {e.baseline_mean:.2f} | {e.case_mean:.2f} | "
            f"{t.mean_difference:+.2f}{se} | {_p(t.p)} | {t.clusters} | "
            f"{t.lower} / {t.higher} / {t.equal} |"
        )
    return "\n".join(lines)


def effects_markdown(records: Sequence[RunRecord]) -> str | None:
    """The table for ``evaluate``'s output: the steps and the criteria each case's weight
    names, against equal weights; ``None`` without an equal case and another one."""
    cases = set(r.case for r in records)
    if "equal" not in cases or len(cases) < 2:
        return None
    effects = [
        e for e in weight_effects(records) if e.named or e.measure == "steps" or e.case not in NAMED
    ]
    return effects_table(effects)


def records_from_json(path: Path, *, controller: str | None = None) -> list[RunRecord]:
    """The runs of an ``evaluate --json`` file as records (one controller's, if given)."""
    runs = json.loads(path.read_text())["runs"]
    names = {f.name for f in fields(RunRecord)}
    records = [RunRecord(**{k: v for k, v in run.items() if k in names}) for run in runs]
    if controller is not None:
        records = [r for r in records if r.controller == controller]
    return records


def main(argv: Sequence[str] | None = None) -> None:
    """Print the effects table of an ``evaluate --json`` file."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, help="the JSON of `hri-console evaluate --json`")
    parser.add_argument("--controller", default=None, help="only this controller's runs")
    args = parser.parse_args(argv)
    records = records_from_json(args.runs, controller=args.controller)
    if not records:
        parser.error(f"{args.runs}: no runs (of controller {args.controller!r})")
    print(effects_table(weight_effects(records)))


if __name__ == "__main__":
    main()
