"""One run of a controller in the simulator, synchronously: sense, decide, act, until the
robot exits, falls or runs out of steps. Training and evaluation are built on it.

The loop is the runtime's (ARCHITECTURE.md, data flow) without the clocks and sockets:
the robot is ``robot_bridge.SimRobot`` (the simulator in the robot's language, as every
simulated driver has it), prompts go to a simulated operator (``server.lab.operators``; by
default the ``ConsoleOperator``, who sees only what the console shows), take-overs are driven
by it. The run's clock counts one second per decision plus the operator's reaction to each
prompt and each move it drives (``operator_s``): the robot waits for an answer.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

from robot_bridge.sim_robot import SimRobot
from robot_bridge.types import MoveResult
from server.deliberation.controller import Controller
from server.deliberation.decisions import ActionDecision, ExitScene, Prompt, Tag
from server.lab.operators import ConsoleOperator, LabOperator
from sim.coverage import measure_coverage
from sim.scene import Scene

__all__ = ["EpisodeResult", "Measures", "run_episode"]


@dataclass(frozen=True, slots=True, kw_only=True)
class Measures:
    """What one run did, as the paper's evaluation measures it: ``steps`` (the robot's and
    the operator's), ``coverage`` (the share, 0–1, of SCENES.md's cells to explore),
    ``collisions`` by kind of cell hit, ``hc_requests`` (the prompts the simulated operator
    answered), ``operator_moves`` (the moves it drove after a take-over), the reward, and
    ``operator_s``: the seconds the operator took over its answers and moves;
    ``robot_found`` and ``robot_false_tags``: of the victims found and the false tags, those
    the robot tagged itself (without the operator: the robot-alone figures)."""

    steps: int
    fully_explored: bool
    coverage: float
    collisions: dict[str, int]
    victims_found: int
    victims_total: int
    false_tags: int
    hc_requests: int
    operator_moves: int
    exited: bool
    fell: bool
    reward: float
    operator_s: float = 0.0
    robot_found: int = 0
    robot_false_tags: int = 0

    @property
    def collision_total(self) -> int:
        """Collisions of every kind."""
        return sum(self.collisions.values())

    @property
    def missed_victims(self) -> int:
        """Victims not found."""
        return self.victims_total - self.victims_found

    def measures(self) -> dict[str, Any]:
        """The measures alone, by name (to make another record of the same run)."""
        return {f.name: getattr(self, f.name) for f in fields(Measures)}


@dataclass(frozen=True, slots=True, kw_only=True)
class EpisodeResult(Measures):
    """What one run did, the cells it tagged, and those of them the robot tagged itself."""

    tags: list[tuple[int, int]] = field(default_factory=list)
    own_tags: list[tuple[int, int]] = field(default_factory=list)


def run_episode(
    scene: Scene,
    start: int,
    controller: Controller,
    *,
    seed: int,
    max_steps: int = 3000,
    operator: LabOperator | None = None,
    sensor_noise: bool = True,
    stuck_probability: float | None = None,
    points: bool = True,
) -> EpisodeResult:
    """Run ``controller`` from ``scene.starts[start]`` until it exits, falls or has taken
    ``max_steps`` robot steps (its own and the operator's). ``operator``: by default a
    ``ConsoleOperator`` seeded by ``seed``."""
    if max_steps < 1:
        raise ValueError(f"max_steps = {max_steps!r}: must be at least 1")
    robot = SimRobot.in_scene(
        scene,
        start,
        seed=seed,
        sensor_seed=seed,
        sensor_noise=sensor_noise,
        stuck_probability=stuck_probability,
    )
    operator = operator or ConsoleOperator(seed=seed)
    clock = 0.0
    operator_s = 0.0

    def look() -> None:
        """The robot senses; the operator glances at the console's map around it."""
        controller.observe(robot.sense(clock, points=points))
        if controller.pose is not None:
            operator.watch(controller.belief, controller.pose)

    look()
    exited = False
    idle = 0
    goal: tuple[int, int] | None = None
    decisions = 0
    while robot.steps < max_steps and not robot.fallen:
        clock += 1.0
        decisions += 1
        if decisions > 4 * max_steps:
            break  # decisions that move nothing (prompts, refused exits): give up
        if controller.operator_driving:
            assert controller.pose is not None
            if goal is None:
                goal = controller.goal()
            action = operator.drive(controller.belief, controller.pose, goal)
            clock += operator.last_s
            operator_s += operator.last_s
            result = robot.execute(action)
            controller.learn_from_operator(action, result)
            look()
            continue
        goal = None
        decision = controller.decide()
        if decision is None:
            if controller.pending_prompt is None:
                break  # done, or nothing the controller can do
            decision = controller.pending_prompt
        if isinstance(decision, ActionDecision):
            idle = 0
            result = robot.execute(decision.action)
            controller.feedback(decision.action, result)
            if result is not MoveResult.FELL:
                look()
        elif isinstance(decision, Prompt):
            assert controller.pose is not None
            response = operator.answer(decision, controller.belief, controller.pose)
            clock += operator.last_s
            operator_s += operator.last_s
            controller.answer(decision.id, response)
        elif isinstance(decision, Tag):
            idle += 1
        elif isinstance(decision, ExitScene):
            exited = True
            break
        if idle > 1000:
            raise RuntimeError("the controller tagged 1000 times without moving")
    controller.end()
    coverage = measure_coverage(
        scene, visited=robot.visited, classified=controller.belief.classified
    )
    victims = set(scene.victims)
    tags = [t.cell for t in controller.tagged]
    found = len(victims & set(tags))
    own = [t.cell for t in controller.tagged if not t.by_operator]
    return EpisodeResult(
        steps=robot.steps,
        fully_explored=coverage.fully_explored,
        coverage=float(coverage.fraction),
        collisions=dict(sorted((kind.name.lower(), n) for kind, n in robot.collisions.items())),
        victims_found=found,
        victims_total=len(victims),
        false_tags=sum(1 for c in tags if c not in victims),
        hc_requests=controller.hc_requests,
        operator_moves=controller.operator_moves,
        exited=exited,
        fell=robot.fallen,
        reward=float(controller.total_reward),
        operator_s=operator_s,
        robot_found=len(victims & set(own)),
        robot_false_tags=sum(1 for c in own if c not in victims),
        tags=tags,
        own_tags=own,
    )
