"""The victim-call slot (issue 16, point 2): its state is what the robot's image shows, the
hand rules call as written, and the bandit learns the better call on a small fixed problem."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from server.deliberation.slot_victim import (
    ACTIONS,
    HAND_RULES,
    N_STATES,
    ExploringSlot,
    LearnedSlot,
    SlotRun,
    SlotState,
    SlotTable,
    call_reward,
    slot_state,
)
from server.deliberation.victims import VictimCall, VictimParams
from server.lab.slot_training import CallSample, rule_value, train_slot

PARAMS = VictimParams()
ROOM = 293.0


def image(rows: slice, cols: slice, kelvin: float = 307.0) -> np.ndarray:
    out = np.full((24, 32), ROOM)
    out[rows, cols] = kelvin
    return out


def test_state_reads_the_warm_region_of_the_image():
    body = slot_state(image(slice(14, 24), slice(3, 29)), 0.95, PARAMS)  # lying, 26 wide
    assert body == SlotState(2, 3, True, True)
    radiator = slot_state(image(slice(0, 22), slice(1, 31)), 0.98, PARAMS)  # tall, off floor
    assert radiator == SlotState(2, 4, False, True)
    patch = slot_state(image(slice(21, 24), slice(10, 20)), 0.5, PARAMS)  # buried patch
    assert patch == SlotState(1, 1, True, False)
    nothing = slot_state(np.full((24, 32), ROOM), 0.0, PARAMS)
    assert nothing == SlotState(0, 0, False, False)


def test_state_drops_the_rim_of_something_hotter_than_a_person():
    hot = image(slice(20, 24), slice(10, 12), 360.0)
    hot[19:24, 9:13] = np.where(hot[19:24, 9:13] == ROOM, 308.0, hot[19:24, 9:13])
    assert slot_state(hot, 0.04, PARAMS).rows == 0  # the rim is no region


def test_every_state_has_its_own_row():
    states = [SlotState.of_index(i) for i in range(N_STATES)]
    assert [s.index for s in states] == list(range(N_STATES))
    assert len(set(states)) == N_STATES


def test_the_slot_sees_only_what_the_robot_observes():
    # The call's state is built from the robot's image and p only: the module reads no
    # scene, no simulator and no judge (the truth scores calls in server.lab only).
    source = Path(__file__).resolve().parents[3] / "server/deliberation/slot_victim.py"
    tree = ast.parse(source.read_text("utf-8"))
    modules = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    modules |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert not any(
        m.startswith(("sim", "server.lab", "server.deliberation.training")) for m in modules
    )
    # And the same image and p give the same state, whatever lies in the cell.
    run_a, run_b = (
        SlotRun(ExploringSlot(), PARAMS, seed=1),
        SlotRun(ExploringSlot(), PARAMS, seed=1),
    )
    frame = image(slice(14, 24), slice(3, 29))
    run_a.note((3, 4), frame, 0.9)
    run_b.note((3, 4), frame.copy(), 0.9)
    assert run_a.states == run_b.states
    assert run_a.call((3, 4), 0.9, can_ask=True) == run_b.call((3, 4), 0.9, can_ask=True)


def test_a_call_is_made_once_and_kept():
    run = SlotRun(ExploringSlot(), PARAMS, seed=3)
    assert run.call((1, 1), 0.5, can_ask=True) is None  # no best view yet
    run.note((1, 1), image(slice(21, 24), slice(10, 20)), 0.5)
    first = run.call((1, 1), 0.5, can_ask=True)
    assert all(run.call((1, 1), 0.5, can_ask=True) is first for _ in range(20))


@pytest.mark.parametrize(
    ("rule", "p", "expected"),
    [
        ("paper", 0.8, VictimCall.TAG),
        ("paper", 0.5, VictimCall.ASK),
        ("paper", 0.2, VictimCall.DISMISS),
        ("alone", 0.6, VictimCall.TAG),
        ("alone", 0.4, VictimCall.DISMISS),
        ("ask-all", 0.95, VictimCall.ASK),
        ("tag-all", 0.35, VictimCall.TAG),
    ],
)
def test_hand_rules_call_as_written(rule: str, p: float, expected: VictimCall):
    state = SlotState(1, 1, True, False)
    assert HAND_RULES[rule].choose(p, state, ACTIONS, None) is expected


def test_without_an_operator_an_ask_is_settled_by_p():
    state = SlotState(1, 1, True, False)
    assert HAND_RULES["paper"].choose(0.6, state, ACTIONS[:2], None) is VictimCall.TAG
    assert HAND_RULES["paper"].choose(0.4, state, ACTIONS[:2], None) is VictimCall.DISMISS


def test_reward_counts_tags_by_truth_and_charges_asks():
    assert call_reward(VictimCall.TAG, tagged=True, victim=True, call_cost=0.1) == 1.0
    assert call_reward(VictimCall.TAG, tagged=True, victim=False, call_cost=0.1) == -1.0
    assert call_reward(VictimCall.DISMISS, tagged=False, victim=True, call_cost=0.1) == 0.0
    assert call_reward(VictimCall.ASK, tagged=False, victim=False, call_cost=0.1) == -0.1


def tiny_problem(n: int, seed: int) -> list[CallSample]:
    """Two kinds of candidate the paper's rule tags alike (p 0.9): a body (a victim 90 %)
    and a tall warm region off the floor (a victim 10 %); calls uniformly at random."""
    rng = np.random.default_rng(seed)
    body, radiator = SlotState(2, 3, True, True), SlotState(2, 4, False, True)
    out = []
    for _ in range(n):
        state, share = (body, 0.9) if rng.random() < 0.5 else (radiator, 0.1)
        victim = bool(rng.random() < share)
        made = ACTIONS[int(rng.integers(3))]
        tagged = made is VictimCall.TAG or (made is VictimCall.ASK and rng.random() < 0.95)
        reward = call_reward(made, tagged=tagged, victim=victim, call_cost=0.125)
        out.append(CallSample(state.index, ACTIONS.index(made), reward, 0.9))
    return out


def test_the_bandit_learns_the_better_call_on_a_tiny_fixed_problem():
    learned = train_slot(tiny_problem(600, seed=0))
    body, radiator = SlotState(2, 3, True, True), SlotState(2, 4, False, True)
    assert learned.greedy(body, ACTIONS) is VictimCall.TAG
    assert learned.greedy(radiator, ACTIONS) is VictimCall.DISMISS
    held_out = tiny_problem(3000, seed=1)
    paper = rule_value(held_out, HAND_RULES["paper"])
    assert rule_value(held_out, learned) > paper + 0.3
    untrained = train_slot([])  # knows nothing: the paper's rule
    assert rule_value(held_out, untrained) == pytest.approx(paper)


def test_a_learned_table_round_trips_and_a_bad_one_is_refused():
    learned = train_slot(tiny_problem(200, seed=2), min_count=3)
    again = LearnedSlot.from_dict(learned.as_dict())
    assert again == learned
    data = learned.as_dict()
    data["actions"] = ["tag", "ask"]
    with pytest.raises(ValueError, match="not a victim-call slot table"):
        LearnedSlot.from_dict(data)
    with pytest.raises(ValueError, match="not finite"):
        SlotTable().add(SlotState(0, 0, False, False), VictimCall.TAG, float("nan"))


def test_the_p_only_ablation_pools_the_shape_away():
    learned = train_slot(tiny_problem(600, seed=0))
    pooled = learned.p_only()
    body, radiator = SlotState(2, 3, True, True), SlotState(2, 4, False, True)
    # Body and radiator share p's band: pooled, they get one call (tag: 50 % victims, and a
    # tag of one pays +1 against a dismissal's 0 only when more than half are).
    assert pooled.greedy(body, ACTIONS) is pooled.greedy(radiator, ACTIONS)
    assert sum(pooled.counts[body.index]) == sum(learned.counts[body.index]) + sum(
        learned.counts[radiator.index]
    )
    held_out = tiny_problem(3000, seed=1)
    assert rule_value(held_out, learned) > rule_value(held_out, pooled) + 0.3
