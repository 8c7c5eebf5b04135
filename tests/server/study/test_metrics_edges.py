"""The trial metrics' rules at their edges (how close a tag must be, a cleared map, spans
still open at the end, a log without its end, the initial map, the scene's ground truth) and
the clear errors of a log that cannot be read as one trial."""

from __future__ import annotations

import dataclasses

import pytest

import server.trial_events  # noqa: F401  (the trial events' bodies, for HandLog)
import sim
from server.recording import StoredItem
from server.study.metrics import EventLogError, GroundTruth, Handover, trial_metrics
from tests.server.study.test_metrics import OP, TRUTH, HandLog, semi_auto_trial


def started(mode: str = "semi_auto") -> HandLog:
    log = HandLog()
    log.event(0.0, "session_started", scene="hand", start=0, mode=mode, driver="sim")
    return log


def test_a_tag_finds_a_victim_in_its_own_cell_unless_a_tolerance_is_given() -> None:
    log = started()
    log.event(1.0, "victim_tagged", cell=(5, 0), p=0.9, by_operator=False)  # beside (4,0)
    log.event(2.0, "victim_tagged", cell=(3, 1), p=0.9, by_operator=False)  # beside (4,0), (2,2)
    exact = trial_metrics(log.items, TRUTH, cell_m=1.0)
    assert [t.verdict for t in exact.tags] == ["false", "false"]
    near = trial_metrics(log.items, TRUTH, cell_m=1.0, tolerance_cells=1)
    # The first finds (4,0); the second is one cell from (4,0) and from (2,2): the victim
    # not found yet wins.
    assert [(t.verdict, t.victim) for t in near.tags] == [("victim", (4, 0)), ("victim", (2, 2))]
    assert near.measures()["victims_found"] == 2


def test_a_full_map_update_starts_the_map_over() -> None:
    log = started()
    log.map(1.0, (1, 1, "open_visited"), (2, 1, "open_visited"), (1, 0, "non_climbable"))
    log.map(2.0, (1, 1, "open_visited"), full=True)
    metrics = trial_metrics(log.items, TRUTH, cell_m=1.0)
    assert metrics.explored_cells == 1  # only (1,1) is known after the reset


def test_a_cleared_map_listing_every_cell_unknown_forgets_the_visits() -> None:
    log = started()
    log.map(1.0, (1, 1, "open_visited"), (2, 1, "open_visited"))
    log.map(2.0, (1, 1, "unknown"), (2, 1, "unknown"))  # confirm_reconnect "clear"
    assert trial_metrics(log.items, TRUTH, cell_m=1.0).explored_cells == 0


def test_a_takeover_seen_only_in_states_and_spans_open_at_the_end() -> None:
    log = started()
    log.state(2.0, operator_driving=True)  # no takeover prompt in the log
    log.state(5.0)
    log.event(6.0, "mode_changed", mode="teleop", previous="semi_auto", by=OP)
    log.state(7.0, mode="teleop", operator_driving=True)
    log.frame(10.0)  # the log stops here: no session_ended
    metrics = trial_metrics(log.items, TRUTH, cell_m=1.0)
    assert not metrics.complete and metrics.end_reason is None
    assert metrics.total_time_s == 10.0
    assert metrics.handovers == (
        Handover("takeover", "operator_driving seen in a state", 2.0, 5.0, "control_back"),
        Handover("mode", f"mode set to teleop by {OP}", 6.0, 10.0, "trial_end"),
        Handover("takeover", "operator_driving seen in a state", 7.0, 10.0, "trial_end"),
    )
    # Operator driving 2–5 and 6–10; the robot 0–2 and 5–6.
    assert metrics.driving_time_s["operator_driving"] == 7.0
    assert metrics.driving_time_s["robot_driving"] == 3.0


def test_a_teleop_trial_is_the_operator_driving_throughout_with_no_handover() -> None:
    log = started("teleop")
    log.move(1.0, "forward", "done", by="operator")
    log.event(4.0, "session_ended", reason="the experimenter ended the trial")
    metrics = trial_metrics(log.items, TRUTH, cell_m=1.0)
    assert metrics.handovers == ()
    assert metrics.driving_time_s["operator_driving"] == 4.0


def test_a_reconnect_and_a_fault_seen_in_states_wait_for_the_operator() -> None:
    log = started()
    log.event(1.0, "link_reconnected", port="/dev/ttyUSB0", detail="back", reconnects=1)
    log.event(3.0, "reconnect_confirmed", map="keep", by=OP)
    log.state(4.0, waiting_for_operator="fault")  # a fault whose event is not in the log
    log.state(4.5, waiting_for_operator="fault")
    log.state(6.0)
    log.event(7.0, "session_ended", reason="done")
    metrics = trial_metrics(log.items, TRUTH, cell_m=1.0)
    assert metrics.driving_time_s["waiting_for_operator"] == 4.0  # 1–3 and 4–6
    assert metrics.driving_time_s["robot_driving"] == 3.0


def test_an_e_stop_seen_in_a_state_counts_from_that_state() -> None:
    log = started()
    log.state(2.0, estop=True)
    log.state(3.5)
    log.event(4.0, "session_ended", reason="done")
    assert trial_metrics(log.items, TRUTH, cell_m=1.0).driving_time_s["estopped"] == 1.5


def test_the_initial_map_of_the_session_row_counts() -> None:
    log = started()
    log.event(1.0, "session_ended", reason="done")
    # The session row's map cells: [x, y, CellBelief value] (3 = open_visited, 6 =
    # non_climbable).
    metrics = trial_metrics(log.items, TRUTH, cell_m=1.0, initial_cells=[[1, 1, 3], [0, 1, 6]])
    assert metrics.explored_cells == 2


def test_no_victim_found_leaves_the_times_undefined() -> None:
    log = started()
    log.event(5.0, "session_ended", reason="done")
    m = trial_metrics(log.items, TRUTH, cell_m=1.0).measures()
    assert m["victims_found"] == 0 and m["victims_missed"] == 3
    assert m["time_to_first_victim_s"] is None and m["mean_time_to_victim_s"] is None
    assert m["prompt_response_mean_s"] is None


def test_the_ground_truth_of_a_scene() -> None:
    scene = sim.parse_scene("# scene: t\n# start: 1 1 E\n#####\n#..V#\n#v###\n#####\n")
    truth = GroundTruth.from_scene(scene)
    assert truth.victims == {(3, 1), (1, 2)}
    assert truth.reachable == {(1, 1), (2, 1)}
    # The 4-border of the two open cells: (1,0), (2,0), (0,1), (3,1), (1,2), (2,2).
    assert truth.border == {(1, 0), (2, 0), (0, 1), (3, 1), (1, 2), (2, 2)}
    assert truth.explorable == 8


def damaged(items: list[StoredItem], kind: str, **changed: object) -> list[StoredItem]:
    """``items`` with the first item of ``kind`` given the payload fields ``changed``."""
    at = next(i for i, item in enumerate(items) if item.kind == kind)
    item = dataclasses.replace(items[at], payload=items[at].payload | changed)
    return [*items[:at], item, *items[at + 1 :]]


def test_a_log_that_is_not_one_trial_is_refused_with_the_item_named() -> None:
    items = semi_auto_trial().items
    with pytest.raises(EventLogError, match="empty"):
        trial_metrics([], TRUTH, cell_m=1.0)
    with pytest.raises(EventLogError, match=r"seq 2 \(state\) comes after seq 3 but is not later"):
        trial_metrics([items[0], items[2], items[1]], TRUTH, cell_m=1.0)
    second = dataclasses.replace(items[0], seq=999, time=999.0)
    with pytest.raises(EventLogError, match="seq 999 starts a second session"):
        trial_metrics([*items, second], TRUTH, cell_m=1.0)
    with pytest.raises(
        EventLogError, match=r"seq 10 \(prompt_closed\) closes prompt 1, which no earlier item"
    ):
        trial_metrics([i for i in items if i.kind != "prompt_opened"], TRUTH, cell_m=1.0)
    with pytest.raises(EventLogError, match="never says the mode"):
        trial_metrics([i for i in items if i.kind == "victim_tagged"], TRUTH, cell_m=1.0)


def test_a_damaged_item_is_refused_naming_its_seq_and_field() -> None:
    items = semi_auto_trial().items
    no_result = damaged(items, "move_finished", data={"action": "forward", "by": "controller"})
    with pytest.raises(EventLogError, match=r"seq 6 \(move_finished\).*no field 'data.result'"):
        trial_metrics(no_result, TRUTH, cell_m=1.0)
    with pytest.raises(EventLogError, match=r"seq 2 \(state\): field 'estop' is 'no', not bool"):
        trial_metrics(damaged(items, "state", estop="no"), TRUTH, cell_m=1.0)
    with pytest.raises(EventLogError, match=r"seq 4 \(map_changed\), cell 0: 'lava' is no cell"):
        trial_metrics(damaged(items, "map_changed", cells=[[1, 1, "lava"]]), TRUTH, cell_m=1.0)
    with pytest.raises(EventLogError, match=r"seq 11 \(victim_tagged\).*not a cell \[x, y\]"):
        trial_metrics(
            damaged(items, "victim_tagged", data={"cell": [1], "p": 1.0, "by_operator": True}),
            TRUTH,
            cell_m=1.0,
        )
    with pytest.raises(EventLogError, match=r"initial map, cell 0: \[1\] is not"):
        trial_metrics(items, TRUTH, cell_m=1.0, initial_cells=[[1]])


def test_bad_settings_are_refused() -> None:
    items = semi_auto_trial().items
    with pytest.raises(ValueError, match="cell_m"):
        trial_metrics(items, TRUTH, cell_m=0.0)
    with pytest.raises(ValueError, match="tolerance_cells"):
        trial_metrics(items, TRUTH, cell_m=1.0, tolerance_cells=-1)


def test_the_trial_clock_runs_from_start_to_end_not_from_the_session() -> None:
    log = started()
    log.map(1.0, (1, 1, "open_visited"))  # sensed while waiting for Start: it counts
    log.event(30.0, "trial_started", by=OP, mode="semi_auto", time_limit_s=None)
    log.move(31.0, "forward", "done", by="controller")
    summary = {
        "elapsed_s": 10.0, "coverage": None, "victims_found": 0, "victims_in_scene": None,
        "tags": 0, "false_tags": None, "collisions": 0, "handovers": 0, "moves": 1,
        "operator_moves": 0, "prompts": 0, "answers": 0,
    }  # fmt: skip
    log.event(40.0, "trial_ended", reason="time_limit", by=None, summary=summary)
    log.move(41.0, "forward", "collided", by="operator")  # after End: not the trial's
    log.event(42.0, "session_ended", reason="reset")
    metrics = trial_metrics(log.items, TRUTH, cell_m=1.0)
    assert metrics.complete and metrics.end_reason == "time_limit"
    assert metrics.total_time_s == 10.0
    assert sum(metrics.driving_time_s.values()) == 10.0  # the 30 s of waiting take none
    assert metrics.measures()["collisions"] == 0
    assert metrics.explored_cells >= 1
