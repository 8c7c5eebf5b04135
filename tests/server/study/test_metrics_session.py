"""The trial metrics of a real session: a scripted semi-autonomous run through the real
runtime (the simulator, the bus, prompts answered and a takeover driven by an operator),
recorded by the real recorder into SQLite and read back; what the metrics count from the log
must agree with what the runtime counted as it ran."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

import pytest

import sim
from robot_bridge.types import Action, MoveResult
from server.control import Role
from server.deliberation.decisions import (
    ActionDecision,
    ExitScene,
    Mode,
    Prompt,
    PromptKind,
    PromptResponse,
    Tag,
)
from server.recording import Recorder, SessionInfo, SessionStore, open_for_reading
from server.study.metrics import GroundTruth, TrialMetrics, session_metrics
from tests.server.console_helpers import Console, make_console, run

# Start (1,1) facing east: open, climbable rubble at (3,1), a victim at (5,1), a drop at (2,2).
SCENE = """\
# scene: trial
# start: 1 1 E
#######
#..c.V#
#.D#..#
#.....#
#######
"""


def scripted_trial(path: Path) -> tuple[Console, dict[str, Any]]:
    """Run the trial, recording it into ``path``; the console and what the runtime knew."""
    scene = sim.parse_scene(SCENE)
    console = make_console(
        mode=Mode.SEMI_AUTO,
        scene=scene,
        script=[
            ActionDecision(Action.FORWARD, "east"),
            Prompt(1, PromptKind.TAKEOVER, "unsure of the rubble ahead"),
            ActionDecision(Action.FORWARD, "east"),
            Prompt(2, PromptKind.VICTIM, "a warm shape", cell=(5, 1), p=0.6),
            ActionDecision(Action.FORWARD, "into the victim's cell"),  # collides
            Prompt(3, PromptKind.DIRECTION, "which way?"),
            Tag((5, 3), 0.8),  # no victim there
            ExitScene("done"),
        ],
    )
    seen: dict[str, Any] = {}

    async def main() -> None:
        runtime = console.runtime
        describe = lambda: SessionInfo(map_width=7, map_height=5, cell_m=scene.cell_m)  # noqa: E731
        runtime.add_recorder(Recorder.open(path, describe=describe))
        await runtime.start()
        operator = runtime.connect("op", Role.OPERATOR, keepalive=False)
        await runtime.commands.take_control(operator)
        answers = {
            PromptKind.TAKEOVER: PromptResponse.TAKE_CONTROL,
            PromptKind.VICTIM: PromptResponse.TAG,
            PromptKind.DIRECTION: PromptResponse.S,
        }
        for _ in range(1000):
            prompt = runtime.open_prompt
            if prompt is not None:
                await asyncio.sleep(0.02)  # a response time the log must show
                await runtime.commands.answer(operator, prompt.id, answers[prompt.kind])
                if prompt.kind is PromptKind.TAKEOVER:
                    await runtime.commands.teleop(operator, Action.FORWARD)
            if runtime.snapshot().takeover_resolved:  # the step went through: hand back
                await runtime.commands.hand_back(operator)
            if runtime.snapshot().done:
                break
            await asyncio.sleep(0.005)
        snapshot = runtime.snapshot()
        assert snapshot.done, "the scripted trial did not end"
        seen.update(counts=dict(runtime.counts), victims=snapshot.victims)
        seen.update(coverage=snapshot.coverage)
        await runtime.close()

    run(main())
    return console, seen


def test_the_metrics_of_a_recorded_session_agree_with_the_runtime(tmp_path: Path) -> None:
    path = tmp_path / "study.sqlite"
    console, seen = scripted_trial(path)
    truth = GroundTruth.from_scene(console.scene)
    with open_for_reading(path) as connection:
        store = SessionStore(path, connection)
        (session,) = store.sessions()
        metrics: TrialMetrics = session_metrics(store, session.id, truth)

    # Every count the runtime keeps, counted again from the log.
    assert metrics.counts == seen["counts"]
    assert seen["counts"]["collisions"] == 1 and seen["counts"]["answers"] == 3
    assert seen["counts"]["tags"] == 2  # the answered prompt's tag is a tag like the robot's
    assert [t.via for t in metrics.tags] == ["prompt", "event"]
    # The tags the console shows: the prompt's (5,1) and the robot's (5,3).
    assert {t.cell for t in metrics.tags} == set(seen["victims"]) == {(5, 1), (5, 3)}
    m = metrics.measures()
    assert (m["victims_found"], m["false_tags"], m["victims_missed"]) == (1, 1, 0)
    # The explored share recomputed from the map deltas is the console's own coverage.
    assert m["explored_percent"] == metrics.explored_percent_reported
    assert m["explored_percent"] == 100.0 * seen["coverage"]
    # The distance: the simulator's own record of its moves that went through.
    driven = [
        (a, r)
        for _, a, r in console.driver.moves
        if a in (Action.FORWARD, Action.BACKWARD) and r is MoveResult.DONE
    ]
    assert m["distance_cells"] == len(driven) == 3
    assert m["distance_m"] == 3 * console.scene.cell_m
    assert m["operator_moves"] == 1 and metrics.distance_cells_by_mover["operator"] == 1
    # One takeover, from the answer until the state that shows the robot driving again.
    (handover,) = metrics.handovers
    assert handover.kind == "takeover" and handover.reason == "unsure of the rubble ahead"
    assert handover.duration_s > 0
    # Each prompt waited at least the 20 ms before its answer.
    assert [p.kind for p in metrics.prompts] == ["takeover", "victim", "direction"]
    assert all(p.response_time_s is not None and p.response_time_s >= 0.02 for p in metrics.prompts)
    assert metrics.driving_time_s["waiting_for_operator"] >= 0.06
    assert metrics.complete and metrics.end_reason == "robot_done"  # the trial_ended's
    assert sum(metrics.driving_time_s.values()) == pytest.approx(m["total_time_s"])
