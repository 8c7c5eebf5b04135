"""MAXQ-Q: the value decomposition and its updates on known numbers, the agent's stack."""

from __future__ import annotations

import numpy as np
import pytest

from server.deliberation.maxq.agent import MaxQAgent, allowed_children, task_states
from server.deliberation.maxq.hierarchy import (
    CHILDREN,
    NAVIGATE_STATE,
    TASK_STATES,
    Primitive,
    Task,
)
from server.deliberation.maxq.learner import DecaySchedule, MaxQTables
from server.deliberation.situation import Ahead, NavState, RelDir, Situation


def situation(**overrides: object) -> Situation:
    nav = NavState(RelDir.AHEAD, Ahead.FREE_NEW, True, False)
    values: dict[str, object] = {
        "candidate": False,
        "adjacent": False,
        "certainty": 0,
        "interest_left": True,
        "ambiguous": False,
        "explore_nav": nav,
        "identify_nav": NavState(RelDir.NONE, Ahead.FREE_NEW, True, False),
        "explore_new_target": False,
        "explore_moves": True,
        "identify_moves": False,
        "can_ask": False,
        "stuck": False,
    }
    values.update(overrides)
    return Situation(**values)  # type: ignore[arg-type]


def test_the_paper_decay_schedule() -> None:
    schedule = DecaySchedule()
    assert schedule.epsilon(0) == 1.0
    assert schedule.epsilon(99) == 1.0
    assert schedule.epsilon(100) == pytest.approx(0.99)
    assert schedule.epsilon(5_000) == pytest.approx(0.5)
    assert schedule.epsilon(20_000) == 0.0
    assert schedule.alpha(20_000) == 0.05  # our floor


def test_leaf_update_is_a_running_average() -> None:
    tables = MaxQTables(gamma=0.9)
    state = NAVIGATE_STATE.index((0, 0, 1, 0))
    tables.learn_leaf(Primitive.FORWARD, state, 20.0, 0.5)
    assert tables.V["forward"][state] == pytest.approx(10.0)
    tables.learn_leaf(Primitive.FORWARD, state, 20.0, 0.5)
    assert tables.V["forward"][state] == pytest.approx(15.0)


def test_completion_update_known_answer() -> None:
    """C(i, s, a) ← (1 − α) C + α γ^N max_a' [V(a', s') + C(i, s', a')] by hand."""
    tables = MaxQTables(gamma=0.9)
    s, s2 = NAVIGATE_STATE.index((0, 0, 1, 0)), NAVIGATE_STATE.index((1, 1, 1, 0))
    tables.V["forward"][s2] = 4.0
    tables.V["rotate_right"][s2] = 6.0
    tables.C["navigate"][s2, CHILDREN[Task.NAVIGATE].index(Primitive.FORWARD)] = 3.0
    # V(navigate, s2) = max(4 + 3, 6 + 0, 0, 0, 0) = 7.
    after = {Task.NAVIGATE: s2, Task.HUMAN_NAVIGATE: s2}
    tables.learn_completion(Task.NAVIGATE, s, Primitive.FORWARD, after, 2, 0.5)
    expected = 0.5 * 0.9**2 * 7.0
    assert tables.C["navigate"][s, 0] == pytest.approx(expected)
    # Only the children allowed in s2 count: without forward, the max is 6.
    tables2 = MaxQTables(gamma=0.9)
    tables2.V["rotate_right"][s2] = 6.0
    tables2.V["forward"][s2] = 40.0

    def allowed(task: Task) -> tuple[Primitive, ...]:
        return (Primitive.ROTATE_LEFT, Primitive.ROTATE_RIGHT)

    tables2.learn_completion(Task.NAVIGATE, s, Primitive.FORWARD, after, 1, 1.0, allowed)
    assert tables2.C["navigate"][s, 0] == pytest.approx(0.9 * 6.0)
    # A task that ended completes with 0.
    tables.learn_completion(Task.NAVIGATE, s, Primitive.FORWARD, None, 1, 1.0)
    assert tables.C["navigate"][s, 0] == 0.0


def test_q_is_value_plus_completion_and_greedy_breaks_ties_in_order() -> None:
    tables = MaxQTables()
    states = task_states(situation(), identifying=False)
    nav = states[Task.NAVIGATE]
    tables.V["forward"][nav] = 2.0
    tables.C["navigate"][nav, 0] = 1.5
    assert tables.q(Task.NAVIGATE, states, Primitive.FORWARD) == pytest.approx(3.5)
    moves = (Primitive.BACKWARD, Primitive.ROTATE_LEFT)
    assert tables.greedy(Task.NAVIGATE, states, moves) is Primitive.BACKWARD


def test_tables_stay_within_the_papers_4288_values() -> None:
    tables = MaxQTables()
    assert tables.stored_values <= 4288
    expected = sum(a.size for a in tables.V.values()) + sum(a.size for a in tables.C.values())
    assert tables.stored_values == expected
    assert TASK_STATES[Task.NAVIGATE].size == 5 * 3 * 2 * 2


def test_rules_allow_tag_only_next_to_a_certain_victim() -> None:
    far = situation(candidate=True, certainty=2, adjacent=False, identify_moves=True)
    assert Primitive.TAG not in allowed_children(Task.IDENTIFY, far, True, shield=True)
    near = situation(candidate=True, certainty=2, adjacent=True)
    assert allowed_children(Task.IDENTIFY, near, True, shield=True) == (Primitive.TAG,)
    unsure = situation(candidate=True, certainty=1, adjacent=True, can_ask=True)
    assert allowed_children(Task.IDENTIFY, unsure, True, shield=True) == (Task.HUMAN_IDENTIFY,)


def test_stuck_in_semi_auto_hands_navigate_to_the_operator() -> None:
    stuck = situation(stuck=True, can_ask=True)
    assert allowed_children(Task.NAVIGATE, stuck, False, shield=True) == (Task.HUMAN_NAVIGATE,)
    alone = situation(stuck=True, can_ask=False)
    assert Task.HUMAN_NAVIGATE not in allowed_children(Task.NAVIGATE, alone, False, shield=True)


def test_shield_keeps_forward_out_of_blocked_cells() -> None:
    blocked = situation(explore_nav=NavState(RelDir.AHEAD, Ahead.BLOCKED, False, False))
    shielded = allowed_children(Task.NAVIGATE, blocked, False, shield=True)
    assert Primitive.FORWARD not in shielded and Primitive.BACKWARD not in shielded
    assert Primitive.FORWARD in allowed_children(Task.NAVIGATE, blocked, False, shield=False)


def test_agent_descends_root_explore_navigate_and_learns_one_step() -> None:
    tables = MaxQTables(gamma=0.9)
    agent = MaxQAgent(tables, rng=np.random.default_rng(0), steps_done=1_000_000)
    assert agent.epsilon == 0.0
    s = situation()
    explore = task_states(s, False)[Task.EXPLORE]
    tables.C["explore"][explore, CHILDREN[Task.EXPLORE].index(Task.NAVIGATE)] = 1.0
    leaf = agent.choose(s)
    assert agent.last_path[:3] == (Task.ROOT, Task.EXPLORE, Task.NAVIGATE)
    assert leaf is Primitive.FORWARD  # all zero: the first child in order
    agent.reward(20.0)
    nav = task_states(s, False)[Task.NAVIGATE]
    agent.choose(s)
    # The leaf learned its reward at α = 0.05 (the floor); Navigate ended after its step.
    assert tables.V["forward"][nav] == pytest.approx(0.05 * 20.0)
    assert [f.task for f in agent.stack] == [Task.ROOT, Task.EXPLORE, Task.NAVIGATE]


def test_exit_ends_explore_with_zero_completion() -> None:
    tables = MaxQTables()
    agent = MaxQAgent(tables, rng=np.random.default_rng(0), steps_done=1_000_000)
    done = situation(interest_left=False, explore_moves=False)
    assert agent.choose(done) is Primitive.EXIT
    explore = task_states(done, False)[Task.EXPLORE]
    tables.C["explore"][explore, 0] = 5.0
    agent.reward(10.0)
    agent.end_episode()
    assert tables.C["explore"][explore, 0] == pytest.approx(0.95 * 5.0)  # → 0 at α 0.05
    assert tables.V["exit"][explore] == pytest.approx(0.05 * 10.0)
    assert agent.stack == []


def test_a_learning_agent_explores_with_epsilon() -> None:
    tables = MaxQTables()
    agent = MaxQAgent(tables, rng=np.random.default_rng(1), learning=True)
    picks = {agent.choose(situation()) for _ in range(60)}
    assert len(picks) > 2  # ε = 1: random children


def test_demonstrations_teach_navigate() -> None:
    tables = MaxQTables()
    agent = MaxQAgent(tables, learning=True)
    before = NavState(RelDir.LEFT, Ahead.BLOCKED, True, True)
    after = NavState(RelDir.AHEAD, Ahead.FREE_NEW, True, False)
    agent.demonstrate(Primitive.ROTATE_LEFT, before, 10.0, after)
    s = NAVIGATE_STATE.index(before.values())
    assert tables.V["rotate_left"][s] == pytest.approx(10.0)  # α = 1 at the start
