"""Helpers of the backend's tests: a scripted stand-in for the controller, a spy simulator,
a console served by uvicorn in-process on a free port, and the set-ups built on them
(``ws_client.py`` has the WebSocket client, ``process_helpers.py`` the served process)."""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import os
import tempfile
import time
from collections import deque
from collections.abc import AsyncIterator, Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import uvicorn
from fastapi import FastAPI

import sim
from robot_bridge.bridge import Bridge
from robot_bridge.sim_driver import SimDriver
from robot_bridge.types import Action, MapSpec, MoveResult, SensorFrame
from server.api.app import create_app
from server.deliberation.belief import BeliefMap
from server.deliberation.decisions import (
    ActionDecision,
    Decision,
    ExitScene,
    Mode,
    Prompt,
    PromptResponse,
    Tag,
)
from server.deliberation.exploration import ExplorationWeights
from server.deliberation.prompts import PromptDesk
from server.deliberation.targeting import ExplorationState
from server.robots import RobotFactory
from server.runtime import Runtime, RuntimeConfig
from server.settings import Settings
from sim.sensors import Sensors
from tests.server.ws_client import WsClient, client

# Start (1,1) facing east: open ahead, climbable rubble after it, a drop south of (2,1).
COURSE = """\
# scene: course
# start: 1 1 E
# start: 4 3 W
#######
#..c..#
#.D#..#
#.....#
#######
"""

SHORT_RUN: tuple[Decision, ...] = (
    ActionDecision(Action.FORWARD, "explore east"),
    ActionDecision(Action.ROTATE_RIGHT, "face south"),
    Tag((3, 2), 0.9),
    ExitScene("all explored"),
)
"""A whole semi_auto run on the course: two moves, a tag at (3, 2), the exit."""

# Each over the 128 bits a given token needs (server.settings.MIN_TOKEN_BITS).
TOKENS = {
    "operator_token": "operator-secret-7f3a9c2e5b8d1f4a6c0e",
    "observer_token": "observer-secret-2b6d8f0a4c1e3a5c7e9b",
    "experimenter_token": "experimenter-secret-9e1c3a5f7b0d2e4a6c8f",
}
OPERATOR, OBSERVER, EXPERIMENTER = (
    TOKENS["operator_token"],
    TOKENS["observer_token"],
    TOKENS["experimenter_token"],
)


class ScriptedController:
    """A test double of ``server.deliberation.Controller`` with the API the runtime uses: a
    real ``BeliefMap`` of ``map_spec``'s extent, the controller's own ``PromptDesk`` (so answers
    are checked exactly as the controller checks them), and decisions taken from ``script``
    (semi_auto and autonomous only). ``feedbacks``, ``operator_moves`` and ``answers``
    record the calls."""

    def __init__(
        self,
        map_spec: MapSpec,
        mode: Mode = Mode.SEMI_AUTO,
        weights: ExplorationWeights | None = None,
        script: Iterable[Decision] = (),
    ) -> None:
        self.belief = BeliefMap(map_spec.width, map_spec.height, cell_m=map_spec.cell_m)
        self.mode = mode
        self.exploration = ExplorationState(weights or ExplorationWeights())
        self.weights = self.exploration.weights
        self.script: deque[Decision] = deque(script)
        self.utility: Any = None
        self.tagged: list[Tag] = []
        self.hc_requests = 0
        self.done = False
        self.operator_driving = False
        self.takeover_resolved = False
        self.keep_takeover = True
        """As the console's controller: a take-over lasts until ``hand_back``."""
        self.desk = PromptDesk()
        self._awaiting: Action | None = None
        self.feedbacks: list[tuple[Action, MoveResult]] = []
        self.operator_moves: list[tuple[Action, MoveResult]] = []
        self.answers: list[tuple[int, PromptResponse]] = []

    @property
    def pending_prompt(self) -> Prompt | None:
        return self.desk.open_prompt

    @property
    def open_prompts(self) -> tuple[Prompt, ...]:
        return self.desk.open_prompts

    def set_mode(self, mode: Mode) -> None:
        self.mode = mode
        if mode is not Mode.SEMI_AUTO:
            self.desk.withdraw()
        if mode is not Mode.SEMI_AUTO:
            self.operator_driving = self.takeover_resolved = False

    def set_weights(self, weights: ExplorationWeights) -> None:
        self.exploration.reweigh(weights)
        self.weights = self.exploration.weights

    def observe(self, frame: SensorFrame) -> list[tuple[int, int]]:
        return self.belief.update(frame)

    def decide(self) -> Decision | None:
        waiting = self.pending_prompt is not None or self._awaiting is not None
        if self.done or self.mode is Mode.TELEOP or self.belief.pose is None:
            return None
        if waiting or self.operator_driving or not self.script:
            return None
        decision = self.script.popleft()
        if isinstance(decision, Prompt):
            if self.mode is Mode.AUTONOMOUS:
                return self.decide()
            self.desk.open(decision)
            self.hc_requests += 1
        elif isinstance(decision, ActionDecision):
            self._awaiting = decision.action
        elif isinstance(decision, Tag):
            self.tagged.append(decision)
        elif isinstance(decision, ExitScene):
            self.done = True
        return decision

    def feedback(self, action: Action, result: MoveResult) -> None:
        assert action is self._awaiting, (action, self._awaiting)
        self._awaiting = None
        self.feedbacks.append((action, result))

    def answer(self, prompt_id: int, response: PromptResponse) -> None:
        prompt, response = self.desk.take_answer(prompt_id, response)
        self.answers.append((prompt_id, response))
        if response is PromptResponse.TAKE_CONTROL:
            self.operator_driving = True
        if response is PromptResponse.TAG and prompt.cell is not None:
            self.tagged.append(Tag(prompt.cell, prompt.p or 0.5, by_operator=True))

    def learn_from_operator(self, action: Action, result: MoveResult) -> None:
        self.operator_moves.append((action, result))
        if self.operator_driving and result is MoveResult.DONE:
            if self.keep_takeover:
                self.takeover_resolved = True
            else:
                self.operator_driving = False

    def hand_back(self) -> None:
        assert self.operator_driving, "hand_back without a take-over"
        self.operator_driving = self.takeover_resolved = False

    def operator_tag(self) -> Tag | None:
        pose = self.belief.pose
        if pose is None:
            return None
        tag = Tag(pose.ahead(), 1.0, by_operator=True)
        self.tagged.append(tag)
        return tag


def scripted_factory(
    console: Console, first: Iterable[Decision], later: Callable[[], Iterable[Decision]] = tuple
) -> Callable[[MapSpec, Mode, ExplorationWeights], ScriptedController]:
    """The runtime's controller factory for ``console``: the first controller plays
    ``first``, each later one (a new session) ``later()``; every one made is kept in
    ``console.controllers``."""
    scripted = list(first)

    def make(
        map_spec: MapSpec, mode: Mode, weights: ExplorationWeights, config: Any = None
    ) -> ScriptedController:
        made = ScriptedController(
            map_spec, mode, weights, scripted if not console.controllers else later()
        )
        console.controllers.append(made)
        return made

    return make


class SpyDriver(SimDriver):
    """The simulator, noting when each STOP reached it (``halt`` from the deadman's thread
    or ``stop`` from the loop) and each move it carried out."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.stops: list[float] = []
        self.moves: list[tuple[float, Action, MoveResult]] = []

    async def stop(self) -> None:
        self.stops.append(time.monotonic())
        await super().stop()

    def halt(self) -> None:
        self.stops.append(time.monotonic())
        super().halt()

    async def execute(self, action: Action) -> MoveResult:
        result = await super().execute(action)
        if action is not Action.STOP:
            self.moves.append((time.monotonic(), action, result))
        return result


@dataclass
class Console:
    """A runtime made for a test: its scene, driver and the scripted controller(s)."""

    scene: sim.Scene
    driver: SpyDriver
    runtime: Runtime
    controllers: list[ScriptedController] = field(default_factory=list)

    @property
    def controller(self) -> ScriptedController:
        return self.controllers[-1]


def make_console(
    *,
    mode: Mode = Mode.TELEOP,
    script: Iterable[Decision] = (),
    move_seconds: float = 0.0,
    scene: sim.Scene | None = None,
    config: RuntimeConfig | None = None,
    stuck_probability: float = 0.0,
    autostart: bool = True,
    clock: Callable[[], float] | None = None,
    later: Callable[[], Iterable[Decision]] = tuple,
) -> Console:
    """A runtime on the course (or ``scene``) with a spy simulator and a scripted controller.
    Its first trial starts with the runtime (``autostart``, whatever ``config`` says), so a
    test that is not about trials sees the robot move as soon as it starts; ``clock`` is the
    runtime's (a test's own, to move time on by hand); ``later()`` scripts each controller of
    a later session."""
    picked = scene or sim.parse_scene(COURSE)
    world = sim.World(picked, 0, seed=1, stuck_probability=stuck_probability)
    driver = SpyDriver(
        world,
        Sensors(picked, seed=2),
        move_seconds=move_seconds,
        speed="max" if move_seconds == 0 else "real",
    )
    console = Console(picked, driver, None)  # type: ignore[arg-type]
    console.runtime = Runtime(
        Bridge(driver, quiet_s=1.0),
        scripted_factory(console, script, later),
        mode=mode,
        config=dataclasses.replace(config or RuntimeConfig(), autostart=autostart),
        robots=RobotFactory(move_seconds=move_seconds, seed=1),
        **({} if clock is None else {"clock": clock}),
    )
    return console


NO_DATABASE = Path(tempfile.gettempdir()) / f"hri-tests-{os.getpid()}" / "absent.sqlite"
"""The test apps' ``--database``: a file that is not there (``/api/sessions`` then answers
409), never the project's ``data/console.sqlite``, whose sessions the API could delete."""


def settings(**overrides: Any) -> Settings:
    """Test settings: fixed tokens, no environment, no database (``NO_DATABASE``); the first
    trial starts at once."""
    values: dict[str, Any] = {
        **TOKENS,
        "robot": "sim://A?speed=max",
        "database": NO_DATABASE,
        "autostart": True,
    }
    values.update(overrides)
    return Settings(**values)


@contextlib.asynccontextmanager
async def serving_app(app: FastAPI, **options: Any) -> AsyncIterator[int]:
    """Serve ``app`` with uvicorn on a free loopback port (``options`` as
    ``uvicorn.Config`` takes them); yields the port."""
    config = uvicorn.Config(
        app, host="127.0.0.1", port=0, log_level="warning", lifespan="on", **options
    )
    server = uvicorn.Server(config)
    task = asyncio.create_task(server.serve())
    while not server.started:
        await asyncio.sleep(0.01)
        if task.done():
            task.result()
    port = int(server.servers[0].sockets[0].getsockname()[1])
    try:
        yield port
    finally:
        server.should_exit = True
        await asyncio.wait_for(task, 10)


@contextlib.asynccontextmanager
async def serving(console: Console, **overrides: Any) -> AsyncIterator[int]:
    """Serve ``console``'s runtime with uvicorn on a free port; yields the port."""
    config_settings = settings(**overrides)
    app = create_app(config_settings, lambda: console.runtime)
    async with serving_app(app, ws_max_size=config_settings.max_message_bytes) as port:
        yield port


@contextlib.asynccontextmanager
async def in_control(console: Console, **overrides: Any) -> AsyncIterator[WsClient]:
    """``console`` served (``serving``) and an operator connected who holds driving control."""
    async with serving(console, **overrides) as port, client(port, OPERATOR) as ws:
        taken = await ws.request({"type": "take_control"})
        assert taken["type"] == "ack", taken
        yield ws


@contextlib.asynccontextmanager
async def operator_and_observer(
    console: Console, *, observer_token: str = OBSERVER, **overrides: Any
) -> AsyncIterator[tuple[int, WsClient, WsClient]]:
    """``console`` served, an operator connected and a watcher on ``/ws/observer`` (with
    ``observer_token``); yields the port and the two clients."""
    async with (
        serving(console, **overrides) as port,
        client(port, OPERATOR) as operator,
        client(port, observer_token, "observer") as watcher,
    ):
        yield port, operator, watcher


async def stop_after(console: Console, count: int, *, timeout: float = 3.0) -> float:
    """When the driver heard a STOP beyond its first ``count``."""
    deadline = time.monotonic() + timeout
    while len(console.driver.stops) <= count:
        assert time.monotonic() < deadline, "no STOP reached the driver"
        await asyncio.sleep(0.002)
    return console.driver.stops[count]


async def drive_a_little(ws: WsClient) -> float:
    """Teleop at 10 Hz with keepalives in between, as the teleop page does; the last send."""
    for _ in range(3):
        await ws.send({"type": "teleop", "action": "rotate_left"})
        await asyncio.sleep(0.05)
        await ws.send({"type": "ping"})
        await asyncio.sleep(0.05)
    await ws.send({"type": "teleop", "action": "rotate_right"})
    return time.monotonic()


async def drive_then_fall_silent(console: Console, ws: WsClient) -> tuple[float, float]:
    """Drive a little (``drive_a_little``), then say nothing: when the last message went and
    when the driver heard the STOP that followed."""
    before = len(console.driver.stops)
    last_sent = await drive_a_little(ws)
    return last_sent, await stop_after(console, before)


async def keep_alive(ws: WsClient, seconds: float) -> None:
    """Ping every 100 ms for ``seconds``, as a page does while a key is held."""
    for _ in range(round(seconds / 0.1)):
        await asyncio.sleep(0.1)
        await ws.send({"type": "ping"})


def run(coro: Any) -> Any:
    """Drive one coroutine to its end on a fresh event loop (no pytest-asyncio here)."""
    return asyncio.run(coro)
