"""The rule for an operator's forward move into a known obstacle (``--into-obstacle``).

Before a teleop ``FORWARD`` is queued, the runtime asks ``ForwardGuard.check`` with the way
ahead (``server.deliberation.ahead.look_ahead``). ``allow``: it goes. ``refuse``: a move into
a known obstacle is refused, saying why. ``confirm`` (the default): the first such press is
refused with the reason and the way to go on; the same operator pressing forward again
from the same pose within ``confirm_s`` drives into it. Only ``FORWARD`` is ever looked at:
a stop, a turn or a backward move is never held by this rule.
"""

from __future__ import annotations

import enum
from collections.abc import Callable

from robot_bridge.types import Action, Pose
from server.control import Client
from server.deliberation.ahead import AheadCheck
from server.errors import CommandError

__all__ = ["ForwardGuard", "IntoObstacle"]


class IntoObstacle(enum.Enum):
    """What an operator's forward move into a known obstacle does."""

    CONFIRM = "confirm"
    REFUSE = "refuse"
    ALLOW = "allow"


class ForwardGuard:
    """Applies the ``rule`` (see the module); ``clock`` times the confirmation window."""

    def __init__(self, rule: IntoObstacle, confirm_s: float, clock: Callable[[], float]) -> None:
        self.rule = rule
        self.confirm_s = confirm_s
        self.clock = clock
        self._asked: tuple[Client, Pose | None, float] | None = None
        self.confirmed = 0
        """Forward moves into a known obstacle that an operator confirmed."""

    def check(self, client: Client, action: Action, ahead: AheadCheck, pose: Pose | None) -> None:
        """Raise ``CommandError`` when ``action`` may not go now (see the module)."""
        if action is not Action.FORWARD or not ahead.blocked or self.rule is IntoObstacle.ALLOW:
            return
        if self.rule is IntoObstacle.REFUSE:
            raise CommandError(
                f"Forward refused: {ahead.reason}, and the robot would collide. This console "
                "does not drive into known obstacles: turn or back up.",
                code="obstacle_ahead",
            )
        now = self.clock()
        asked = self._asked
        same = asked is not None and asked[0] is client and asked[1] == pose
        if same and asked is not None and now - asked[2] <= self.confirm_s:
            self._asked = None
            self.confirmed += 1
            return
        self._asked = (client, pose, now)
        raise CommandError(
            f"Blocked ahead: {ahead.reason}. Press forward again within "
            f"{self.confirm_s:g} s to drive into it anyway.",
            code="confirm_obstacle",
        )
