"""``benchmarks/perception.py``'s mistakes part (issue 16, point 4): the ROC and precision /
recall arithmetic, the candidates' kinds, and a small run that writes the tables and JSON."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import sim

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "benchmarks"))
from _perception_mistakes import _pr, case_of, frame_study, looks, roc  # noqa: E402


def test_roc_area_is_one_when_p_separates_and_a_half_when_it_does_not():
    labels = np.array([True] * 50 + [False] * 50)
    assert roc(np.r_[np.full(50, 0.9), np.full(50, 0.1)], labels)["auc"] == pytest.approx(1.0)
    assert roc(np.full(100, 0.5), labels)["auc"] == pytest.approx(0.5)
    assert roc(np.r_[np.full(50, 0.1), np.full(50, 0.9)], labels)["auc"] == pytest.approx(0.0)
    curve = roc(np.linspace(0, 1, 100), labels)["points"]
    assert curve[0]["tpr"] == curve[0]["fpr"] == 0.0 and curve[-1]["tpr"] == 1.0


def test_precision_and_recall():
    assert _pr(6, 2, 10) == {
        "true_positives": 6,
        "false_positives": 2,
        "positives": 10,
        "precision": 0.75,
        "recall": 0.6,
    }


SCENE = """\
# scene: kinds
# start: 0 2 N
# thermal_sensor: mlx90640
# heat: 2 0 radiator
# victim: 6 0 skin_k=300
# victim: 8 0 exposed=0.5
H#H#V#V#V#v#R
.............
.............
"""


def test_candidates_are_labelled_by_kind_and_looked_at_from_one_and_two_cells():
    scene = sim.parse_scene(SCENE)
    kinds = [case_of(scene, x, 0) for x in range(0, 13, 2)]
    assert kinds == [
        "hot object",
        "radiator",
        "victim, visible",
        "victim, cooled",
        "victim, partly buried",
        "victim, buried",
        "decoy",
    ]
    assert case_of(scene, 0, 1) is None and case_of(scene, 1, 0) is None
    assert sorted(d for _, d in looks(scene, 4, 0)) == [1, 2]
    pose, _ = min(looks(scene, 4, 0), key=lambda pd: pd[1])
    assert pose.ahead() == (4, 0)


def test_the_frame_study_finds_the_radiator_a_false_positive_and_the_cooled_victim_missed():
    result = frame_study([sim.parse_scene(SCENE)], frames=4)
    by_case = result["p_by_case"]
    assert by_case["radiator"]["tag"] > 0.5, "a radiator reads as a person"
    assert by_case["victim, cooled"]["mean_p"] == 0.0, "a cooled victim shows no signature"
    assert by_case["victim, visible"]["tag"] == 1.0
    assert result["at"]["tag (p > 0.7)"]["precision"] < 1.0
    assert result["positives"] + result["negatives"] == result["frames"] == 7 * 2 * 4


def test_a_small_run_prints_the_tables_and_writes_json(tmp_path: Path):
    out = tmp_path / "p.json"
    done = subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks" / "perception.py"),
            "--only",
            "mistakes",
            "--heat",
            "mixed",
            "--mistake-scenes",
            "1",
            "--mistake-frames",
            "1",
            "--run-scenes",
            "1",
            "--json",
            str(out),
        ],
        capture_output=True,
        text=True,
        env={**os.environ, "COLUMNS": "200"},
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    printed = " ".join(done.stdout.split())
    assert "robot + console operator" in printed and "ROC area" in printed
    data = json.loads(out.read_text())
    ways = data["figures"]["mistakes"]["mixed"]["runs"]["ways"]
    assert set(ways) >= {"robot alone", "robot + console operator", "robot + oracle operator"}
    for way in ways.values():
        assert way["found"] + way["missed"] == way["total"] > 0
    bad = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "perception.py"), "--heat", "warm"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert bad.returncode == 2 and "'warm' is not a heat mix" in bad.stderr
