"""The study runner on the console's real runtime (``server.app.build`` on the simulator, the
real recorder into a real SQLite file): a trial starts in its condition's mode and weights
in exactly the scene planned (its victims moved), linked to the session the recorder wrote;
End and Abort stop it and end that session; the time limit ends it; a scene switched by
hand interrupts it; and a refused start (a trial running, the e-stop latched) changes
neither the database nor the console."""

from __future__ import annotations

import asyncio
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from contextlib import asynccontextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from server.app import build
from server.control import Client, Role
from server.deliberation.decisions import Mode, PromptKind
from server.errors import ConsoleError
from server.recording import SessionStore, open_for_reading
from server.robots import load_scene
from server.runtime import Runtime
from server.study import load_study, plan_slot, victim_layouts
from server.study.records import TrialStateError
from server.study.runner import StudyRunner
from server.study.store import StudyStore
from tests.server.console_helpers import run, settings
from tests.server.study.conftest import PAPER, study_rows

STUDY = "paper-2014"

SHORT = """\
format = 1
name = "short"
seed = 7
participants = 2
scenes = ["A"]

[relocation]
enabled = true

[conditions.teleop]
time_limit_s = 0.5

[conditions.semi_auto]
time_limit_s = 0.5
"""
"""Two trials of half a second each: the time limit, not the experimenter, ends them."""


@dataclass
class Live:
    runtime: Runtime
    runner: StudyRunner
    store: StudyStore
    database: Path
    experimenter: Client

    async def press_start(self) -> None:
        """Start the console's trial, as the operator or the experimenter would."""
        await self.runtime.trials.start(self.experimenter)

    def sessions(self) -> list[Any]:
        with open_for_reading(self.database) as connection:
            return SessionStore(self.database, connection).sessions()


@asynccontextmanager
async def live(tmp_path: Path, robot: str = "sim://A?speed=20") -> AsyncIterator[Live]:
    """The console on ``robot`` (teleop, the frontier brain) recording into a fresh file."""
    database = tmp_path / "console.sqlite"
    app = build(settings(robot=robot, database=database, mode="teleop", brain="frontier"))
    assert app.recorder is not None
    runtime = app.runtime()
    await runtime.start()
    store = StudyStore(database)
    runner = StudyRunner(store, runtime, app.recorder)
    experimenter = Client(name="study page", role=Role.EXPERIMENTER, keepalive=False)
    try:
        yield Live(runtime, runner, store, database, experimenter)
    finally:
        await runner.close()
        await runtime.close()


async def until(what: str, check: Callable[[], Awaitable[Any]], timeout: float = 20.0) -> Any:
    """Poll ``check()`` until it returns something true (the console works meanwhile)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        found = await check()
        if found:
            return found
        await asyncio.sleep(0.05)
    raise AssertionError(f"{what}: not within {timeout} s")


def test_a_trial_runs_in_its_planned_scene_and_mode_and_end_and_abort_end_its_session(
    tmp_path: Path,
) -> None:
    study = load_study(PAPER)
    plan = plan_slot(study, 0)
    layouts = victim_layouts(study, plan)

    async def main() -> None:
        async with live(tmp_path) as c:
            c.store.load_file(PAPER)
            c.store.enrol(STUDY, "P01")
            practice = await c.runner.start_next(c.experimenter, STUDY, "P01")
            planned = layouts["practice"].scene
            scene = c.runtime.scene
            assert scene is not None and scene.name == planned.name == practice.scene
            assert np.array_equal(scene.grid, planned.grid)  # the victims where planned
            base = load_scene("B")
            assert not np.array_equal(scene.grid, base.grid)  # … not where the file has them
            assert c.runtime.mode is Mode.TELEOP and c.runtime.start_index == practice.start
            sessions = c.sessions()
            linked = next(s for s in sessions if s.id == practice.session_id)
            assert (linked.status, linked.scene, linked.mode) == ("running", planned.name, "teleop")

            ended = await c.runner.end(c.experimenter, STUDY, practice.id, note="ok")
            assert ended.status == "ended"
            linked = next(s for s in c.sessions() if s.id == practice.session_id)
            assert linked.status == "ended" and linked.ended_at is not None
            assert c.runtime.mode is Mode.TELEOP  # nothing drives itself between trials

            first = await c.runner.start_next(c.experimenter, STUDY, "P01")
            condition = study.condition(first.condition)
            assert first.label == "1" and c.runtime.mode is condition.mode
            assert c.runtime.weights == condition.weights
            scene = c.runtime.scene
            assert scene is not None and scene.name == layouts["1"].scene.name == first.scene
            linked = next(s for s in c.sessions() if s.id == first.session_id)
            assert (linked.status, linked.mode) == ("running", condition.mode.value)
            aborted = await c.runner.abort(c.experimenter, STUDY, first.id, note="test")
            assert aborted.status == "aborted" and c.runtime.mode is Mode.TELEOP
            linked = next(s for s in c.sessions() if s.id == first.session_id)
            assert linked.status == "ended"

    run(main())


def test_a_refused_start_changes_neither_the_database_nor_the_console(tmp_path: Path) -> None:
    async def main() -> None:
        async with live(tmp_path) as c:
            c.store.load_file(PAPER)
            c.store.enrol(STUDY, "P01")
            c.store.enrol(STUDY, "P02")
            running = await c.runner.start_next(c.experimenter, STUDY, "P01")

            def console() -> tuple[Any, ...]:
                """The studies' rows, the sessions and what the runtime runs now (the
                recorder goes on writing the running session's items meanwhile)."""
                sessions = [(s.id, s.status) for s in c.sessions()]
                runtime = c.runtime
                return (study_rows(c.database), sessions, runtime.scene, runtime.mode)

            before = console()
            with pytest.raises(TrialStateError, match=r"P01 practice .* is running") as error:
                await c.runner.start_next(c.experimenter, STUDY, "P02")
            assert error.value.code == "trial_running"
            assert console() == before
            await c.runner.end(c.experimenter, STUDY, running.id)

            # The e-stop latched: refused before the mode or the scene is touched.
            await c.runtime.commands.engage_estop(c.experimenter)
            before = console()
            with pytest.raises(ConsoleError, match="e-stop"):
                await c.runner.start_next(c.experimenter, STUDY, "P02")
            assert console() == before
            assert all(t.status == "planned" for t in c.store.trials(STUDY, "P02"))

    run(main())


def test_the_time_limit_ends_a_trial_and_a_scene_switched_by_hand_interrupts_one(
    tmp_path: Path,
) -> None:
    study_file = tmp_path / "short.toml"
    study_file.write_text(SHORT)

    async def main() -> None:
        async with live(tmp_path) as c:
            c.store.load_file(study_file)
            c.store.enrol("short", "P01")
            first = await c.runner.start_next(c.experimenter, "short", "P01")
            await asyncio.sleep(0.7)  # longer than the limit: it runs from Start, not before
            assert c.store.trial("short", first.id).status == "running"
            await c.press_start()

            async def stopped() -> Any:
                """The trial, once it is over and its session too."""
                trial = await asyncio.to_thread(c.store.trial, "short", first.id)
                session = next(s for s in c.sessions() if s.id == first.session_id)
                return trial if session.status != "running" else None

            trial = await until("the time limit to end the trial", stopped)
            assert trial.status == "ended" and "time limit of 0.5 s" in (trial.note or "")
            assert c.runtime.mode is Mode.TELEOP  # set before the session was ended

            second = await c.runner.start_next(c.experimenter, "short", "P01")
            await c.runtime.sessions.select_scene(c.experimenter, load_scene("B"), 0)

            async def interrupted() -> Any:
                trial = await asyncio.to_thread(c.store.trial, "short", second.id)
                return trial if trial.status != "running" else None

            trial = await until("the recorder to end the trial's session", interrupted)
            assert trial.status == "interrupted" and "scene B start 0" in (trial.note or "")
            again = await asyncio.to_thread(c.store.repeat_trial, "short", second.id)
            assert (again.attempt, again.status) == (2, "planned")

    run(main())


POLICY = SHORT.replace('name = "short"', 'name = "policy"').replace(
    "[conditions.semi_auto]\n",
    "[conditions.semi_auto]\nprompts = { ask = ['victim'], stuck_after = 3, tag_above = 0.8 }\n",
)


def test_a_trial_runs_with_its_conditions_prompt_policy_and_end_puts_the_consoles_back(
    tmp_path: Path,
) -> None:
    study_file = tmp_path / "policy.toml"
    study_file.write_text(POLICY)

    async def main() -> None:
        async with live(tmp_path) as c:
            c.store.load_file(study_file)
            c.store.enrol("policy", "P01")
            seen = []
            for _ in range(2):
                trial = await c.runner.start_next(c.experimenter, "policy", "P01")
                await c.press_start()
                config = c.runtime.controller.config
                seen.append((trial.condition, config.ask, config.stuck_after))
                if trial.condition == "semi_auto":
                    assert config.victims.tag_above == 0.8
                await until(
                    "the time limit to end the trial",
                    lambda t=trial.id: asyncio.to_thread(
                        lambda: c.store.trial("policy", t).status != "running"
                    ),
                )
                assert c.runtime.prompt_policy is None
                assert c.runtime.controller.config.ask == frozenset(PromptKind)
            assert sorted(seen, key=lambda s: s[0]) == [
                ("semi_auto", frozenset({PromptKind.VICTIM}), 3),
                ("teleop", frozenset(), 2),
            ]

    run(main())
