"""How the controller conducts itself, whatever picks its targets: ``ControllerConfig``."""

from __future__ import annotations

from dataclasses import dataclass, field

from server.deliberation.checks import check_count, check_instance, check_number
from server.deliberation.decisions import PromptKind
from server.deliberation.errors import ConfigError
from server.deliberation.rewards import Rewards
from server.deliberation.terrain import TerrainThresholds
from server.deliberation.victims import VictimParams

__all__ = ["ControllerConfig"]


@dataclass(frozen=True, slots=True)
class ControllerConfig:
    """The controller's settings; the defaults are the console's.

    ``stuck_after``: consecutive slips that count as stuck, 2 — one slip is the rubble's
    15 % chance, two in a row (2 %) means the robot needs help. ``autonomous_tag_p``: in
    autonomous mode, an uncertain victim is tagged at or above this ``p``, 0.5 (the middle of
    the uncertain band), else dismissed. ``rewards``: what the brain earns (Table I);
    ``victims``: the numbers of ``p = f(h, s)``; ``terrain``: the limits that classify the
    cell ahead. ``ask``: the prompt kinds put to an operator in semi_auto, all three by
    default; a kind left out is decided as in autonomous mode (an uncertain victim settled by
    ``autonomous_tag_p``, the robot's own direction, no take-over: a study condition's
    ``prompts.ask``). A bad value is a ``ConfigError`` naming the field.
    """

    stuck_after: int = 2
    autonomous_tag_p: float = 0.5
    rewards: Rewards = field(default_factory=Rewards)
    victims: VictimParams = field(default_factory=VictimParams)
    terrain: TerrainThresholds = field(default_factory=TerrainThresholds)
    ask: frozenset[PromptKind] = frozenset(PromptKind)

    def __post_init__(self) -> None:
        owner = type(self).__name__
        check_count(owner, "stuck_after", self.stuck_after, least=1)
        check_number(owner, "autonomous_tag_p", self.autonomous_tag_p, low=0.0, high=1.0)
        check_instance(owner, "rewards", self.rewards, Rewards)
        check_instance(owner, "victims", self.victims, VictimParams)
        check_instance(owner, "terrain", self.terrain, TerrainThresholds)
        if not isinstance(self.ask, frozenset) or not all(
            isinstance(kind, PromptKind) for kind in self.ask
        ):
            raise ConfigError(
                f"{owner}.ask = {self.ask!r}: give a frozenset of PromptKind "
                f"({', '.join(k.value for k in PromptKind)})"
            )
