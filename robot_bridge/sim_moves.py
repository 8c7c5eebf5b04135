"""The robot's language and the simulator's, mapped once: an ``Action`` is a ``sim.Move``, a
move's ``sim.Outcome`` is a ``MoveResult``. The simulator driver, the serial emulator and
the lab's episodes all step their ``World`` through ``step``."""

from __future__ import annotations

from types import MappingProxyType

from robot_bridge.types import Action, MoveResult
from sim.world import Move, Outcome, World

__all__ = ["MOVE_OF", "RESULT_OF", "step"]

MOVE_OF = MappingProxyType(
    {
        Action.FORWARD: Move.FORWARD,
        Action.BACKWARD: Move.BACKWARD,
        Action.ROTATE_LEFT: Move.ROTATE_LEFT,
        Action.ROTATE_RIGHT: Move.ROTATE_RIGHT,
    }
)
"""Every action but ``STOP``, which is no move of the world (it ends one under way)."""

RESULT_OF = MappingProxyType(
    {
        Outcome.DONE: MoveResult.DONE,
        Outcome.COLLIDED: MoveResult.COLLIDED,
        Outcome.STUCK: MoveResult.STUCK,
        Outcome.FELL: MoveResult.FELL,
    }
)
"""Every outcome of the world; ``BLOCKED`` and ``STOPPED`` come from a driver, never from it."""


def step(world: World, action: Action) -> MoveResult:
    """Make ``action`` in ``world``; how it ended, in the robot's language."""
    return RESULT_OF[world.step(MOVE_OF[action]).outcome]
