"""``Runtime``: the robot, its mind and its operators in one loop.

The runtime owns the ``Bridge`` (the active robot driver), the controller, the ``EventBus``
and the recorder hook, and runs the deliberation loop (``server.runtime.loop``) as a task:
sense → update belief → decide → act or prompt → publish. Operators reach it through
``runtime.commands`` (``teleop``, ``answer``, ``set_mode`` …; a refusal is a ``ConsoleError``),
``runtime.sessions`` (scene and robot changes) and ``runtime.trials`` (Start and End).

Safety lives here too. The deadman's watch (``server.deadman_watch``), a thread of its own
ticking every ``tick_s``, halts the robot when the driving client goes silent for
``deadman_s`` while a teleop step is armed, however busy the loop is. A second task, the
watch, keeps the bridge's own deadman fed while this loop is alive, and publishes ``state``
telemetry at ``state_hz``. A disconnect, a release of control or a ``stop`` command stops
the robot at once, mid-step if need be; nothing moves again without a fresh command. The
deadman is armed while a teleop step is queued or under way.

The robot's own reports (``server.runtime.reports``) hold it: a FAULT until an operator
acknowledges it, a link that came back until an operator confirms the reconnect. A link
problem is published when it starts or changes, not at every retry.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Callable, Coroutine
from typing import Any

import sim
from robot_bridge.bridge import Bridge
from robot_bridge.errors import BridgeError
from robot_bridge.types import MapSpec
from server.bus import EventBus, Subscription
from server.control import Client, ControlAuthority, Deadman, EStopLatch, Role
from server.deadman_watch import DeadmanWatch
from server.deliberation.ahead import AheadCheck, look_ahead
from server.deliberation.config import PromptPolicy
from server.deliberation.decisions import Mode, Prompt, PromptResponse
from server.deliberation.exploration import ExplorationWeights
from server.errors import CommandError
from server.events import (
    CommandDropped,
    DeadmanStop,
    EventBody,
    SessionEnded,
    SessionStarted,
    StateSnapshot,
    StopReason,
)
from server.faults import FaultBoard
from server.robots import RobotFactory
from server.runtime.clients import ClientDesk
from server.runtime.commands import OperatorCommands
from server.runtime.loop import DeliberationLoop
from server.runtime.obstacles import ForwardGuard, IntoObstacle
from server.runtime.prompt_board import PromptBoard
from server.runtime.reports import RobotReports
from server.runtime.sessions import SessionSwitcher
from server.runtime.snapshot import map_cells, take_snapshot
from server.runtime.trials import TrialDesk
from server.runtime.types import (
    ControllerFactory,
    EventSink,
    RuntimeConfig,
    SessionState,
    TeleopCommand,
)
from server.runtime.waypoints import WaypointDesk
from server.trial import TrialEndReason

__all__ = ["Runtime"]


class Runtime:
    """The bridge, the controller, the bus and the operators (see the module's docstring).

    The map's extent and the robot's start come from the driver (``map_spec``); the ground
    truth (``scene``) only from a simulated one. ``robots`` makes the drivers for scene
    changes and bridge switches; ``start`` is the index of the simulated robot's start.
    ``viser_port`` is where the viser console is served; ``loop`` is set by ``start`` for
    its GUI callbacks (``loop.call_soon_threadsafe``).
    """

    def __init__(
        self,
        bridge: Bridge,
        controller_factory: ControllerFactory,
        *,
        start: int = 0,
        mode: Mode = Mode.SEMI_AUTO,
        weights: ExplorationWeights | None = None,
        config: RuntimeConfig | None = None,
        robots: RobotFactory | None = None,
        viser_port: int | None = None,
        clock: Callable[[], float] = time.monotonic,
        prompt_policy: PromptPolicy | None = None,
    ) -> None:
        self.bridge = bridge
        self.start_index = start
        self.config = config or RuntimeConfig()
        self.robots = robots or RobotFactory()
        self.viser_port = viser_port
        self.clock = clock
        self.bus = EventBus(clock=clock)
        self.control = ControlAuthority()
        self.estop = EStopLatch()
        self.deadman = Deadman(self.config.deadman_s, clock=clock)
        self.deadman_watch = DeadmanWatch(
            self.deadman, halt=self._halt, on_trip=self._deadman_tripped, tick=self.config.tick_s
        )
        self.faults = FaultBoard(clock=clock)
        self.clients: list[Client] = []
        self.loop: asyncio.AbstractEventLoop | None = None
        self.lock = asyncio.Lock()
        """Held for a turn of the loop and by commands that touch the controller."""
        self.mode = mode
        self.weights = weights or ExplorationWeights()
        self.state = SessionState()
        self.closing = False
        self.prompt_policy = prompt_policy
        """The next sessions' prompt policy (a study condition's); ``None``: the app's own."""
        self._controller_factory = controller_factory
        self.controller = controller_factory(self.map_spec, mode, self.weights, prompt_policy)
        self._tasks: list[asyncio.Task[None]] = []
        self._recorders: list[asyncio.Task[None]] = []
        self.sinks: list[EventSink] = []
        """What records the events (``add_recorder``), closed after the runtime."""
        self._side_tasks: set[asyncio.Task[Any]] = set()
        self._last_snapshot = 0.0
        self.prompts = PromptBoard(
            self.state, self.bus.publish, clock, escalate_s=self.config.prompt_escalate_s
        )
        self.deliberation = DeliberationLoop(self)
        self.commands = OperatorCommands(self)
        self.sessions = SessionSwitcher(self)
        self.reports = RobotReports(self)
        self.trials = TrialDesk(self)
        self.waypoints = WaypointDesk(self)
        self.client_desk = ClientDesk(self)
        self.forward_guard = ForwardGuard(
            IntoObstacle(self.config.into_obstacle), self.config.obstacle_confirm_s, clock
        )
        bridge.on_event = self.reports.on_bridge_event
        self.reports.attach(bridge.driver)

    # -- life ---------------------------------------------------------------------------------
    async def start(self) -> None:
        """Connect the robot and start the loop and the watch."""
        self.loop = asyncio.get_running_loop()
        await self.bridge.start()
        self.deadman_watch.start()
        self.trials.new_session()  # a runtime started again after close starts afresh
        await self.bus.publish(self.session_started())
        if self.config.autostart:
            await self.trials.start(None)
        self._tasks = [
            asyncio.create_task(self.deliberation.run(), name="runtime-loop"),
            asyncio.create_task(self._watch(), name="runtime-watch"),
        ]
        if self.config.video_hz > 0:
            self._tasks.append(asyncio.create_task(self.deliberation.video(), name="runtime-video"))

    async def close(self) -> None:
        """Stop the robot first, then the tasks, the bridge and the bus. Safe to call twice."""
        if self.closing:
            return
        self.closing = True
        self.state.command = None
        with contextlib.suppress(BridgeError):
            await self.bridge.stop()
        self.deadman_watch.stop()
        self.wake()
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task
        self._tasks = []
        await self.trials.finish(TrialEndReason.SHUTDOWN)
        # The last state, as it is now that the robot stands: what the recorder keeps as
        # the session's end (the watch that publishes states has stopped).
        await self.publish_snapshot()
        await self.bus.publish(SessionEnded("shutdown"))
        await self.bridge.close()
        self.bus.close()
        # The recorder never loses an event: let each feed drain what is queued, then end.
        for task in self._recorders:
            with contextlib.suppress(asyncio.CancelledError, TimeoutError):
                await asyncio.wait_for(task, timeout=5.0)
        self._recorders = []
        for sink in self.sinks:
            await asyncio.to_thread(sink.close)

    def add_recorder(self, sink: EventSink, *, maxsize: int = 10_000) -> asyncio.Task[None]:
        """Feed ``sink`` every event from now on (lossless); returns the feeding task."""
        subscription = self.bus.subscribe(lossless=True, maxsize=maxsize)
        self.sinks.append(sink)

        async def feed() -> None:
            with contextlib.suppress(StopAsyncIteration):
                async for event in subscription:
                    sink.record(event)

        task = asyncio.create_task(feed(), name="recorder-feed")
        self._recorders.append(task)
        return task

    def subscribe(self, *, maxsize: int = 256) -> Subscription:
        """A viewer's subscription (latest-value-wins telemetry)."""
        return self.bus.subscribe(maxsize=maxsize)

    def wake(self) -> None:
        """Let the loop see a change now rather than after its idle wait."""
        self.deliberation.wake()

    # -- what viewers see ---------------------------------------------------------------------
    @property
    def map_spec(self) -> MapSpec:
        """The extent of the map and the robot's start pose (the active driver's)."""
        return self.bridge.driver.map_spec

    @property
    def scene(self) -> sim.Scene | None:
        """The simulated world the robot is in (ground truth), ``None`` for a real robot."""
        return self.bridge.driver.ground_truth

    @property
    def open_prompt(self) -> Prompt | None:
        """The prompt waiting for an answer, if any."""
        return self.state.open_prompt

    @property
    def counts(self) -> dict[str, int]:
        """The session's counts (moves, collisions, prompts, …)."""
        return self.state.counts

    @property
    def held(self) -> bool:
        """Whether the controller is paused: a fault to acknowledge or a reconnect to
        confirm (an open prompt stays open)."""
        return self.state.reconnect is not None or bool(self.faults.active)

    @property
    def operator_may_drive(self) -> bool:
        """Teleop mode, or the operator accepted a takeover prompt."""
        return self.mode is Mode.TELEOP or self.controller.operator_driving

    def snapshot(self) -> StateSnapshot:
        """The console's state now."""
        return take_snapshot(self)

    def ahead(self) -> AheadCheck:
        """The way ahead of the robot now: the belief map's cell ahead, the newest IR."""
        frame = self.state.frame
        belief = self.controller.belief
        pose = frame.pose if frame is not None else belief.pose
        return look_ahead(belief.grid, pose, None if frame is None else frame.ir_mm)

    def map_cells(self) -> tuple[tuple[int, int, int], ...]:
        """Every cell of the belief map: ``(x, y, CellBelief value)``."""
        return map_cells(self.controller)

    async def publish_snapshot(self) -> None:
        """Publish the state now (the watch does at ``state_hz``; the loop after a change)."""
        self.state.snapshot_due = False
        self._last_snapshot = self.clock()
        await self.bus.publish(self.snapshot())

    def session_started(self) -> EventBody:
        """The event that opens a session: scene, start, mode and driver."""
        scene = self.scene
        return SessionStarted(
            scene.name if scene is not None else None,
            self.start_index if scene is not None else None,
            self.mode,
            self.bridge.driver.name,
        )

    # -- clients (``server.runtime.clients``) ---------------------------------------------------
    def connect(
        self, name: str | None, role: Role, *, keepalive: bool = True, video: bool = False
    ) -> Client:
        """A client arrived (``ClientDesk.connect``)."""
        return self.client_desk.connect(name, role, keepalive=keepalive, video=video)

    def rename(self, client: Client, name: str) -> str:
        """``client`` gave its name (``ClientDesk.rename``)."""
        return self.client_desk.rename(client, name)

    def heard(self, client: Client) -> None:
        """Any message from ``client`` keeps it alive."""
        client.last_heard = self.clock()

    async def disconnect(self, client: Client) -> None:
        """A client went away (``ClientDesk.disconnect``)."""
        await self.client_desk.disconnect(client)

    # -- shared by the loop, the commands and the reports ---------------------------------------
    def require_may_move(self, what: str) -> None:
        """Raise while a latching fault or an unconfirmed reconnect holds the robot."""
        reconnect = self.state.reconnect
        if reconnect is not None:
            raise CommandError(
                f"{what} refused: the link to {reconnect.port} came back after it was lost "
                "and the robot's odometry may have been reset; an operator must confirm the "
                'reconnect first (confirm_reconnect with map "keep" or "clear")',
                code="waiting_for_operator",
            )
        self.faults.require_clear(what)

    def renew_controller(self) -> None:
        """A fresh controller (a new map) for the scene, mode, weights and config now."""
        self.controller = self._controller_factory(
            self.map_spec, self.mode, self.weights, self.prompt_policy
        )
        self.state.closed_prompts.clear()

    async def sync_prompt(self) -> None:
        """Publish the controller's prompts as they open; close ours that went away."""
        await self.prompts.sync(self.controller.open_prompts)

    async def close_prompt(self, response: PromptResponse | None, reason: str) -> None:
        """Withdraw every open prompt on the runtime's behalf (``response`` must be None)."""
        assert response is None, "an answer closes its prompt through commands.answer"
        await self.prompts.close_all(reason)

    async def drop(self, command: TeleopCommand, reason: str) -> None:
        """An operator's step that will not be carried out: counted and published."""
        self.state.counts["dropped_commands"] += 1
        await self.bus.publish(
            CommandDropped(command.client.label, command.action, command.command_id, reason)
        )

    async def hold_stop(self) -> None:
        """The STOP of a fault or a reconnect: not the deadman's (not counted as one), but a
        step it armed is over and nothing it queued runs."""
        self.state.command = None
        self.deadman.disarm()
        with contextlib.suppress(BridgeError):
            await self.bridge.stop()

    def spawn(self, work: Coroutine[Any, Any, Any]) -> None:
        """Run ``work`` on the loop beside the others (from a driver's or bridge's hook)."""
        if self.loop is None:
            work.close()
            return
        task = self.loop.create_task(work)
        self._side_tasks.add(task)
        task.add_done_callback(self._side_tasks.discard)

    # -- the watch and the deadman --------------------------------------------------------------
    async def _watch(self) -> None:
        period = 1.0 / self.config.state_hz
        while True:
            await asyncio.sleep(self.config.tick_s)
            self.bridge.heartbeat()  # this loop is alive; the bridge's deadman covers a hang
            await self.trials.check_time_limit()
            await self.prompts.tick()
            await self.waypoints.sync()
            # The deadman's silence is watched on its own thread (self.deadman_watch).
            if self.clock() - self._last_snapshot >= period:
                await self.publish_snapshot()

    def _halt(self) -> None:
        """The watch thread's STOP: straight to the driver, not through the loop."""
        self.bridge.halt()

    def _deadman_tripped(self, client: Client, silence: float) -> None:
        """On the loop, after the watch thread halted the robot: the rest of the stop."""
        reason = StopReason.SILENT if client.connected else StopReason.DISCONNECTED
        detail = (
            f"not heard for {silence * 1000:.0f} ms (limit {self.config.deadman_s * 1000:.0f} ms)"
            if client.connected
            else "the driving client disconnected"
        )
        self.spawn(self.deadman_stop(reason, client, detail, tripped=True))

    async def deadman_stop(
        self, reason: StopReason, client: Client, detail: str, *, tripped: bool = False
    ) -> None:
        """The explicit STOP of the deadman: the driver hears it before anything else.
        ``tripped``: the watch thread disarmed it and halted the robot already; otherwise,
        if the watch got there first, it counts and publishes, and this only stops."""
        if not tripped and self.deadman.disarm() is None:
            with contextlib.suppress(BridgeError):
                await self.bridge.stop()
            return
        if self.state.command is not None and self.state.command.client is client:
            self.state.command = None
        with contextlib.suppress(BridgeError):
            await self.bridge.stop()
        self.state.counts["deadman_stops"] += 1
        await self.bus.publish(DeadmanStop(reason, client.label, detail))
        self.state.snapshot_due = True
