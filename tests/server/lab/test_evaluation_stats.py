"""The paper's statistics of an evaluation (Sec. VI-B), on hand-made run records: the
sample mean and σ, the comparison of the cases blocked by start and the paired one-tailed
t-tests of the travel case by start, each against a hand computation and scipy, and NaN with
a note where a statistic is undefined (tests/server/lab/test_cluster_stats.py has the
cluster-level tests themselves). (tests/server/lab/test_evaluation.py has the protocol that
produces the records and ``hri-console evaluate``.)"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import stats

from server.lab.evaluation import RunRecord
from server.lab.evaluation_stats import anova_steps, paired_tests, spread, summarize
from tests.server.lab.records import record


def groups_of(steps: dict[str, list[float]]) -> list[RunRecord]:
    """Records of one scene: case → steps by start (one repeat each)."""
    return [record(s, case=c, start=i) for c, values in steps.items() for i, s in enumerate(values)]


def test_mean_and_sigma_are_the_sample_ones():
    s = spread([2, 4, 4, 4, 5, 5, 7, 9])
    assert (s.n, s.mean) == (8, 5.0)
    assert s.sd == pytest.approx(math.sqrt(32 / 7))  # Σ(x − 5)² = 32, ddof 1
    one = spread([7])
    assert one.mean == 7 and math.isnan(one.sd) and "one run" in one.note


def test_the_cases_are_compared_blocked_by_start():
    # Start 0 is slow, start 2 fast; within each start travel is 4 steps faster than equal
    # and terrain in between, ±1. A one-way ANOVA blind to the start sees mostly the starts.
    steps = {"equal": [812, 790, 845], "terrain": [810, 787, 842], "travel": [807, 787, 840]}
    result = anova_steps(groups_of(steps), scene="S")
    y = np.array(list(steps.values()), dtype=float).T  # start × case
    friedman = stats.friedmanchisquare(*y.T)
    assert (result.clusters, result.df_between, result.df_within) == (3, 2, 4)
    assert result.friedman_p == pytest.approx(friedman.pvalue)
    assert result.p < 0.05 < stats.f_oneway(*steps.values()).pvalue
    assert result.cases == ("equal", "terrain", "travel") and result.note == ""


def test_paired_t_test_matches_a_hand_computation():
    # travel − equal = −1, −2, −3: mean −2, s = 1, t = −2/(1/√3) = −2√3 on 2 df, and for
    # t(2): P(T < t) = 1/2 + t/(2√(2 + t²)) = 1/2 − √(3/14).
    runs = groups_of({"equal": [11, 12, 13], "travel": [10, 10, 10]})
    (test,) = paired_tests(runs, scene="S")
    assert (test.case, test.other, test.n_pairs, test.df) == ("travel", "equal", 3, 2)
    assert test.mean_difference == pytest.approx(-2.0)
    assert test.t == pytest.approx(-2 * math.sqrt(3))
    assert test.p == pytest.approx(0.5 - math.sqrt(3 / 14))
    assert test.alternative == "less"


def test_paired_t_tests_match_scipy_on_start_means():
    travel = {(0, 0): 700, (0, 1): 720, (1, 0): 690, (1, 1): 760, (2, 0): 650, (2, 1): 652}
    equal = {(0, 0): 750, (0, 1): 730, (1, 0): 740, (1, 1): 770, (2, 0): 655, (2, 1): 661}
    runs = [record(v, case="travel", start=s, repeat=r) for (s, r), v in travel.items()]
    # The other case's records in another order: pairs must follow the start.
    runs += [record(v, case="equal", start=s, repeat=r) for (s, r), v in reversed(equal.items())]
    (test,) = paired_tests(runs, scene="S")
    means = [[np.mean([d[(s, r)] for r in (0, 1)]) for s in (0, 1, 2)] for d in (travel, equal)]
    expected = stats.ttest_rel(*means, alternative="less")
    assert (test.n_pairs, test.clusters, test.df) == (3, 3, 2)
    assert test.t == pytest.approx(expected.statistic)
    assert test.p == pytest.approx(expected.pvalue)


def test_travel_is_tested_against_every_other_case():
    runs = groups_of(
        {
            "equal": [9, 8, 12],
            "terrain": [10, 12, 11],
            "neighbours": [9, 13, 10],
            "travel": [7, 8, 6],
        }
    )
    tests = paired_tests(runs, scene="S")
    assert [t.other for t in tests] == ["equal", "terrain", "neighbours"]
    assert all(t.mean_difference < 0 for t in tests)


@pytest.mark.parametrize(
    ("steps", "note"),
    [
        ({"equal": [5], "travel": [7]}, "at least two clusters"),
        ({"equal": [5, 6], "travel": [7, 8]}, "same case differences in every cluster"),
        ({"equal": [5, 5], "travel": [5, 5]}, "same mean steps"),
        ({"travel": [5, 6, 7]}, "at least two, got 1"),
    ],
)
def test_degenerate_anova_is_nan_with_a_note(steps: dict[str, list[float]], note: str):
    result = anova_steps(groups_of(steps), scene="S")
    assert math.isnan(result.f) and math.isnan(result.p)
    assert note in result.note


@pytest.mark.parametrize(
    ("steps", "note"),
    [
        ({"equal": [5], "travel": [7]}, "at least two clusters (starts), got 1"),
        ({"equal": [5, 6], "travel": [5, 6]}, "same steps in every cluster"),
        ({"equal": [5, 9], "travel": [7, 11]}, "same 2 steps"),
    ],
)
def test_degenerate_t_test_is_nan_with_a_note(steps: dict[str, list[float]], note: str):
    (test,) = paired_tests(groups_of(steps), scene="S")
    assert math.isnan(test.t) and math.isnan(test.p)
    assert note in test.note


def test_a_summary_of_one_repeat_is_strict_json_with_notes():
    runs = groups_of({"equal": [5], "travel": [7]})
    summary = summarize(runs)
    data = summary.as_dict()
    text = json.dumps(data, allow_nan=False)  # no NaN slips into the JSON
    scene = json.loads(text)["scenes"]["S"]
    assert scene["cases"]["equal"]["steps"] == {
        "n": 1,
        "mean": 5.0,
        "sd": None,
        "note": "one run: σ needs at least two",
    }
    assert scene["anova"]["f"] is None and scene["anova"]["note"]
    assert scene["travel_tests"]["equal"]["p"] is None
    assert scene["all"]["steps"]["mean"] == 6.0


def test_without_the_travel_case_there_is_nothing_to_t_test():
    summary = summarize(groups_of({"equal": [5, 6, 4], "terrain": [7, 9, 9]}))
    scene = summary.scene("S")
    assert scene.tests == () and "no 'travel' case" in scene.notes[0]
    assert not math.isnan(scene.anova.f)


def test_summaries_are_per_controller():
    with pytest.raises(ValueError, match="one controller at a time"):
        summarize([record(5), record(6, controller="maxq")])
