"""Replay equality: a scripted session recorded by the real recorder into a real SQLite
file, then replayed; at five moments the replayed state (pose, mode, control holder,
counts, victims, pending prompt, the belief map, the sensors) is the live one.

The moments are taken with the runtime's lock held, so the loop cannot turn meanwhile:
the state the runtime's own watch published (at ``state_hz``) and ``map_cells()`` read right
after it are what every viewer was shown at that time.
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
import sqlite3
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from robot_bridge.types import Action, SensorFrame
from server.control import Client, Role
from server.deliberation.cells import CellBelief
from server.deliberation.decisions import (
    ActionDecision,
    ExitScene,
    Mode,
    Prompt,
    PromptKind,
    PromptResponse,
    Tag,
)
from server.deliberation.exploration import ExplorationWeights
from server.events import Event, StateSnapshot
from server.recording import Recorder, RecordingError, SessionInfo, SessionNotFoundError
from server.recording.playhead import Playhead
from server.recording.replay import ReplaySource
from server.runtime import Runtime
from tests.server.console_helpers import Console, make_console, run

CROP = np.array([[300.5, 301.25, 305.0], [299.75, 310.5, 304.25]], dtype=np.float32)
SCRIPT = [
    ActionDecision(Action.FORWARD, "explore east"),
    Prompt(1, PromptKind.VICTIM, "warm patch ahead", cell=(3, 1), p=0.625, thermal_crop=CROP),
    ActionDecision(Action.ROTATE_RIGHT, "face south"),
    Prompt(2, PromptKind.DIRECTION, "two regions are worth the same"),
    ActionDecision(Action.ROTATE_LEFT, "face east again"),
    Prompt(3, PromptKind.TAKEOVER, "stuck: two moves failed"),
    Tag((4, 3), 0.875),
    ExitScene("all explored"),
]


@dataclass(frozen=True, eq=False)
class Moment:
    """What was live at one moment: the state then published, and what the runtime held."""

    name: str
    seq: int
    time: float
    snapshot: StateSnapshot
    cells: tuple[tuple[int, int, int], ...]
    prompt: Prompt | None
    frame: SensorFrame | None


async def until(what: str, check: Callable[[], object], timeout: float = 20.0) -> None:
    """Wait until ``check()`` holds (the timeout only guards against a hang)."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout
    while not check():
        assert loop.time() < deadline, f"never: {what}"
        await asyncio.sleep(0.005)


async def moment(name: str, runtime: Runtime, heard: list[Event]) -> Moment:
    """The live state at the next ``state`` the watch publishes, the loop held still."""
    async with runtime.lock:
        since = runtime.bus.seq
        await until(
            "a state from the watch",
            lambda: any(e.seq > since and e.kind == "state" for e in heard),
        )
        published = next(e for e in heard if e.seq > since and e.kind == "state")
        assert runtime.bus.seq == published.seq, "something else was published meanwhile"
        return Moment(
            name,
            published.seq,
            published.time,
            as_shown(published.body),
            runtime.map_cells(),
            runtime.open_prompt,
            runtime.state.frame,
        )


def as_shown(body: object) -> StateSnapshot:
    """The published state as the wire shows it: the trial clock to the millisecond."""
    assert isinstance(body, StateSnapshot)
    if body.trial is None:
        return body
    trial = dataclasses.replace(body.trial, elapsed_s=round(body.trial.elapsed_s, 3))
    return dataclasses.replace(body, trial=trial)


def record_session(path: Path) -> tuple[Console, list[Moment]]:
    """The scripted session, recorded into ``path``, and five moments of it."""
    console = make_console(mode=Mode.SEMI_AUTO, script=SCRIPT)
    runtime = console.runtime
    heard: list[Event] = []
    runtime.bus.listeners.append(heard.append)
    spec = runtime.map_spec

    def describe() -> SessionInfo:
        cells = tuple(c for c in runtime.map_cells() if c[2] != CellBelief.UNKNOWN)
        return SessionInfo(spec.width, spec.height, spec.cell_m, cells=cells)

    # Every frame's images stored, so the replayed sensors can be held against the live ones.
    recorder = Recorder.open(path, describe=describe, images_hz=1000.0)
    moments: list[Moment] = []

    async def main() -> None:
        runtime.add_recorder(recorder)
        await runtime.start()
        operator = runtime.connect("tester", Role.OPERATOR, keepalive=False)
        await runtime.commands.take_control(operator)

        async def answer(prompt_id: int, response: PromptResponse) -> None:
            await runtime.commands.answer(operator, prompt_id, response)

        def asks(prompt_id: int) -> Callable[[], bool]:
            return lambda: runtime.open_prompt is not None and runtime.open_prompt.id == prompt_id

        await until("prompt 1", asks(1))
        moments.append(await moment("victim prompt open after a move", runtime, heard))
        await answer(1, PromptResponse.TAG)
        await until("prompt 2", asks(2))
        await runtime.commands.set_weights(operator, ExplorationWeights(2.0, 3.0, 0.5))
        moments.append(await moment("direction prompt, a victim tagged", runtime, heard))
        await answer(2, PromptResponse.E)
        await until("prompt 3", asks(3))
        moments.append(await moment("takeover prompt", runtime, heard))
        await answer(3, PromptResponse.TAKE_CONTROL)
        moves = runtime.counts["operator_moves"]
        await drive(runtime, operator, Action.ROTATE_LEFT)
        await until("the operator's step", lambda: runtime.counts["operator_moves"] > moves)
        await runtime.commands.hand_back(operator)  # a take-over lasts until then
        await until("the robot to drive itself again", lambda: runtime.snapshot().done)
        moments.append(await moment("the session over", runtime, heard))
        await runtime.commands.set_mode(operator, Mode.TELEOP)
        await runtime.commands.release_control(operator)
        moments.append(await moment("teleop, control released", runtime, heard))
        await runtime.close()

    run(main())
    return console, moments


async def drive(runtime: Runtime, operator: Client, action: Action) -> None:
    await runtime.commands.teleop(operator, action)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Console, list[Moment]]:
    path = tmp_path_factory.mktemp("replay") / "console.sqlite"
    console, moments = record_session(path)
    return path, console, moments


def test_the_replayed_state_at_five_moments_is_the_live_one(
    recorded: tuple[Path, Console, list[Moment]],
) -> None:
    path, _, moments = recorded
    assert len(moments) == 5
    source = ReplaySource.open(path, 1)
    try:
        assert source.session.status == "ended"
        for live in moments:
            state = source.state_at(live.time - source.start_time)
            assert state.seq == live.seq, live.name
            assert state.snapshot == live.snapshot, live.name  # pose, mode, holder, counts …
            assert state.cells == live.cells, live.name
            if live.prompt is None:
                assert state.prompt is None, live.name
            else:
                assert state.prompt is not None, live.name
                shown, asked = state.prompt, live.prompt
                assert (shown.id, shown.kind, shown.reason, shown.cell, shown.p) == (
                    asked.id,
                    asked.kind,
                    asked.reason,
                    asked.cell,
                    asked.p,
                ), live.name
                if asked.thermal_crop is None:
                    assert shown.thermal_crop is None
                else:
                    assert np.array_equal(shown.thermal_crop, asked.thermal_crop), live.name
            assert live.frame is not None and state.frame is not None
            assert state.frame.pose == live.frame.pose, live.name
            assert state.frame.time == live.frame.time, live.name
            ir = [v if math.isfinite(v) else -1.0 for v in live.frame.ir_mm]
            shown_ir = [v if math.isfinite(v) else -1.0 for v in state.frame.ir_mm]
            assert np.allclose(shown_ir, ir, atol=0.05), live.name  # stored to 0.1 mm
            depth = np.nan_to_num(live.frame.depth_mm, nan=0.0)
            assert np.allclose(state.frame.depth_mm, depth, atol=0.5), live.name  # in mm
            assert np.allclose(state.frame.thermal_k, live.frame.thermal_k, atol=0.005)
    finally:
        source.close()


def test_the_moments_differ_so_the_comparison_means_something(
    recorded: tuple[Path, Console, list[Moment]],
) -> None:
    _, _, moments = recorded
    by_name = {m.name: m.snapshot for m in moments}
    assert [m.prompt.id if m.prompt else None for m in moments] == [1, 2, 3, None, None]
    assert by_name["victim prompt open after a move"].victims == ()
    assert by_name["direction prompt, a victim tagged"].victims == ((3, 1),)
    assert by_name["the session over"].done
    assert by_name["the session over"].victims == ((3, 1), (4, 3))
    assert by_name["teleop, control released"].holder is None
    assert by_name["teleop, control released"].mode is Mode.TELEOP
    assert by_name["the session over"].mode is Mode.SEMI_AUTO
    holder = by_name["takeover prompt"].holder
    assert holder == "tester"
    assert len({m.cells for m in moments}) >= 3  # the map grew between them


def test_between_the_moments_the_replay_steps_and_plays_every_event_in_order(
    recorded: tuple[Path, Console, list[Moment]],
) -> None:
    path, _, moments = recorded
    source = ReplaySource.open(path, 1)
    try:
        seqs = [item.seq for item in source.items]
        assert seqs == sorted(seqs) and seqs[0] == 1
        replayed = list(source.events_between(-1.0, source.duration))
        assert [e.seq for e in replayed] == seqs
        kinds = [e.kind for e in replayed]
        assert kinds[0] == "session_started" and kinds[-1] == "session_ended"
        # Stepping stops at every event that is not telemetry, and at nothing else.
        steps, t = [], -1.0
        while (t_next := source.next_step(t)) is not None:
            steps.append(source.seq_at(t_next))
            t = t_next
        stops = [e for e in replayed if e.kind not in ("frame", "video", "state")]
        # Events of one instant are one step, shown as of the last of them (an autostarted
        # trial starts at its session's instant).
        expected = [
            e.seq
            for e, after in zip(stops, [*stops[1:], None], strict=True)
            if after is None or after.time != e.time
        ]
        assert steps == expected
        assert source.previous_step(t) == source.time_of(expected[-2])
        # Seeking backwards gives what seeking there first gave.
        late, early = moments[-1], moments[0]
        first = source.state_at(early.time - source.start_time)
        source.state_at(late.time - source.start_time)
        again = source.state_at(early.time - source.start_time)
        assert again.snapshot == first.snapshot and again.cells == first.cells
        assert len(again.points) == len(first.points) > 0
        assert again.weights is None
        weighted = source.state_at(moments[1].time - source.start_time)
        assert weighted.weights == (2.0, 3.0, 0.5)
        assert len(weighted.trail) >= 2
    finally:
        source.close()


def test_images_are_sampled_so_a_frame_shows_the_last_ones_stored(tmp_path: Path) -> None:
    path = tmp_path / "sampled.sqlite"
    console = make_console(mode=Mode.SEMI_AUTO, script=SCRIPT[:1])
    runtime = console.runtime
    spec = runtime.map_spec
    recorder = Recorder.open(
        path, describe=lambda: SessionInfo(spec.width, spec.height, spec.cell_m), images_hz=0.001
    )

    frames: list[Event] = []
    runtime.bus.listeners.append(lambda e: frames.append(e) if e.kind == "frame" else None)

    async def main() -> None:
        runtime.add_recorder(recorder)
        await runtime.start()
        # The first look, the look after the move, then one every idle_s standing still.
        await until("three frames", lambda: len(frames) >= 3)
        await runtime.close()

    run(main())
    source = ReplaySource.open(path, 1)
    try:
        assert len(source.index.frames) >= 3
        first, last = source.frame(source.index.frames[0]), source.frame(source.index.frames[-1])
        assert first.pose != last.pose
        # The first frame's images are the only ones stored: the last frame shows them.
        assert source.store.blob_seqs(1) == [source.items[source.index.frames[0]].seq]
        assert np.array_equal(first.thermal_k, last.thermal_k)
        assert np.array_equal(first.depth_mm, last.depth_mm)
    finally:
        source.close()


def test_the_playhead_plays_pauses_changes_speed_and_seeks_on_its_clock() -> None:
    now = [100.0]
    head = Playhead(60.0, clock=lambda: now[0])
    assert head.position == 0.0 and not head.playing
    head.play()
    now[0] += 4.0
    assert head.position == 4.0
    head.set_speed(8.0)
    now[0] += 2.0
    assert head.position == 20.0
    head.pause()
    now[0] += 10.0
    assert head.position == 20.0 and not head.playing
    assert head.seek(-5.0) == 0.0
    assert head.seek(75.0) == 60.0
    head.set_speed(0.5)
    head.seek(10.0)
    head.play()
    now[0] += 4.0
    assert head.position == 12.0
    now[0] += 1000.0
    assert head.position == 60.0 and not head.playing  # stops at the end
    for bad in (0.25, 16.0):
        with pytest.raises(ValueError, match=r"between 0\.5 and 8"):
            head.set_speed(bad)
    with pytest.raises(ValueError, match="finite"):
        head.seek(float("nan"))


def test_an_unknown_session_or_a_file_that_is_no_database_is_a_clear_error(
    recorded: tuple[Path, Console, list[Moment]], tmp_path: Path
) -> None:
    path, _, _ = recorded
    with pytest.raises(SessionNotFoundError, match=f"{path}: no session 99; .*sessions list"):
        ReplaySource.open(path, 99)
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"this is not a database at all" * 100)
    with pytest.raises(RecordingError, match=f"{junk}: not an SQLite database"):
        ReplaySource.open(junk, 1)
    with pytest.raises(RecordingError, match="no such database"):
        ReplaySource.open(tmp_path / "missing.sqlite", 1)


def test_an_item_that_cannot_be_read_back_names_the_file_session_and_item(
    recorded: tuple[Path, Console, list[Moment]], tmp_path: Path
) -> None:
    path, _, _ = recorded
    copy = tmp_path / "changed.sqlite"
    copy.write_bytes(path.read_bytes())
    with sqlite3.connect(copy) as connection:
        seq = connection.execute(
            "SELECT seq FROM items WHERE kind = 'prompt_closed' ORDER BY seq LIMIT 1"
        ).fetchone()[0]
        connection.execute(
            'UPDATE items SET payload = \'{"type": "prompt_closed"}\' WHERE seq = ?', (seq,)
        )
    connection.close()
    with pytest.raises(RecordingError, match=rf"session 1, item {seq} \(prompt_closed\)"):
        ReplaySource.open(copy, 1)
