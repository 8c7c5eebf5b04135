"""Statistics on the right unit (issue 16, point 7), on hand-made runs: repeats of one scene ×
start are averaged before any test, so p rests on the clusters, not on the runs; each test is
checked against scipy on the cluster means and shown to differ from the same test on runs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from server.lab.cluster_stats import blocked_cases, cluster_means, paired_clusters
from server.lab.evaluation import RunRecord
from server.lab.evaluation_stats import paired_tests, summarize
from tests.server.lab.records import record

# Three clusters (scene × start); in each, six repeats that differ by a step or two, as
# repeats do (the issue saw 485, 486, 484, 487). Controller b needs 5, 1 and 9 steps more.
CLUSTERS = {("A", 0): 700, ("A", 1): 640, ("B", 0): 810}
EXTRA = {("A", 0): 5, ("A", 1): 1, ("B", 0): 9}
JITTER = (0, 1, -1, 2, 0, 1)


def runs(controller: str) -> list[RunRecord]:
    out = []
    for (scene, start), base in CLUSTERS.items():
        extra = EXTRA[(scene, start)] if controller == "b" else 0
        for repeat, jitter in enumerate(JITTER):
            out.append(
                record(
                    base + extra + jitter,
                    scene=scene,
                    start=start,
                    repeat=repeat,
                    controller=controller,
                )
            )
    return out


def test_the_paired_test_is_scipys_on_cluster_means_not_on_runs():
    a, b = runs("a"), runs("b")
    test = paired_clusters(a, b, names=("a", "b"))
    means_a, means_b = cluster_means(a), cluster_means(b)
    keys = list(CLUSTERS)
    expected = stats.ttest_rel([means_a[k] for k in keys], [means_b[k] for k in keys])
    assert (test.clusters, test.df, test.runs) == (3, 2, 18)
    assert test.t == pytest.approx(expected.statistic)
    assert test.p == pytest.approx(expected.pvalue)
    assert test.mean_difference == pytest.approx(-5.0)
    assert (test.lower, test.higher, test.equal) == (3, 0, 0)
    assert test.se == pytest.approx(4 / math.sqrt(3))  # differences 5, 1, 9: σ = 4
    # Counting the 18 runs as independent pairs would claim far more than three clusters
    # can carry: this is the pseudo-replication the test must not commit.
    naive = stats.ttest_rel([r.steps for r in a], [r.steps for r in b])
    assert naive.pvalue < 0.001 < 0.05 < test.p


def test_the_travel_tests_pair_clusters_and_average_the_repeats():
    records = []
    for (scene, start), base in CLUSTERS.items():
        for repeat, jitter in enumerate(JITTER):
            records.append(record(base + jitter, scene=scene, start=start, repeat=repeat))
            travel = base - EXTRA[(scene, start)] + jitter
            records.append(record(travel, scene=scene, start=start, case="travel", repeat=repeat))
    (test,) = paired_tests(records, scene="all")
    assert (test.other, test.clusters, test.df) == ("equal", 3, 2)
    expected = stats.ttest_rel([-5, -1, -9], [0, 0, 0], alternative="less")
    assert test.p == pytest.approx(expected.pvalue)
    (one,) = paired_tests(records, scene="A")
    assert one.clusters == 2  # scene A has two starts


def cells(matrix: list[list[float]], cases: tuple[str, ...]) -> list[RunRecord]:
    """Runs of one scene: a row per start, a column per case, two repeats of each cell that
    differ by ±1 around the cell's value (so the cell mean is the value)."""
    out = []
    for start, row in enumerate(matrix):
        for case, value in zip(cases, row, strict=True):
            for repeat, jitter in enumerate((-1, 1)):
                out.append(record(value + jitter, start=start, case=case, repeat=repeat))
    return out


def test_the_repeated_measures_anova_of_two_cases_is_the_paired_t_test_squared():
    matrix = [[700, 690], [650, 652], [801, 780], [720, 716]]
    test = blocked_cases(cells(matrix, ("equal", "travel")), scene="S")
    y = np.array(matrix, dtype=float)
    paired = stats.ttest_rel(y[:, 0], y[:, 1])
    assert (test.clusters, test.df_between, test.df_within) == (4, 1, 3)
    assert test.f == pytest.approx(paired.statistic**2)
    assert test.p == pytest.approx(paired.pvalue)
    assert math.isnan(test.chi2) and "three cases" in test.note


def test_the_blocked_anova_matches_a_hand_computation_and_friedman_scipy():
    # 3 starts × 3 cases. Grand mean 10; case means 9, 10, 11 → SS_cases = 3·2 = 6 on 2 df;
    # start means 8, 10, 12 → SS_blocks = 3·8 = 24; total SS = 34, so SS_error = 4 on 4 df:
    # F = 3/1 = 3, and for F(2, 4) P(F > f) = (1 + 2f/4)^(−2) = 2.5^(−2) = 0.16.
    matrix = [[7, 9, 8], [9, 10, 11], [11, 11, 14]]
    test = blocked_cases(cells(matrix, ("equal", "terrain", "travel")), scene="S")
    assert (test.clusters, test.df_between, test.df_within) == (3, 2, 4)
    assert test.f == pytest.approx(3.0)
    assert test.p == pytest.approx(0.16)
    expected = stats.friedmanchisquare(*np.array(matrix, dtype=float).T)
    assert test.chi2 == pytest.approx(expected.statistic)
    assert test.friedman_p == pytest.approx(expected.pvalue)
    # The one-way ANOVA over the 18 runs, blind to the start, is not what is reported.
    groups: dict[str, list[int]] = {c: [] for c in ("equal", "terrain", "travel")}
    for r in cells(matrix, ("equal", "terrain", "travel")):
        groups[r.case].append(r.steps)
    assert stats.f_oneway(*groups.values()).pvalue != pytest.approx(test.p, rel=0.1)


def test_blocked_tests_say_why_when_undefined_and_drop_incomplete_clusters():
    one = blocked_cases(cells([[5, 6, 7]], ("equal", "terrain", "travel")), scene="S")
    assert one.clusters == 1 and math.isnan(one.p) and "two clusters" in one.note
    same = blocked_cases(cells([[5, 6], [8, 9]], ("equal", "travel")), scene="S")
    assert math.isnan(same.f) and "same case differences" in same.note
    records = cells([[7, 9, 8], [9, 10, 11], [11, 11, 14]], ("equal", "terrain", "travel"))
    records = [r for r in records if not (r.start == 2 and r.case == "travel")]
    partial = blocked_cases(records, scene="S")
    assert (partial.clusters, partial.dropped) == (2, 1)
    assert "1 cluster(s)" in partial.note


def test_a_summary_blocks_by_start_per_scene_and_by_scene_and_start_pooled():
    records = cells([[7, 9, 8], [9, 10, 11], [11, 11, 14]], ("equal", "terrain", "travel"))
    other = [
        record(r.steps + 3, scene="T", start=r.start, case=r.case, repeat=r.repeat) for r in records
    ]
    summary = summarize(records + other)
    assert summary.scene("S").anova.clusters == 3
    assert summary.pooled is not None and summary.pooled.clusters == 6
    assert {t.other: t.clusters for t in summary.pooled_tests} == {"equal": 6, "terrain": 6}
    assert summary.as_dict()["pooled"]["anova"]["clusters"] == 6


def test_a_paired_test_needs_two_clusters():
    a = [record(10, repeat=i) for i in range(5)]
    b = [record(12, repeat=i, controller="b") for i in range(5)]
    test = paired_clusters(a, b)
    assert test.clusters == 1 and math.isnan(test.p) and "two clusters" in test.note
