"""How the controller conducts itself, whatever picks its targets: ``ControllerConfig``."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

from server.deliberation.checks import check_count, check_flag, check_instance, check_number
from server.deliberation.decisions import PromptKind
from server.deliberation.errors import ConfigError
from server.deliberation.rewards import Rewards
from server.deliberation.slot_victim import VictimSlot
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
    cell ahead. ``ask``: the prompt kinds put to an operator in semi_auto, all three by
    default; a kind left out is decided as in autonomous mode (an uncertain victim settled by
    ``autonomous_tag_p``, the robot's own direction, no take-over: a study condition's
    ``prompts.ask``).
    ``prompt_wait``: what the robot does while a prompt waits for its answer —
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
    ask: frozenset[PromptKind] = frozenset(PromptKind)
    prompt_wait: PromptWait = "wait"
    ask_direction_on_tie: bool = False
    victim_slot: VictimSlot | None = None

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
        if self.prompt_wait not in PROMPT_WAITS:
            raise ConfigError(
                f"{owner}.prompt_wait = {self.prompt_wait!r}: expected one of "
                f"{', '.join(PROMPT_WAITS)}"
            )
        check_flag(owner, "ask_direction_on_tie", self.ask_direction_on_tie)
        if self.victim_slot is not None and not callable(getattr(self.victim_slot, "choose", None)):
            raise ConfigError(
                f"{owner}.victim_slot = {self.victim_slot!r}: give a VictimSlot "
                "(server.deliberation.slot_victim: a ThresholdRule or a LearnedSlot) or None"
            )


@dataclass(frozen=True, slots=True)
class PromptPolicy:
    """What a study condition changes of the console's ``ControllerConfig`` (its
    ``prompts``): the kinds asked (``ask``), the uncertain band of ``p`` (``dismiss_below``,
    ``tag_above``), ``stuck_after`` and ``autonomous_tag_p``; a field left ``None`` keeps the
    console's. ``apply`` checks the result as ``ControllerConfig`` and ``VictimParams`` do."""

    ask: frozenset[PromptKind] | None = None
    dismiss_below: float | None = None
    tag_above: float | None = None
    stuck_after: int | None = None
    autonomous_tag_p: float | None = None

    def apply(self, config: ControllerConfig) -> ControllerConfig:
        """``config`` with this policy's fields in place of its own."""
        victims = config.victims
        if self.dismiss_below is not None or self.tag_above is not None:
            victims = replace(
                victims,
                dismiss_below=victims.dismiss_below
                if self.dismiss_below is None
                else self.dismiss_below,
                tag_above=victims.tag_above if self.tag_above is None else self.tag_above,
            )
        return replace(
            config,
            ask=config.ask if self.ask is None else self.ask,
            stuck_after=config.stuck_after if self.stuck_after is None else self.stuck_after,
            autonomous_tag_p=config.autonomous_tag_p
            if self.autonomous_tag_p is None
            else self.autonomous_tag_p,
            victims=victims,
        )
