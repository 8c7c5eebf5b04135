"""The victim-call slot in the product controller, end to end: a semi-autonomous MAXQ run
on a generated mixed-heat scene with the slot deciding, scored by the scene's truth, and the
same slot chosen through ``evaluate``'s config."""

from __future__ import annotations

import pytest

import sim
from server.app import load_policy
from server.deliberation.config import ControllerConfig
from server.deliberation.errors import ConfigError
from server.deliberation.exploration import WEIGHTING_CASES
from server.deliberation.slot_victim import ACTIONS, HAND_RULES, ExploringSlot, SlotState
from server.deliberation.victims import VictimCall
from server.lab.evaluation import EvaluationConfig, RunSpec, run_one
from server.lab.slot_training import call_cost, objective, slot_samples

SCENE = sim.generate_scene(10, 10, seed=4, config=sim.GeneratorConfig(heat="mixed"), name="s4")


@pytest.fixture(scope="module")
def policy():
    return load_policy(None)[0]


def test_the_controller_with_the_slot_runs_an_episode_end_to_end(policy):
    samples = slot_samples([SCENE], policy, slot=ExploringSlot(), seed=0)
    assert samples, "the scene's possible victims got no call"
    calls = {ACTIONS[s.call] for s in samples}
    assert len(calls) >= 2  # the exploring slot tries more than one call
    cost = call_cost()
    for s in samples:
        SlotState.of_index(s.state)
        allowed = (
            {1.0, -1.0, 0.0}
            if ACTIONS[s.call] is not VictimCall.ASK
            else {
                1.0 - cost,
                -1.0 - cost,
                -cost,
            }
        )
        assert any(abs(s.reward - v) < 1e-9 for v in allowed)


def test_evaluate_runs_the_slot_it_is_given(policy):
    spec = RunSpec(SCENE.name, 0, "equal", 0, 11)

    def run(slot: object) -> object:
        config = EvaluationConfig(
            controller="maxq",
            cases=(("equal", WEIGHTING_CASES["equal"]),),
            repeats=1,
            victim_slot=slot,  # type: ignore[arg-type]
        )
        return run_one(SCENE, spec, config, policy)

    ask_all, alone = run(HAND_RULES["ask-all"]), run(HAND_RULES["alone"])
    # Asking about every possible victim puts more prompts to the operator than never asking.
    assert ask_all.hc_requests > alone.hc_requests  # type: ignore[attr-defined]
    assert ask_all.robot_found == 0  # type: ignore[attr-defined]  # the robot tags nothing itself
    assert isinstance(objective(alone), float)  # type: ignore[arg-type]


def test_a_slot_that_is_no_slot_is_refused():
    with pytest.raises(ConfigError, match="victim_slot"):
        ControllerConfig(victim_slot="learned")  # type: ignore[arg-type]


def test_evaluate_takes_a_rule_or_a_table_and_refuses_anything_else(tmp_path):
    import json

    from server.errors import InputError
    from server.evaluate_cmd import parse_victim_slot
    from server.lab.slot_training import CallSample, train_slot

    assert parse_victim_slot("ask-all") is HAND_RULES["ask-all"]
    assert parse_victim_slot("learned").name == "learned"  # the shipped table
    table = train_slot([CallSample(SlotState(2, 3, True, True).index, 0, 1.0, 0.9)] * 6)
    good = tmp_path / "slot.json"
    good.write_text(json.dumps(table.as_dict()))
    assert parse_victim_slot(str(good)) == table
    with pytest.raises(InputError, match="neither a hand rule"):
        parse_victim_slot("smart")
    bad = tmp_path / "bad.json"
    bad.write_text('{"slot": "other"}')
    with pytest.raises(InputError, match="not a victim-call slot table"):
        parse_victim_slot(str(bad))
