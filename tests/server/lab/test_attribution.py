"""Attribution (issue 16, point 1): the rule-only and untrained controls exist and run on
the same runs as the learners, the table pairs them by scene × start and credits a lead to
learning only when it beats the best hand rule over the clusters, and ``evaluate
--controller attribution`` prints and writes it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from server.deliberation.baselines.flat_q import FlatQTable
from server.deliberation.baselines.nearest_frontier import FrontierBrain
from server.deliberation.maxq.agent import MaxQAgent
from server.deliberation.maxq.learner import MaxQTables
from server.deliberation.policy import Policy
from server.deliberation.targeting import DirectionPicker, NearestFrontierPicker
from server.evaluate_cmd import parse_controllers
from server.lab.attribution import attribute
from server.lab.evaluation import (
    ATTRIBUTION,
    EvaluationConfig,
    RunRecord,
    _brain,
    _picker,
    evaluate,
    select_cases,
)
from server.policy_files import write_policy
from sim import parse_scene
from tests.server.lab.test_cluster_stats import record
from tests.server.lab.test_evaluation import TINY, invoke


def test_the_controls_are_the_rule_without_learning_and_learning_without_tables():
    rule = EvaluationConfig("frontier-rule")
    assert isinstance(_brain(rule, None, 0), FrontierBrain)
    assert _picker(rule) == DirectionPicker()  # MAXQ's own target rule, isolated_first on
    assert _picker(rule).isolated_first
    assert isinstance(_picker(EvaluationConfig("frontier")), NearestFrontierPicker)
    untrained = _brain(EvaluationConfig("maxq-untrained"), None, 0)
    assert isinstance(untrained, MaxQAgent) and not untrained.learning
    assert untrained.tables.stored_values == MaxQTables().stored_values
    assert _picker(EvaluationConfig("maxq-untrained")) == _picker(EvaluationConfig("maxq"))
    assert not rule.needs_policy and not EvaluationConfig("maxq-untrained").needs_policy


def test_every_attribution_controller_runs_the_same_plan():
    scene = parse_scene(TINY)
    policy = Policy({"maxq": MaxQTables(), "flat": FlatQTable()})
    records: dict[str, list[RunRecord]] = {}
    for name in ATTRIBUTION:
        config = EvaluationConfig(name, cases=select_cases("equal"), repeats=1, max_steps=400)
        records[name] = evaluate([scene], config, policy=policy)
    seeds = {name: [(r.start, r.seed) for r in runs] for name, runs in records.items()}
    assert len({tuple(v) for v in seeds.values()}) == 1
    for name in ("frontier", "frontier-rule"):  # the hand rules do the whole task
        assert all(r.fully_explored and r.victims_found == 2 for r in records[name])
    # All-zero tables: Explore's first child, Exit, wins every tie — the robot leaves at once.
    assert all(r.steps == 0 and not r.fully_explored for r in records["maxq-untrained"])
    table = attribute(records)
    assert table.best_rule in ("frontier", "frontier-rule")
    assert not table.row("maxq-untrained").credited  # no steps is no gain
    assert not table.row("maxq-untrained").complete


def runs_of(controller: str, steps: dict[tuple[str, int], list[int]]) -> list[RunRecord]:
    return [
        record(v, scene=scene, start=start, repeat=i, controller=controller)
        for (scene, start), values in steps.items()
        for i, v in enumerate(values)
    ]


def test_a_lead_is_credited_only_over_the_best_hand_rule_and_by_cluster():
    clusters = [("A", 0), ("A", 1), ("B", 0), ("B", 1)]
    base = {c: 700 + 30 * i for i, c in enumerate(clusters)}
    records = {
        "frontier": runs_of("frontier", {c: [base[c] + 40] * 3 for c in clusters}),
        "frontier-rule": runs_of("frontier-rule", {c: [base[c]] * 3 for c in clusters}),
        # The same as the rule in every run: the lead over frontier is the rule's.
        "maxq": runs_of("maxq", {c: [base[c]] * 3 for c in clusters}),
        # Fewer steps than the rule in every cluster, by 9–10: learned.
        "flat": runs_of("flat", {c: [base[c] - 10 + d, base[c] - 10, base[c] - 10]
                                 for c, d in zip(clusters, (3, 0, 1, 2), strict=True)}),
    }  # fmt: skip
    table = attribute(records)
    assert table.best_rule == "frontier-rule"
    maxq = table.row("maxq")
    assert maxq.same_as_best_rule == 12 and not maxq.credited
    assert maxq.vs_frontier is not None and maxq.vs_frontier.mean_difference == -40
    assert maxq.vs_frontier.clusters == 4
    flat = table.row("flat")
    assert flat.credited and flat.vs_best_rule is not None and flat.vs_best_rule.clusters == 4
    assert "n = 4" in table.markdown() and "| maxq | 12 | " in table.markdown()
    data = json.loads(json.dumps(table.as_dict(), allow_nan=False))
    assert data["controllers"]["flat"]["credited"] is True
    # Without the rule alone (frontier-rule), a lead over plain frontier is not credited.
    without_rule = attribute({k: v for k, v in records.items() if k != "frontier-rule"})
    lone = without_rule.row("maxq")
    assert lone.rules_missing == ("frontier-rule",) and not lone.credited
    assert lone.vs_best_rule is not None and lone.vs_best_rule.mean_difference == -40


def test_attribution_refuses_runs_of_different_plans():
    a = runs_of("frontier", {("A", 0): [700, 701]})
    b = runs_of("maxq", {("A", 0): [700]})
    with pytest.raises(ValueError, match="same plan"):
        attribute({"frontier": a, "maxq": b})


def test_controllers_are_parsed_by_name_list_or_attribution():
    assert parse_controllers("attribution") == list(ATTRIBUTION)
    assert parse_controllers("maxq, frontier-rule,maxq") == ["maxq", "frontier-rule"]
    with pytest.raises(Exception, match="'fast' is not a controller"):
        parse_controllers("maxq,fast")


def test_the_command_prints_and_writes_the_attribution_table(tmp_path: Path):
    scene = tmp_path / "tiny.txt"
    scene.write_text(TINY)
    policy = write_policy(tmp_path / "p.npz", Policy({"maxq": MaxQTables(), "flat": FlatQTable()}))
    out = tmp_path / "out.json"
    code, stdout, stderr = invoke(
        "--scenes", str(scene), "--controller", "attribution", "--policy", str(policy),
        "--cases", "equal,travel", "--repeats", "1", "--max-steps", "400", "--json", str(out),
    )  # fmt: skip
    assert code == 0, stderr
    assert "attribution: the same runs" in stdout and "frontier-rule (rule)" in stdout
    assert "maxq-untrained: did not do the whole task" in stdout
    data = json.loads(out.read_text())
    assert set(data["attribution"]["controllers"]) == set(ATTRIBUTION)
    assert {r["controller"] for r in data["runs"]} == set(ATTRIBUTION)
    assert len(data["runs"]) == 5 * 2 * 2
    assert data["summaries"]["maxq"]["scenes"]["tiny"]["anova"]["clusters"] == 2
    assert data["attribution_markdown"].startswith("| controller |")
