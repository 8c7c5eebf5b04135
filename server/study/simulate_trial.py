"""One simulated trial through the real runtime, recorded by the real recorder.

``run_trial`` builds the console as ``hri-console serve`` does (``server.app.build``: the
policy, the recorder on the study's database, the controller factory), puts the simulated
robot in the trial's scene — the victims relocated, saved as a scene file beside the
report — on the study clock (``simulate_clock``), connects the simulated operator as an
operator client and the experimenter as an experimenter client, and runs until the robot
leaves the scene, the operator is done, or the trial's time limit is reached.

The operator is a client like any viewer: it gets the messages a WebSocket viewer gets
(``server.api.protocol.encode_event``: the greeting's full map and state, then every
``state``, ``map_update``, ``prompt``, ``prompt_closed`` and ``event``) and the sensor views
the console shows (``frame``: pose, IR, thermal image), and acts only through
``runtime.commands`` (answer, teleop, tag) — what the console's pages and the gamepad do.
"""

from __future__ import annotations

import asyncio
import contextlib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

from robot_bridge.bridge import Bridge
from robot_bridge.errors import BridgeError
from server.api.protocol import encode_event, map_message, state_message
from server.app import build
from server.bus import Subscription
from server.control import Client, Role
from server.deliberation.decisions import Mode
from server.errors import ConsoleError
from server.events import Event, FrameSensed, SessionEnded
from server.recording import Recorder
from server.runtime import Runtime
from server.settings import Settings
from server.study.operators import Answer, Drive, Finish, OperatorAction, SimulatedOperator
from server.study.simulate_clock import StudyClock, StudyTimeDriver
from server.study.study import Condition
from sim import Scene

__all__ = [
    "SimulationSettings",
    "TrialRun",
    "console_message",
    "end_trial",
    "run_trial",
    "start_trial",
]


@dataclass(frozen=True, slots=True)
class SimulationSettings:
    """How simulated trials run. ``move_s``: a move's time on the study clock (1 s, the
    console's default speed); ``stall_s``: real seconds without any event after which a
    trial is ended as stalled (nothing in the model moves the clock any more);
    ``brain``: the controller's (``serve --brain``); ``record_images_hz``: sensor images
    stored per second of the clock (0: none — the metrics need none, and the database stays
    small)."""

    move_s: float = 1.0
    stall_s: float = 20.0
    brain: Literal["maxq", "frontier"] = "maxq"
    record_images_hz: float = 0.0


@dataclass(frozen=True, slots=True)
class TrialRun:
    """What a simulated trial left: its recorded session, how it ended, the operator's
    decisions (counted) and the study clock's seconds."""

    session_id: int
    end_reason: str
    decisions: int
    clock_s: float


def console_message(
    event: Event, *, width: int, height: int, label: str | None
) -> dict[str, Any] | None:
    """What a console viewer sees of ``event`` as one JSON object (``None``: nothing):
    the WebSocket message, or for a sensor frame the sensor views (pose, IR, thermal)."""
    body = event.body
    if isinstance(body, FrameSensed):
        frame = body.frame
        pose = frame.pose
        return {
            "type": "frame",
            "seq": event.seq,
            "time": event.time,
            "pose": None
            if pose is None
            else {"x": pose.x, "y": pose.y, "heading": pose.heading.name},
            "ir_mm": [float(v) for v in frame.ir_mm],
            "thermal_k": frame.thermal_k,
        }
    message = encode_event(event, width=width, height=height, client_label=label)
    return None if message is None else message.model_dump(mode="json")


def greeting(runtime: Runtime, client: Client) -> list[dict[str, Any]]:
    """What a viewer gets on connecting (``server.api.ws``): the full map and the state."""
    seq, spec = runtime.bus.seq, runtime.map_spec
    full = map_message(seq, spec.width, spec.height, runtime.map_cells(), full=True)
    snapshot = runtime.snapshot()
    state = state_message(Event(seq, runtime.clock(), snapshot), snapshot, client.label)
    return [full.model_dump(mode="json"), state.model_dump(mode="json")]


async def start_trial(runtime: Runtime, experimenter: Client) -> None:
    """The experimenter presses Start: the one place a simulated trial starts (the runtime
    waits for it, as for a participant's)."""
    await runtime.trials.start(experimenter)


async def end_trial(runtime: Runtime, reason: str) -> None:
    """The experimenter ends the trial (time limit, or the operator is done): the robot
    stops and the session ends with ``reason``, as the loop ends one when the robot leaves
    the scene (the runtime has no end-of-trial command of its own yet)."""
    async with runtime.lock:
        if runtime.state.session_over:
            return
        runtime.state.session_over = True
        with contextlib.suppress(BridgeError):
            await runtime.bridge.stop()
        await runtime.bus.publish(SessionEnded(reason))


def _runtime(
    settings: Settings,
    scene: Scene,
    start: int,
    condition: Condition,
    clock: StudyClock,
    sim: SimulationSettings,
) -> tuple[Runtime, Recorder]:
    """The console as ``server.app`` builds it, on the study clock (``App.runtime`` with
    the clock and the study-time simulator)."""
    app = build(settings)
    driver = StudyTimeDriver.in_scene_at(
        scene, start, seed=settings.seed, clock=clock, move_s=sim.move_s
    )
    # The study's simulator renders no video: nobody watches it.
    config = replace(app.runtime_config(), video_hz=0.0, autostart=False)
    runtime = Runtime(
        Bridge(driver, quiet_s=1.0),
        app.controller,
        start=start,
        mode=Mode(settings.mode),
        weights=condition.weights,
        config=config,
        robots=app.robots,
        viser_port=None,
        clock=clock,
        prompt_policy=condition.prompt_policy(),
    )
    recorder = app.recorder
    assert recorder is not None
    recorder.describe = lambda: app.session_info(runtime)
    runtime.add_recorder(recorder)
    return runtime, recorder


async def run_trial(
    *,
    database: Path,
    scene: Scene,
    scene_file: Path,
    start: int,
    condition: Condition,
    time_limit_s: float,
    operator: SimulatedOperator,
    participant: str,
    seed: int,
    sim: SimulationSettings | None = None,
) -> TrialRun:
    """Run one trial (module docstring) and record it into ``database``."""
    sim = sim or SimulationSettings()
    clock = StudyClock()
    settings = Settings(
        robot=f"sim://{scene_file.resolve()}?start={start}&speed=max",
        mode=condition.mode.value,
        database=database,
        cameras=False,
        seed=seed,
        brain=sim.brain,
        record_images_hz=sim.record_images_hz,
        http_port=0,
        viser_port=0,
        # The simulated operator drives a take-over until a move goes through, then the
        # robot has it back (it never presses "Hand back to robot").
        takeover_until_hand_back=False,
    )
    runtime, recorder = _runtime(settings, scene, start, condition, clock, sim)
    subscription = runtime.subscribe(maxsize=4096)
    await runtime.start()
    try:
        client = runtime.connect(participant, Role.OPERATOR, keepalive=False)
        experimenter = runtime.connect("experimenter", Role.EXPERIMENTER, keepalive=False)
        await runtime.commands.take_control(client)
        for message in greeting(runtime, client):
            operator.see(message)
        await start_trial(runtime, experimenter)
        reason = await _drive(runtime, clock, subscription, operator, client, time_limit_s, sim)
    finally:
        subscription.close()
        await runtime.close()
    session_id = recorder.session_id
    assert session_id is not None, "the recorder did not record the trial's session"
    return TrialRun(session_id, reason, len(operator.decisions), clock())


async def _drive(
    runtime: Runtime,
    clock: StudyClock,
    subscription: Subscription,
    operator: SimulatedOperator,
    client: Client,
    time_limit_s: float,
    sim: SimulationSettings,
) -> str:
    """Feed the operator and carry out what it does until the session ends; its reason."""
    spec = runtime.map_spec
    ends_at = clock() + time_limit_s
    limit = f"the time limit of {time_limit_s:g} s was reached"
    while True:
        event: Event | None
        try:
            event = await asyncio.wait_for(subscription.get(), timeout=sim.stall_s)
        except TimeoutError:
            await end_trial(runtime, f"stalled: nothing happened for {sim.stall_s:g} s")
            continue
        while event is not None:
            message = console_message(
                event, width=spec.width, height=spec.height, label=client.label
            )
            if message is not None:
                operator.see(message)
            event = subscription.get_nowait()
        view = operator.view
        if view.session_over:
            return view.end_reason or ""
        if clock() >= ends_at:
            await end_trial(runtime, limit)
            continue
        action = operator.next_action()
        if action is None:
            continue
        if isinstance(action, Finish):
            await end_trial(runtime, f"the operator finished: {action.reason}")
            continue
        if clock() + action.after_s >= ends_at:
            clock.advance(ends_at - clock())
            await end_trial(runtime, limit)
            continue
        clock.advance(action.after_s)
        await _carry_out(runtime, client, operator, action)


async def _carry_out(
    runtime: Runtime, client: Client, operator: SimulatedOperator, action: OperatorAction
) -> None:
    """Send the operator's action to the runtime as the console's pages would."""
    try:
        if isinstance(action, Answer):
            await runtime.commands.answer(client, action.prompt_id, action.response)
        elif isinstance(action, Drive):
            await runtime.commands.teleop(client, action.action, action.command_id)
        else:
            await runtime.commands.operator_tag(client)
    except ConsoleError:
        operator.refused(action)
