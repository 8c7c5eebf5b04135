"""Statistics on the right unit (issue 16, point 7): the scene × start cluster, not the run.

Repeats of one scene × start meet nearly the same world (the scene and start are fixed,
only slips and sensor noise differ), so they differ by a few steps and are not independent
samples: 216 runs on A, B, C are 9 clusters. Every test here first averages the runs of a
cluster (and, for a comparison of weighting cases, of a cluster × case cell), then tests
across clusters:

- ``paired_clusters``: two sets of runs (two controllers on the same plan, or two cases)
  paired by cluster — a paired t-test (``scipy.stats.ttest_rel``) on the cluster means;
- ``blocked_cases``: the weighting cases compared with the cluster as the block — a
  repeated-measures ANOVA (F on (k − 1, (k − 1)(n − 1)) df; with two cases F = t² of the
  paired t-test) and Friedman's rank test (``scipy.stats.friedmanchisquare``, k ≥ 3).

Every result carries ``clusters``, the n its p rests on, and is NaN with a note where the
test is undefined (too few clusters, no variance). Pure arithmetic over ``RunRecord``s.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy import stats

from server.lab.evaluation import RunRecord

__all__ = [
    "BlockedTest",
    "Cluster",
    "ClusterTest",
    "blocked_cases",
    "cluster_means",
    "paired_clusters",
]

NAN = float("nan")
Cluster = tuple[str, int]
"""A scene's name and a start index."""
Alternative = Literal["two-sided", "less", "greater"]


def _scipy(call: Callable[[], Any]) -> tuple[Any, str]:
    """Run a scipy test; a warning it raises (near-constant data, few samples) is a note."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = call()
    return result, "; ".join(f"scipy: {w.message}" for w in caught)


def cluster_means(
    records: Sequence[RunRecord], *, measure: Callable[[RunRecord], float] | None = None
) -> dict[Cluster, float]:
    """The mean of ``measure`` (the steps by default) over each scene × start's runs, every
    case and repeat of it together; clusters in the records' order."""
    get = measure or (lambda r: float(r.steps))
    groups: dict[Cluster, list[float]] = {}
    for record in records:
        groups.setdefault((record.scene, record.start), []).append(get(record))
    return {key: float(np.mean(values)) for key, values in groups.items()}


@dataclass(frozen=True, slots=True)
class ClusterTest:
    """A paired t-test of ``a`` against ``b`` on cluster means: ``mean_difference`` is the
    mean over the ``clusters`` of (a − b), ``sd`` their σ, ``lower``/``higher``/``equal``
    count the clusters where a needs fewer, more and the same steps; ``runs`` the runs
    behind each side."""

    a: str
    b: str
    clusters: int
    runs: int
    mean_difference: float
    sd: float
    t: float
    p: float
    df: int
    lower: int
    higher: int
    equal: int
    alternative: str = "two-sided"
    note: str = ""

    @property
    def se(self) -> float:
        """The standard error of the mean difference."""
        return self.sd / math.sqrt(self.clusters) if self.clusters > 1 else NAN


def paired_clusters(
    a: Sequence[RunRecord],
    b: Sequence[RunRecord],
    *,
    names: tuple[str, str] = ("a", "b"),
    alternative: Alternative = "two-sided",
    measure: Callable[[RunRecord], float] | None = None,
) -> ClusterTest:
    """``a`` against ``b`` (e.g. two controllers' runs of the same plan), paired by scene ×
    start: each cluster's mean over its runs, then ``ttest_rel`` across the clusters both
    sides have."""
    ma, mb = cluster_means(a, measure=measure), cluster_means(b, measure=measure)
    keys = [key for key in ma if key in mb]
    x = np.array([ma[k] for k in keys], dtype=float)
    y = np.array([mb[k] for k in keys], dtype=float)
    diff = x - y
    n = len(keys)
    mean = float(diff.mean()) if n else NAN
    sd = float(diff.std(ddof=1)) if n > 1 else NAN
    counts = (int((diff < 0).sum()), int((diff > 0).sum()), int((diff == 0).sum()))
    runs = min(len(a), len(b))

    def result(t: float, p: float, note: str) -> ClusterTest:
        return ClusterTest(
            names[0], names[1], n, runs, mean, sd, t, p, max(n - 1, 0), *counts, alternative, note
        )

    if n < 2:
        return result(NAN, NAN, f"a paired test needs at least two clusters, got {n}")
    if np.all(diff == diff[0]):
        if diff[0] == 0:
            return result(NAN, NAN, "the same mean steps in every cluster: nothing to test")
        return result(NAN, NAN, f"every cluster differs by the same {diff[0]:g}: t undefined")
    test, note = _scipy(lambda: stats.ttest_rel(x, y, alternative=alternative))
    return result(float(test.statistic), float(test.pvalue), note)


@dataclass(frozen=True, slots=True)
class BlockedTest:
    """The weighting cases compared with the cluster (scene × start) as the block, on the
    cell means (repeats averaged): a repeated-measures ANOVA (``f``, ``p`` on ``df_between``
    and ``df_within`` = (k − 1)(n − 1)) and Friedman's test (``chi2``, ``friedman_p``;
    k ≥ 3 cases). ``clusters`` is n, the blocks with every case; ``dropped`` those without."""

    scene: str
    cases: tuple[str, ...]
    clusters: int
    f: float
    p: float
    df_between: int
    df_within: int
    chi2: float
    friedman_p: float
    dropped: int = 0
    note: str = ""
    measure: str = "steps"


def _cells(
    records: Sequence[RunRecord], cases: Sequence[str]
) -> tuple[np.ndarray, list[Cluster], int]:
    """The cluster × case matrix of mean steps (complete clusters only) and how many
    clusters lacked a case."""
    groups: dict[tuple[Cluster, str], list[float]] = {}
    for r in records:
        groups.setdefault(((r.scene, r.start), r.case), []).append(float(r.steps))
    clusters = list(dict.fromkeys(key for key, _ in groups))
    complete = [c for c in clusters if all((c, case) in groups for case in cases)]
    matrix = np.array(
        [[np.mean(groups[(c, case)]) for case in cases] for c in complete], dtype=float
    ).reshape(len(complete), len(cases))
    return matrix, complete, len(clusters) - len(complete)


def blocked_cases(records: Sequence[RunRecord], *, scene: str = "all") -> BlockedTest:
    """The steps of ``records`` across their cases, blocked by scene × start (``scene``
    only names the set: one scene's runs, or ``"all"``)."""
    cases = tuple(dict.fromkeys(r.case for r in records))
    y, _, dropped = _cells(records, cases)
    n, k = y.shape
    df1, df2 = max(k - 1, 0), max((k - 1) * (n - 1), 0)

    def undefined(note: str) -> BlockedTest:
        return BlockedTest(scene, cases, n, NAN, NAN, df1, df2, NAN, NAN, dropped, note)

    if k < 2:
        return undefined(f"a comparison of cases needs at least two, got {k}")
    if n < 2:
        return undefined(f"a blocked test needs at least two clusters (scene × start), got {n}")
    grand = y.mean()
    ss_cases = n * float(((y.mean(axis=0) - grand) ** 2).sum())
    ss_blocks = k * float(((y.mean(axis=1) - grand) ** 2).sum())
    ss_error = max(float(((y - grand) ** 2).sum()) - ss_cases - ss_blocks, 0.0)
    notes: list[str] = []
    if ss_error <= 1e-12 * max(1.0, float((y**2).sum())):
        f = p = NAN
        notes.append(
            "the same case differences in every cluster: the ANOVA's F is undefined"
            if ss_cases > 0
            else "every case took the same mean steps in every cluster: nothing to compare"
        )
    else:
        f = (ss_cases / df1) / (ss_error / df2)
        p = float(stats.f.sf(f, df1, df2))
    chi2 = friedman_p = NAN
    if k < 3:
        notes.append("Friedman's test needs at least three cases")
    elif np.all(y == y[:, :1]):
        notes.append("every case tied in every cluster: Friedman's test is undefined")
    else:
        result, note = _scipy(lambda: stats.friedmanchisquare(*y.T))
        chi2, friedman_p = float(result.statistic), float(result.pvalue)
        if note:
            notes.append(note)
    if dropped:
        notes.append(f"{dropped} cluster(s) without every case left out")
    return BlockedTest(scene, cases, n, f, p, df1, df2, chi2, friedman_p, dropped, "; ".join(notes))
