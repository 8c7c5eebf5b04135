"""The paper's figures from the evaluation's run records (Sec. VI-B): per scene and weighting
case the mean and σ of each measure; per scene (and pooled over the scenes) a comparison of
the exploration steps across the cases, blocked by start, and paired one-tailed t-tests of
the travel-weight case against each other case (alternative "less": the travel weight needs
fewer steps), both via scipy.

The tests are on the right unit (issue 16): repeats of one scene × start differ by a few
steps, so the runs of a scene × start × case are averaged first and the tests count
clusters (``cluster_stats``): a repeated-measures ANOVA and Friedman's test with the start
(the scene × start, pooled) as the block, and t-tests paired by start. Every test carries
the number of clusters its p rests on.

σ is the sample standard deviation (ddof = 1), the spread of runs the paper reports.
Degenerate inputs never raise: a statistic that is undefined (one run, one case, one pair,
no variance) is NaN and its ``note`` says why; in ``as_dict`` a NaN becomes ``None`` so the
JSON stays strict.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from scipy import stats

from server.lab.cluster_stats import BlockedTest, blocked_cases
from server.lab.evaluation import RunRecord

__all__ = [
    "REFERENCE_CASE",
    "CaseSummary",
    "PairedTest",
    "SceneSummary",
    "Spread",
    "Summary",
    "anova_steps",
    "paired_tests",
    "spread",
    "strict_json",
    "summarize",
    "summarize_case",
]

REFERENCE_CASE = "travel"
"""The case the paper found best (high w_q) and tests against the others."""

NAN = float("nan")


@dataclass(frozen=True, slots=True)
class Spread:
    """Mean and sample standard deviation σ of a measure over ``n`` runs."""

    n: int
    mean: float
    sd: float
    note: str = ""


def spread(values: Sequence[float]) -> Spread:
    """Mean and σ (ddof = 1); NaN with a note when there are too few values."""
    data = np.asarray(values, dtype=float)
    if data.size == 0:
        return Spread(0, NAN, NAN, "no runs")
    mean = float(data.mean())
    if data.size == 1:
        return Spread(1, mean, NAN, "one run: σ needs at least two")
    return Spread(int(data.size), mean, float(data.std(ddof=1)))


@dataclass(frozen=True, slots=True)
class CaseSummary:
    """The measures of the runs of one scene and case (``case`` is ``"all"`` for every case
    of the scene together). ``fully_explored`` counts the runs that explored the scene
    fully; ``collisions_by_kind`` sums the collisions of all runs by kind."""

    scene: str
    case: str
    runs: int
    steps: Spread
    coverage: Spread
    collisions: Spread
    victims_found: Spread
    victims_total: int
    missed_victims: Spread
    false_tags: Spread
    hc_requests: Spread
    operator_moves: Spread
    fully_explored: int
    collisions_by_kind: dict[str, int]

    @property
    def fully_explored_share(self) -> float:
        """The share of runs that explored the scene fully (0–1)."""
        return self.fully_explored / self.runs if self.runs else NAN


@dataclass(frozen=True, slots=True)
class PairedTest:
    """Paired one-tailed t-test of the steps of ``case`` against ``other`` on one scene (or
    ``"all"``), on cluster means: each scene × start's runs of a case are averaged over its
    repeats first, so ``n_pairs`` counts clusters (``clusters``), not runs.
    ``mean_difference`` is the mean of (case − other) over the clusters, and
    ``alternative = "less"`` tests whether ``case`` needs fewer steps."""

    scene: str
    case: str
    other: str
    n_pairs: int
    mean_difference: float
    t: float
    p: float
    df: int
    note: str = ""
    alternative: str = "less"

    @property
    def clusters(self) -> int:
        """The scene × start clusters the test rests on (its pairs)."""
        return self.n_pairs


@dataclass(frozen=True, slots=True)
class SceneSummary:
    """Everything about one scene: all its runs, each case, the comparison of the cases
    blocked by start (``anova``: repeated-measures ANOVA and Friedman) and the travel case's
    t-tests, all on cluster means."""

    scene: str
    overall: CaseSummary
    cases: tuple[CaseSummary, ...]
    anova: BlockedTest
    tests: tuple[PairedTest, ...]
    notes: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True)
class Summary:
    """The evaluation of one controller, scene by scene; ``pooled``: the cases compared
    over every scene × start cluster of every scene (when there are several scenes)."""

    controller: str
    scenes: tuple[SceneSummary, ...] = field(default_factory=tuple)
    pooled: BlockedTest | None = None
    pooled_tests: tuple[PairedTest, ...] = ()

    def scene(self, name: str) -> SceneSummary:
        """The summary of the scene called ``name``."""
        for summary in self.scenes:
            if summary.scene == name:
                return summary
        raise KeyError(name)

    def as_dict(self) -> dict[str, Any]:
        """Plain JSON-able values: scenes by name, cases by name, tests by the other case;
        NaN becomes ``None``."""
        scenes: dict[str, Any] = {}
        for s in self.scenes:
            scenes[s.scene] = {
                "all": _case_dict(s.overall),
                "cases": {c.case: _case_dict(c) for c in s.cases},
                "anova": strict_json(asdict(s.anova)),
                "travel_tests": {t.other: strict_json(asdict(t)) for t in s.tests},
                "notes": list(s.notes),
            }
        pooled = None
        if self.pooled is not None:
            pooled = {
                "anova": strict_json(asdict(self.pooled)),
                "travel_tests": {t.other: strict_json(asdict(t)) for t in self.pooled_tests},
            }
        return {"controller": self.controller, "scenes": scenes, "pooled": pooled}


def _case_dict(case: CaseSummary) -> dict[str, Any]:
    data = asdict(case)
    data["fully_explored_share"] = case.fully_explored_share
    return strict_json(data)


def strict_json(value: Any) -> Any:
    """``value`` with every infinite or NaN float as ``None`` (strict JSON), in dicts, lists
    and tuples too."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: strict_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [strict_json(v) for v in value]
    return value


def summarize_case(records: Sequence[RunRecord], *, scene: str, case: str) -> CaseSummary:
    """The measures of ``records`` (the runs of one scene and case, or of all its cases)."""

    def measure(get: Callable[[RunRecord], float]) -> Spread:
        return spread([get(r) for r in records])

    by_kind: dict[str, int] = {}
    for record in records:
        for kind, count in record.collisions.items():
            by_kind[kind] = by_kind.get(kind, 0) + count
    return CaseSummary(
        scene=scene,
        case=case,
        runs=len(records),
        steps=measure(lambda r: r.steps),
        coverage=measure(lambda r: r.coverage),
        collisions=measure(lambda r: r.collision_total),
        victims_found=measure(lambda r: r.victims_found),
        victims_total=max((r.victims_total for r in records), default=0),
        missed_victims=measure(lambda r: r.missed_victims),
        false_tags=measure(lambda r: r.false_tags),
        hc_requests=measure(lambda r: r.hc_requests),
        operator_moves=measure(lambda r: r.operator_moves),
        fully_explored=sum(1 for r in records if r.fully_explored),
        collisions_by_kind=dict(sorted(by_kind.items())),
    )


def _ordered(values: Sequence[str]) -> list[str]:
    return list(dict.fromkeys(values))


def _scipy(call: Callable[[], Any]) -> tuple[Any, str]:
    """Run a scipy test; a warning it raises (near-constant data) becomes a note."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = call()
    return result, "; ".join(f"scipy: {w.message}" for w in caught)


def anova_steps(records: Sequence[RunRecord], *, scene: str) -> BlockedTest:
    """The steps of ``scene``'s runs across its cases, blocked by start, on cell means
    (``cluster_stats.blocked_cases``: repeated-measures ANOVA and Friedman)."""
    return blocked_cases([r for r in records if r.scene == scene], scene=scene)


def paired_tests(
    records: Sequence[RunRecord], *, scene: str, reference: str = REFERENCE_CASE
) -> tuple[PairedTest, ...]:
    """Paired one-tailed t-tests (``ttest_rel``, alternative "less") of ``reference``'s
    steps against every other case of ``scene`` (``"all"``: every scene), on cluster
    means: the repeats of each scene × start × case are averaged, pairs are clusters."""
    runs = [r for r in records if scene == "all" or r.scene == scene]
    cases = _ordered([r.case for r in runs])
    if reference not in cases:
        return ()
    cells: dict[tuple[str, tuple[str, int]], list[float]] = {}
    for r in runs:
        cells.setdefault((r.case, (r.scene, r.start)), []).append(float(r.steps))
    means = {key: float(np.mean(v)) for key, v in cells.items()}
    ref_keys = [c for case, c in means if case == reference]
    tests: list[PairedTest] = []
    for other in cases:
        if other == reference:
            continue
        keys = [key for key in ref_keys if (other, key) in means]
        a = np.array([means[(reference, key)] for key in keys])
        b = np.array([means[(other, key)] for key in keys])
        tests.append(_paired_test(scene, reference, other, a, b))
    return tuple(tests)


def _paired_test(
    scene: str, reference: str, other: str, a: np.ndarray, b: np.ndarray
) -> PairedTest:
    n = int(a.size)
    diff = a - b
    mean = float(diff.mean()) if n else NAN

    def undefined(note: str) -> PairedTest:
        return PairedTest(scene, reference, other, n, mean, NAN, NAN, max(n - 1, 0), note)

    if n < 2:
        return undefined(f"a paired t-test needs at least two clusters (starts), got {n}")
    if np.all(diff == diff[0]):
        if diff[0] == 0:
            return undefined(f"{reference} and {other} took the same steps in every cluster")
        return undefined(f"every cluster differs by the same {diff[0]:g} steps: t is undefined")
    result, note = _scipy(lambda: stats.ttest_rel(a, b, alternative="less"))
    return PairedTest(
        scene,
        reference,
        other,
        n,
        mean,
        float(result.statistic),
        float(result.pvalue),
        n - 1,
        note,
    )


def summarize(records: Sequence[RunRecord]) -> Summary:
    """The figures of one controller's records, scenes and cases in the records' order.
    ``ValueError`` if the records are of several controllers, or none."""
    controllers = _ordered([r.controller for r in records])
    if len(controllers) != 1:
        raise ValueError(
            f"summarize the runs of one controller at a time, got {controllers or 'no runs'}"
        )
    scenes: list[SceneSummary] = []
    for name in _ordered([r.scene for r in records]):
        runs = [r for r in records if r.scene == name]
        cases = _ordered([r.case for r in runs])
        notes: list[str] = []
        if REFERENCE_CASE not in cases:
            notes.append(f"no {REFERENCE_CASE!r} case: no paired t-tests")
        elif len(cases) == 1:
            notes.append(f"only the {REFERENCE_CASE!r} case: nothing to test it against")
        scenes.append(
            SceneSummary(
                scene=name,
                overall=summarize_case(runs, scene=name, case="all"),
                cases=tuple(
                    summarize_case([r for r in runs if r.case == c], scene=name, case=c)
                    for c in cases
                ),
                anova=anova_steps(runs, scene=name),
                tests=paired_tests(runs, scene=name),
                notes=tuple(notes),
            )
        )
    if len(scenes) < 2:
        return Summary(controllers[0], tuple(scenes))
    return Summary(
        controllers[0],
        tuple(scenes),
        pooled=blocked_cases(records, scene="all"),
        pooled_tests=paired_tests(records, scene="all"),
    )
