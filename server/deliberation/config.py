"""How the controller conducts itself, whatever picks its targets: ``ControllerConfig``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from server.deliberation.checks import check_count, check_flag, check_instance, check_number
from server.deliberation.errors import ConfigError
from server.deliberation.rewards import Rewards
from server.deliberation.terrain import TerrainThresholds
from server.deliberation.victims import VictimParams

__all__ = ["PROMPT_WAITS", "ControllerConfig", "PromptWait"]

PromptWait = Literal["wait", "park"]
PROMPT_WAITS: tuple[PromptWait, ...] = ("wait", "park")


@dataclass(frozen=True, slots=True)
class ControllerConfig:
    """The controller's settings; the defaults are the console's.

    ``stuck_after``: consecutive slips that count as stuck, 2 — one slip is the rubble's
    15 % chance, two in a row (2 %) means the robot needs help. ``autonomous_tag_p``: in
    autonomous mode, an uncertain victim is tagged at or above this ``p``, 0.5 (the middle of
    the uncertain band), else dismissed. ``rewards``: what the brain earns (Table I);
    ``victims``: the numbers of ``p = f(h, s)``; ``terrain``: the limits that classify the
    cell ahead. ``prompt_wait``: what the robot does while a prompt waits for its answer —
    ``"wait"`` (the paper's hand-over: it stands until the answer comes) or ``"park"`` (a
    victim or direction prompt is set aside and the robot goes on exploring; the answer is
    applied when it comes; a take-over still waits, the robot being stuck).
    ``ask_direction_on_tie``: in semi_auto, a new exploration target whose two best regions
    are a toss-up (``DirectionPicker.ambiguity``) is the operator's to choose (the paper's
    level-2 HC of NUR: the robot cannot tell the direction itself); off, whether to ask is
    left to the brain (the lab's training and evaluation). A bad value is a ``ConfigError``
    naming the field.
    """

    stuck_after: int = 2
    autonomous_tag_p: float = 0.5
    rewards: Rewards = field(default_factory=Rewards)
    victims: VictimParams = field(default_factory=VictimParams)
    terrain: TerrainThresholds = field(default_factory=TerrainThresholds)
    prompt_wait: PromptWait = "wait"
    ask_direction_on_tie: bool = False

    def __post_init__(self) -> None:
        owner = type(self).__name__
        check_count(owner, "stuck_after", self.stuck_after, least=1)
        check_number(owner, "autonomous_tag_p", self.autonomous_tag_p, low=0.0, high=1.0)
        check_instance(owner, "rewards", self.rewards, Rewards)
        check_instance(owner, "victims", self.victims, VictimParams)
        check_instance(owner, "terrain", self.terrain, TerrainThresholds)
        if self.prompt_wait not in PROMPT_WAITS:
            raise ConfigError(
                f"{owner}.prompt_wait = {self.prompt_wait!r}: expected one of "
                f"{', '.join(PROMPT_WAITS)}"
            )
        check_flag(owner, "ask_direction_on_tie", self.ask_direction_on_tie)
