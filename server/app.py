"""The composition root: what ``hri-console serve`` runs, built once from the ``Settings``;
and the scenes and policies the offline commands (``train``, ``evaluate``) load.

``build(settings)`` resolves the tokens, reads the policy, makes the robot (loading its
scene, for a simulated one) and opens the session database once, before any port is bound,
so that a bad input fails with its message and nothing started. ``App.runtime()`` wires
them into the runtime: the bridge around the robot, the controller factory, the deadman's
clocks, the recorder. A flag of ``serve`` is a
``Settings`` field of the same name, read here and nowhere below.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from robot_bridge.bridge import Bridge
from robot_bridge.driver import RobotDriver
from robot_bridge.types import MapSpec
from server.deliberation.baselines.nearest_frontier import FrontierBrain
from server.deliberation.cells import CellBelief
from server.deliberation.config import ControllerConfig, PromptPolicy
from server.deliberation.controller import Brain, Controller
from server.deliberation.decisions import Mode
from server.deliberation.exploration import ExplorationWeights
from server.deliberation.policy import Policy
from server.deliberation.targeting import DirectionPicker, NearestFrontierPicker
from server.errors import InputError
from server.policy_files import (
    SHIPPED_POLICY,
    policy_sha256,
    read_policy,
    shipped_policy,
    shipped_victim_slot,
)
from server.recording import Recorder, SessionInfo
from server.robots import RobotFactory, read_robot_url, start_of
from server.runtime import DeliberationController, Runtime, RuntimeConfig
from server.settings import Settings, Tokens, resolve_tokens
from sim import SHIPPED_SCENES, Scene, load_scene, shipped_scene_path

__all__ = ["App", "build", "load_policy", "load_scenes"]


@dataclass(frozen=True, slots=True)
class App:
    """The console's parts, each made once: settings, tokens, policy, robot."""

    settings: Settings
    tokens: Tokens
    policy: Policy | None
    """The MAXQ policy (``brain = "maxq"``), read and checked once; ``None`` for frontier."""
    robots: RobotFactory
    driver: RobotDriver
    """The robot ``settings.robot`` names, not yet connected (the runtime connects it)."""
    start: int
    """The simulated robot's start index (0 for a real robot)."""
    recorder: Recorder | None = None
    """Records every session into ``settings.database`` (opened and migrated by ``build``)."""

    def controller(
        self,
        map_spec: MapSpec,
        mode: Mode,
        weights: ExplorationWeights,
        policy: PromptPolicy | None = None,
    ) -> DeliberationController:
        """A fresh controller for ``map_spec``'s extent (the runtime's ``ControllerFactory``);
        ``policy``: a study condition's prompt policy over the console's settings."""
        settings = self.settings
        learned = settings.victim_call == "learned"
        brain: Brain | None = None
        if settings.brain == "frontier":
            brain = FrontierBrain()
        elif self.policy is not None:
            brain = self.policy.brain("maxq", seed=settings.seed)
        return Controller(
            map_spec.width,
            map_spec.height,
            cell_m=map_spec.cell_m,
            mode=mode,
            weights=weights,
            brain=brain,
            picker=NearestFrontierPicker() if settings.brain == "frontier" else DirectionPicker(),
            # The console's operator is asked for a direction when the robot's is a toss-up.
            config=(policy or PromptPolicy()).apply(
                ControllerConfig(
                    prompt_wait=settings.prompt_wait,
                    ask_direction_on_tie=True,
                    victim_slot=shipped_victim_slot() if learned else None,
                )
            ),
            seed=settings.seed,
            keep_takeover=settings.takeover_until_hand_back,
        )

    def runtime_config(self) -> RuntimeConfig:
        """The runtime's settings, from the app's."""
        settings = self.settings
        return RuntimeConfig(
            deadman_s=settings.deadman_s,
            keepalive_s=settings.keepalive_s,
            command_max_age_s=settings.command_max_age_s,
            state_hz=settings.state_hz,
            idle_s=1.0 / settings.sense_hz,
            video_hz=settings.video_hz if settings.cameras else 0.0,
            autostart=settings.autostart,
            trial_time_limit_s=settings.trial_time_limit_s,
            prompt_escalate_s=settings.prompt_escalate_s,
            into_obstacle=settings.into_obstacle,
            obstacle_confirm_s=settings.obstacle_confirm_s,
        )

    def runtime(self) -> Runtime:
        """The runtime of this app (call it once: it takes the robot)."""
        settings = self.settings
        runtime = Runtime(
            Bridge(self.driver, quiet_s=1.0),
            self.controller,
            start=self.start,
            mode=Mode(settings.mode),
            config=self.runtime_config(),
            robots=self.robots,
            viser_port=settings.viser_port,
        )
        if self.recorder is not None:
            self.recorder.describe = lambda: self.session_info(runtime)
            runtime.add_recorder(self.recorder)
        return runtime

    def session_info(self, runtime: Runtime) -> SessionInfo:
        """What the recorder stores with a session as it starts."""
        settings = self.settings
        spec = runtime.map_spec
        secret = {"operator_token", "observer_token", "experimenter_token"}
        return SessionInfo(
            map_width=spec.width,
            map_height=spec.height,
            cell_m=spec.cell_m,
            cells=tuple(c for c in runtime.map_cells() if c[2] != CellBelief.UNKNOWN),
            settings=settings.model_dump(mode="json", exclude=secret),
            policy_sha256=policy_sha256(settings.policy) if settings.brain == "maxq" else None,
        )


def build(settings: Settings) -> App:
    """The app ``settings`` describe. ``ConsoleError`` (a bad robot URL, scene or start) or
    ``PolicyError`` (a missing, corrupt or wrong-version policy) before anything runs."""
    tokens = resolve_tokens(settings)
    policy = None
    if settings.brain == "maxq":
        policy = shipped_policy() if settings.policy is None else read_policy(settings.policy)
    robot = read_robot_url(settings.robot)
    robots = RobotFactory.for_robot(robot, seed=settings.seed, cameras=settings.cameras)
    driver = robots.open(robot)
    recorder = Recorder.open(
        settings.database,
        describe=_no_session,
        images_hz=settings.record_images_hz,
        camera_format=settings.record_camera_format,
    )
    return App(settings, tokens, policy, robots, driver, start_of(robot), recorder)


def _no_session() -> SessionInfo:
    raise AssertionError("a session started before the runtime was made")


def load_policy(path: Path | None) -> tuple[Policy, str]:
    """The policy at ``path`` (``None``: the shipped one) and where it came from;
    ``PolicyError`` says what is wrong with the file."""
    if path is None:
        return shipped_policy(), f"shipped {SHIPPED_POLICY}"
    return read_policy(path), str(path)


def scene_facts(scenes: list[tuple[Scene, str]]) -> list[dict[str, Any]]:
    """What an output file records of the scenes it ran on (``load_scenes``' pairs): name,
    where it came from, size, cell size, starts and the number of victims."""
    return [
        {
            "name": scene.name,
            "source": source,
            "width": scene.width,
            "height": scene.height,
            "cell_m": scene.cell_m,
            "starts": [str(s) for s in scene.starts],
            "victims": len(scene.victims),
        }
        for scene, source in scenes
    ]


def load_scenes(specs: list[str]) -> list[tuple[Scene, str]]:
    """The scenes named by ``specs`` (files, directories of ``*.txt`` files, or the shipped
    A, B, C), each with where it came from. ``InputError`` or ``SceneFormatError`` name the
    path at fault."""
    files: list[tuple[Path, str]] = []
    for spec in specs:
        path = Path(spec)
        if spec in SHIPPED_SCENES and not path.exists():
            files.append((shipped_scene_path(spec), f"shipped scene {spec}"))
        elif path.is_dir():
            found = sorted(path.glob("*.txt"))
            if not found:
                raise InputError(f"{path}: no *.txt scene files in this directory")
            files += [(f, str(f)) for f in found]
        elif path.exists():
            files.append((path, str(path)))
        else:
            raise InputError(
                f"{path}: no such scene file or directory; give scene files (.txt), "
                f"directories of them, or one of {', '.join(SHIPPED_SCENES)}"
            )
    scenes: list[tuple[Scene, str]] = []
    seen_files: set[Path] = set()
    source_of: dict[str, str] = {}
    for path, source in files:
        if path.resolve() in seen_files:
            continue  # the same file through a directory and by name
        seen_files.add(path.resolve())
        scene = load_scene(path)
        if scene.name in source_of:
            raise InputError(
                f"{source} and {source_of[scene.name]} both hold scene {scene.name!r}; "
                "give every scene its own '# scene:' name"
            )
        source_of[scene.name] = source
        scenes.append((scene, source))
    return scenes
