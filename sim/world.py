"""The simulated robot in a scene: one cell, four headings, one-cell moves and their outcomes."""

from __future__ import annotations

import enum
from collections import Counter
from dataclasses import dataclass

import numpy as np

from sim.errors import WorldError
from sim.geometry import Pose
from sim.scene import CellKind, Scene

__all__ = ["DEFAULT_STUCK_PROBABILITY", "Move", "Outcome", "StepResult", "World"]

DEFAULT_STUCK_PROBABILITY = 0.15
"""Chance that a move onto climbable rubble slips (the robot stays). Our number: the paper
gives none; 0.15 makes climbable rubble a real cost (about one retry in seven) without making
isolated regions behind it impractical. Benchmarks use this default."""


class Move(enum.IntEnum):
    """A primitive motion of the robot. Values match the MOVE ``action`` of PROTOCOL.md."""

    FORWARD = 1
    BACKWARD = 2
    ROTATE_LEFT = 3
    ROTATE_RIGHT = 4


class Outcome(enum.Enum):
    """How a move ended in the simulated world."""

    DONE = "done"
    """The robot moved one cell or turned 90°."""
    COLLIDED = "collided"
    """It drove into something it may not enter (rubble, wall, victim, decoy, hot object)
    and stayed where it was."""
    STUCK = "stuck"
    """Its wheels slipped on climbable rubble: it turned them but did not move."""
    FELL = "fell"
    """It drove over a drop. The worst outcome: the robot lies in the drop and cannot move."""


@dataclass(frozen=True, slots=True)
class StepResult:
    """The outcome of one move, the pose after it and, for a collision, what was hit."""

    outcome: Outcome
    pose: Pose
    hit: CellKind | None = None


class World:
    """A robot in a scene. All randomness (wheel slip) comes from one seeded generator.

    ``start`` is an index into ``scene.starts`` or a ``Pose`` on a passable cell.
    """

    def __init__(
        self,
        scene: Scene,
        start: int | Pose = 0,
        *,
        seed: int | None = None,
        stuck_probability: float = DEFAULT_STUCK_PROBABILITY,
    ) -> None:
        if not 0.0 <= stuck_probability <= 1.0:
            raise WorldError(f"stuck_probability {stuck_probability!r} must lie between 0 and 1")
        self.scene = scene
        self.stuck_probability = stuck_probability
        self._start = self._start_pose(start)
        self.reset(seed=seed if seed is not None else scene.seed)

    def _start_pose(self, start: int | Pose) -> Pose:
        if isinstance(start, Pose):
            if not self.scene.kind(start.x, start.y).passable:
                raise WorldError(
                    f"start {start} in scene {self.scene.name!r} is on a "
                    f"{self.scene.kind(start.x, start.y).char!r} cell; pick an open cell"
                )
            return start
        if not 0 <= start < len(self.scene.starts):
            raise WorldError(
                f"scene {self.scene.name!r} has starts 0..{len(self.scene.starts) - 1}, not {start}"
            )
        return self.scene.starts[start]

    def reset(self, *, seed: int | None = None) -> Pose:
        """Put the robot back on its start, clear every count; ``seed`` reseeds the slips."""
        self._rng = np.random.default_rng(seed)
        self.pose = self._start
        self.fallen = False
        self.steps = 0
        self.collisions: Counter[CellKind] = Counter()
        self.stuck = 0
        self.visits = np.zeros((self.scene.height, self.scene.width), dtype=np.int32)
        self.visits[self.pose.y, self.pose.x] = 1
        return self.pose

    @property
    def collision_count(self) -> int:
        """All collisions so far, of every kind."""
        return sum(self.collisions.values())

    @property
    def visited(self) -> np.ndarray:
        """Boolean mask of the cells the robot has stood in."""
        return self.visits > 0

    def step(self, move: Move) -> StepResult:
        """Carry out one move and count it. A fallen robot stays fallen (FELL)."""
        try:
            move = Move(move)
        except ValueError:
            raise WorldError(f"unknown move {move!r}; moves are 1–4 (see Move)") from None
        if self.fallen:
            return StepResult(Outcome.FELL, self.pose)
        self.steps += 1
        if move is Move.ROTATE_LEFT:
            self.pose = self.pose.turned(self.pose.heading.left())
            return StepResult(Outcome.DONE, self.pose)
        if move is Move.ROTATE_RIGHT:
            self.pose = self.pose.turned(self.pose.heading.right())
            return StepResult(Outcome.DONE, self.pose)
        x, y = self.pose.ahead(1 if move is Move.FORWARD else -1)
        kind = self.scene.kind(x, y)
        if kind is CellKind.DROP:
            self.pose = self.pose.moved(x, y)
            self.fallen = True
            self.visits[y, x] += 1
            return StepResult(Outcome.FELL, self.pose)
        if not kind.passable:
            self.collisions[kind] += 1
            return StepResult(Outcome.COLLIDED, self.pose, kind)
        if kind is CellKind.CLIMBABLE and self._rng.random() < self.stuck_probability:
            self.stuck += 1
            return StepResult(Outcome.STUCK, self.pose)
        self.pose = self.pose.moved(x, y)
        self.visits[y, x] += 1
        return StepResult(Outcome.DONE, self.pose)
