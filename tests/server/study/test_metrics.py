"""Every trial metric on a hand-made event log: the log is written out item by item in the
recorder's format (each payload checked against the wire protocol's models and the event
bodies' fields, so the log is one the console could have recorded), and each expected figure
is worked out by hand in the comments beside it."""

from __future__ import annotations

import dataclasses
import json
from typing import Any

import pytest

import server.trial_events  # noqa: F401  (the trial events' bodies: BODIES knows them)
from server.api.protocol import SERVER_MESSAGE
from server.events import EventBody
from server.recording import StoredItem
from server.study.metrics import (
    MEASURES,
    GroundTruth,
    Handover,
    TrialMetrics,
    trial_metrics,
)

OP = "op#1 (operator)"
BODIES = {body.kind: body for body in EventBody.__subclasses__()}


class HandLog:
    """An event log written by hand: each call appends one item (the next seq) with the
    payload the recorder stores for it (``server.recording.rows.item_of``)."""

    def __init__(self) -> None:
        self.items: list[StoredItem] = []

    def _add(self, kind: str, time: float, payload: dict[str, Any]) -> None:
        seq = len(self.items) + 1
        payload = {"seq": seq, **payload} if kind != "frame" else payload
        payload = json.loads(json.dumps(payload))  # as stored: JSON text, read back
        if kind != "frame":
            SERVER_MESSAGE.validate_json(json.dumps(payload))  # what a client could get
        self.items.append(StoredItem(seq, kind, time, 1.7e9 + time, None, payload))

    def event(self, time: float, kind: str, **data: Any) -> None:
        fields = {f.name for f in dataclasses.fields(BODIES[kind])}
        assert set(data) == fields, (kind, set(data) ^ fields)
        self._add(kind, time, {"type": "event", "time": time, "kind": kind, "data": data})

    def state(self, time: float, **changed: Any) -> None:
        payload: dict[str, Any] = {
            "type": "state",
            "time": time,
            "pose": {"x": 1, "y": 1, "heading": "E"},
            "mode": "semi_auto",
            "control": {"holder": OP, "role": "operator", "you": False},
            "estop": False,
            "link": {"driver": "sim", "state": "connected"},
            "coverage": 0.0,
            "victims": [],
            "counts": {},
            "moving": False,
            "operator_driving": False,
            "done": False,
            "pending_prompt": None,
            "last_command_id": None,
            "utilities": None,
            "direction": None,
            "faults": [],
            "waiting_for_operator": None,
        }
        assert set(changed) <= set(payload), set(changed) - set(payload)
        self._add("state", time, payload | changed)

    def map(self, time: float, *cells: tuple[int, int, str], full: bool = False) -> None:
        self._add(
            "map_changed",
            time,
            {"type": "map_update", "width": 7, "height": 4, "full": full, "cells": cells},
        )

    def prompt(self, time: float, prompt_id: int, kind: str, reason: str, **more: Any) -> None:
        options = {
            "victim": ["tag", "reject"],
            "direction": ["N", "E", "S", "W"],
            "takeover": ["take_control", "reject"],
        }[kind]
        payload = {"cell": None, "p": None, "thermal_crop": None} | more
        self._add(
            "prompt_opened",
            time,
            {"type": "prompt", "prompt_id": prompt_id, "kind": kind, "reason": reason}
            | payload
            | {"options": options},
        )

    def closed(self, time: float, prompt_id: int, response: str | None, by: str = OP) -> None:
        reason = "answered" if response is not None else "withdrawn by the controller"
        self._add(
            "prompt_closed",
            time,
            {
                "type": "prompt_closed",
                "prompt_id": prompt_id,
                "response": response,
                "by": by,
                "reason": reason,
            },
        )

    def move(self, time: float, action: str, result: str, by: str = "controller") -> None:
        pose = {"x": 1, "y": 1, "heading": "E"}
        self.event(
            time, "move_finished", action=action, result=result, by=by, pose=pose, command_id=None
        )
        if result in ("collided", "fell"):
            self.event(time, "collision", action=action, result=result, by=by, pose=pose)

    def frame(self, time: float) -> None:
        self._add(
            "frame",
            time,
            {
                "time": time,
                "pose": {"x": 5, "y": 1, "heading": "E"},
                "ir_mm": [300.0, None],
                "odometry": None,
                "moving": False,
                "estop": False,
                "battery_mv": 12000,
            },
        )


# The scene, by hand: victims at (4,0), (2,2) and (6,1); five reachable cells in row 1 and
# twelve border cells around them: 17 cells to explore.
TRUTH = GroundTruth(
    victims=frozenset({(4, 0), (2, 2), (6, 1)}),
    reachable=frozenset({(1, 1), (2, 1), (3, 1), (4, 1), (5, 1)}),
    border=frozenset(
        {(x, 0) for x in range(1, 6)} | {(0, 1), (6, 1)} | {(x, 2) for x in range(1, 6)}
    ),
)


def semi_auto_trial() -> HandLog:
    """A semi-autonomous trial of 32 s (console clock 100 → 132)."""
    log = HandLog()
    log.event(100.0, "session_started", scene="hand", start=0, mode="semi_auto", driver="sim")
    log.state(100.0)
    log.event(100.5, "control_changed", holder=OP, role="operator", previous=None, reason="taken")
    log.map(101.0, (1, 1, "open_visited"), (2, 1, "open_unvisited"), (1, 0, "unknown_obstacle"))
    log.event(101.0, "decision", decision="action", detail="forward", reason="explore")
    log.move(102.0, "forward", "done")
    log.map(
        102.1,
        (2, 1, "open_visited"),
        (3, 1, "climbable_unvisited"),
        (2, 0, "non_climbable"),
        (2, 2, "unknown_obstacle"),
    )
    log.prompt(103.0, 1, "victim", "a warm shape", cell=(2, 2), p=0.6)
    log.state(104.5, pending_prompt=1)
    log.closed(105.0, 1, "tag")  # the operator tags (2,2): a true victim, found at 5.0 s
    log.event(105.0, "victim_tagged", cell=(2, 2), p=0.6, by_operator=True)  # its tag
    log.event(106.0, "victim_tagged", cell=(2, 0), p=0.7, by_operator=False)  # a false tag
    log.move(107.0, "forward", "collided")
    log.prompt(108.0, 2, "takeover", "stuck on rubble")
    log.closed(111.0, 2, "take_control")
    log.state(111.5, operator_driving=True)
    log.event(
        112.0,
        "command_dropped",
        client=OP,
        action="forward",
        command_id=7,
        reason="superseded by a newer command",
    )
    log.move(113.0, "forward", "done", by="operator")
    log.map(
        113.2,
        (3, 1, "climbable_visited"),
        (4, 1, "open_unvisited"),
        (4, 0, "non_climbable"),
        (3, 0, "unknown_obstacle"),
    )
    log.state(114.0)  # the operator's move went through: control is back with the robot
    log.event(115.0, "estop_changed", latched=True, by=OP)
    log.event(117.0, "estop_changed", latched=False, by=OP)
    log.state(117.5, coverage=0.25)
    log.move(118.0, "backward", "done")
    log.move(118.5, "rotate_left", "done")
    log.move(119.0, "forward", "blocked")
    log.event(120.0, "mode_changed", mode="teleop", previous="semi_auto", by=OP)
    log.move(121.0, "forward", "stuck", by="operator")
    log.event(121.5, "deadman_stop", reason="silent", client=OP, detail="not heard for 600 ms")
    log.move(122.0, "forward", "done", by="operator")
    log.map(
        122.2,
        (4, 1, "open_visited"),
        (5, 1, "open_unvisited"),
        (5, 0, "non_climbable"),
        (4, 2, "unknown_obstacle"),
    )
    log.event(122.5, "victim_tagged", cell=(4, 0), p=1.0, by_operator=True)  # found at 22.5 s
    log.event(123.0, "victim_tagged", cell=(4, 0), p=0.9, by_operator=False)  # again
    log.move(123.5, "forward", "fell", by="operator")
    log.event(124.0, "mode_changed", mode="semi_auto", previous="teleop", by=OP)
    log.prompt(125.0, 3, "direction", "which way?")
    log.closed(126.0, 3, None, by="runtime")  # withdrawn: no response time
    log.event(127.0, "robot_fault", code="MOTOR", text="motor current", latched=True)
    log.event(129.0, "fault_acknowledged", codes=["MOTOR"], by=OP)
    log.prompt(130.0, 4, "victim", "warm?", cell=(5, 2), p=0.5)  # never answered
    log.frame(131.0)
    log.event(132.0, "session_ended", reason="the experimenter ended the trial")
    log.state(133.0, coverage=0.99, done=True)  # after the end: not part of the trial
    log.event(133.5, "session_ended", reason="shutdown")
    return log


@pytest.fixture(scope="module")
def metrics() -> TrialMetrics:
    return trial_metrics(semi_auto_trial().items, TRUTH, cell_m=0.5)


def test_victims_found_false_duplicate_and_missed(metrics: TrialMetrics) -> None:
    # (2,2) by answering its prompt, (4,0) by a tag event; (2,0) is no victim; (4,0) twice.
    m = metrics.measures()
    assert (m["victims_found"], m["false_tags"], m["duplicate_tags"]) == (2, 1, 1)
    assert m["victims_missed"] == 1 and metrics.missed_victims == ((6, 1),)
    assert [(t.cell, t.via, t.verdict, t.by_operator) for t in metrics.tags] == [
        ((2, 2), "prompt", "victim", True),
        ((2, 0), "event", "false", False),
        ((4, 0), "event", "victim", True),
        ((4, 0), "event", "duplicate", False),
    ]


def test_time_to_each_victim_from_the_trial_start(metrics: TrialMetrics) -> None:
    # (2,2) tagged at 105.0, (4,0) at 122.5; the trial started at 100.0.
    assert metrics.time_to_victim_s == {(2, 2): 5.0, (4, 0): 22.5}
    m = metrics.measures()
    assert m["time_to_first_victim_s"] == 5.0
    assert m["mean_time_to_victim_s"] == pytest.approx((5.0 + 22.5) / 2)


def test_explored_share_from_the_map_deltas_and_the_tags(metrics: TrialMetrics) -> None:
    # Visited reachable cells: (1,1), (2,1), (3,1), (4,1) — (5,1) only seen, not visited.
    # Classified border cells: (2,0) (non_climbable, then tagged), (4,0), (5,0) (depth),
    # and (2,2), an unknown obstacle until its tag marked it a victim. (1,0), (3,0) and
    # (4,2) are unknown obstacles, (6,1) and the rest of row 2 never seen: 4 + 4 of 17.
    assert (metrics.explored_cells, metrics.explorable_cells) == (8, 17)
    assert metrics.measures()["explored_percent"] == pytest.approx(100 * 8 / 17)
    # The console's own figure, from the last state of the trial (not the one after its end).
    assert metrics.explored_percent_reported == 25.0


def test_collisions_by_kind_and_by_mover(metrics: TrialMetrics) -> None:
    # collided at 107.0 (the robot's), fell at 123.5 (the operator's); blocked and stuck
    # moves are no collisions.
    assert metrics.collisions == {"collided": 1, "fell": 1}
    assert metrics.collisions_by_mover == {"controller": 1, "operator": 1}
    m = metrics.measures()
    assert (m["collisions"], m["collisions_collided"], m["collisions_fell"]) == (2, 1, 1)


def test_total_time_ends_at_the_first_session_end(metrics: TrialMetrics) -> None:
    assert metrics.measures()["total_time_s"] == 32.0  # 100.0 → 132.0
    assert metrics.complete and metrics.end_reason == "the experimenter ended the trial"


def test_handovers_with_their_reasons_and_durations(metrics: TrialMetrics) -> None:
    # The takeover: answered at 111.0, control back in the state at 114.0 (3 s). Teleop
    # mode from 120.0 to 124.0 (4 s).
    assert metrics.handovers == (
        Handover("takeover", "stuck on rubble", 11.0, 14.0, "control_back"),
        Handover("mode", f"mode set to teleop by {OP}", 20.0, 24.0, "mode_changed"),
    )
    m = metrics.measures()
    assert (m["handovers"], m["handover_time_s"]) == (2, 7.0)
    (change,) = metrics.control_changes
    assert (change.time_s, change.holder, change.previous, change.reason) == (
        0.5,
        OP,
        None,
        "taken",
    )


def test_prompt_response_times_by_kind(metrics: TrialMetrics) -> None:
    # victim: 103.0 → 105.0 (2 s); takeover: 108.0 → 111.0 (3 s); the direction prompt was
    # withdrawn and the last victim prompt never answered: no response time for either.
    outcomes = [(p.prompt_id, p.kind, p.outcome, p.response_time_s) for p in metrics.prompts]
    assert outcomes == [
        (1, "victim", "answered", 2.0),
        (2, "takeover", "answered", 3.0),
        (3, "direction", "withdrawn", None),
        (4, "victim", "open", None),
    ]
    m = metrics.measures()
    assert m["prompts"] == 4
    assert m["prompt_response_mean_s"] == 2.5
    assert m["prompt_response_mean_s_victim"] == 2.0
    assert m["prompt_response_mean_s_takeover"] == 3.0
    assert m["prompt_response_mean_s_direction"] is None


def test_teleop_commands_moves_and_drops(metrics: TrialMetrics) -> None:
    # The operator's moves: done (113.0), stuck (121.0), done (122.0), fell (123.5); one
    # command dropped (112.0); one deadman stop.
    assert metrics.operator_moves_by_result == {"done": 2, "stuck": 1, "fell": 1}
    m = metrics.measures()
    assert (m["operator_moves"], m["commands_dropped"], m["teleop_commands"]) == (4, 1, 5)
    assert metrics.deadman_stops == 1


def test_distance_driven_in_cells_and_metres(metrics: TrialMetrics) -> None:
    # Robot: forward done (102.0), backward done (118.0); operator: forward done (113.0,
    # 122.0). Turns, blocked, collided, stuck and fell moves cover no distance.
    assert metrics.distance_cells_by_mover == {"controller": 2, "operator": 2}
    m = metrics.measures()
    assert (m["distance_cells"], m["distance_m"]) == (4, 2.0)  # cells of 0.5 m


def test_time_in_each_driving_state(metrics: TrialMetrics) -> None:
    # waiting: prompts 103–105, 108–111, 125–126, 130–132 and the fault 127–129 (10 s);
    # operator: the takeover 111–114 and teleop 120–124 (7 s); e-stop 115–117 (2 s);
    # the robot the rest: 100–103, 105–108, 114–115, 117–120, 124–125, 126–127, 129–130.
    assert metrics.driving_time_s == pytest.approx(
        {
            "robot_driving": 13.0,
            "operator_driving": 7.0,
            "estopped": 2.0,
            "waiting_for_operator": 10.0,
        }
    )
    assert sum(metrics.driving_time_s.values()) == pytest.approx(metrics.total_time_s)


def test_the_counts_the_runtime_keeps_too(metrics: TrialMetrics) -> None:
    # 9 moves (4 the operator's), 2 collisions, 4 prompts, 2 answers, 4 tag events (one of
    # them the answered prompt's).
    assert metrics.counts == {
        "moves": 9,
        "operator_moves": 4,
        "collisions": 2,
        "prompts": 4,
        "answers": 2,
        "tags": 4,
        "deadman_stops": 1,
        "dropped_commands": 1,
    }


def test_every_measure_is_defined_and_the_record_is_json(metrics: TrialMetrics) -> None:
    measures = metrics.measures()
    assert list(measures) == [m.name for m in MEASURES]
    assert all(m.unit and m.definition for m in MEASURES)
    as_json = json.loads(json.dumps(metrics.as_dict(), allow_nan=False))
    assert as_json["measures"] == measures
    assert as_json["time_to_victim_s"] == [[[2, 2], 5.0], [[4, 0], 22.5]]
