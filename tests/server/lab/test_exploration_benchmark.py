"""``benchmarks/exploration.py`` reports the attribution (issue 16, point 1): its default
controllers are the attribution's, and a run on a small scene set writes the table."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from server.deliberation.baselines.flat_q import FlatQTable
from server.deliberation.maxq.learner import MaxQTables
from server.deliberation.policy import Policy
from tests.server.lab.test_evaluation import TINY

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "benchmarks"))
from exploration import controllers_to_run  # noqa: E402


def test_the_default_controllers_are_the_attributions():
    both = Policy({"maxq": MaxQTables(), "flat": FlatQTable()})
    assert controllers_to_run("auto", both) == [
        "frontier",
        "frontier-rule",
        "maxq",
        "maxq-untrained",
        "flat",
    ]
    assert "flat" not in controllers_to_run("auto", Policy({"maxq": MaxQTables()}))


def test_a_small_run_writes_the_attribution_table(tmp_path: Path):
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    (scenes / "tiny.txt").write_text(TINY)
    out = tmp_path / "bench.json"
    done = subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks" / "exploration.py"),
            "--scenes",
            str(scenes),
            "--cases",
            "equal",
            "--controllers",
            "frontier,frontier-rule,maxq-untrained",
            "--subject",
            "frontier-rule",
            "--max-steps",
            "400",
            "--json",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
    )
    assert out.exists(), done.stderr
    assert "attribution: the same runs" in done.stdout
    attribution = json.loads(out.read_text())["figures"]["attribution"]
    assert set(attribution["controllers"]) == {"frontier", "frontier-rule", "maxq-untrained"}
    assert attribution["best_rule"] in ("frontier", "frontier-rule")
    assert attribution["controllers"]["maxq-untrained"]["complete"] is False
