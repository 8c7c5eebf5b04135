"""Nearest-frontier exploration (Yamauchi 1997) as a controller brain: no learning.

The exploration target is always the nearest cell of interest the robot can resolve (give
the controller ``targeting.NearestFrontierPicker``, which plans it with
``frontier.nearest_frontier_plan``); the brain follows the plan's next step, and applies the
same victim rules as the learners: approach a candidate, tag above the tag threshold, ask
the operator in the uncertain band, hand over when stuck, exit when nothing is left to
explore.
"""

from __future__ import annotations

from server.deliberation.decisions import PromptKind
from server.deliberation.maxq.hierarchy import Node, Primitive, Task
from server.deliberation.situation import NavState, RelDir, Situation

__all__ = ["FrontierBrain"]


def follow(nav: NavState) -> Primitive:
    """The primitive that follows the plan's next step."""
    d = nav.direction
    if d is RelDir.AHEAD:
        return Primitive.FORWARD
    if d is RelDir.LEFT:
        return Primitive.ROTATE_LEFT
    if d is RelDir.RIGHT:
        return Primitive.ROTATE_RIGHT
    if d is RelDir.BEHIND:
        return Primitive.BACKWARD if nav.behind_free else Primitive.ROTATE_RIGHT
    raise ValueError("the plan has no next step to follow")


class FrontierBrain:
    """The nearest-frontier baseline, driven like the learners' agents."""

    learning = False
    steps_done = 0
    epsilon = 0.0

    def __init__(self) -> None:
        self.identifying = False
        self.last_path: tuple[Node, ...] = ()

    def reward(self, value: float, steps: int = 1) -> None:
        """Nothing to learn."""

    def demonstrate(
        self, primitive: Primitive, before: NavState, reward: float, after: NavState
    ) -> None:
        """Nothing to learn."""

    def end_episode(self) -> None:
        """Nothing to close."""

    def choose(self, s: Situation, *, shield: bool = False) -> Node:
        """The rule's next leaf."""
        del shield
        self.identifying = s.candidate
        node: Node
        if s.may_ask(PromptKind.TAKEOVER) and s.stuck:
            node = Task.HUMAN_NAVIGATE
        elif s.candidate and s.adjacent and s.certainty == 2:
            node = Primitive.TAG
        elif s.candidate and s.adjacent and s.certainty == 1 and s.may_ask(PromptKind.VICTIM):
            node = Task.HUMAN_IDENTIFY
        elif s.candidate and s.identify_moves:
            node = follow(s.identify_nav)
        elif not s.candidate and s.explore_moves:
            node = follow(s.explore_nav)
        else:
            node = Primitive.EXIT
        self.last_path = (node,)
        return node
