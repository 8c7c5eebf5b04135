"""A simulated operator's judgement from what the console shows: its parameters
(``OperatorModel``) and the answers it gives to the robot's prompts.

Shared by the study's simulated participants (``server.study.operators``, a client of the
console's messages) and the lab's evaluation operator (``server.lab.operators``, fed the
robot's prompts and belief map): one copy of the rules, so that a study and an evaluation
make the same mistakes. A victim prompt is judged from its evidence only (the thermal crop
the prompt carries, else its ``p``), a take-over accepted, a direction read off a map; each
judgement is wrong with chance ``answer_error``; each answer takes a log-normal reaction
time. Never given the scene. Not the robot's mind: no controller decision calls it.

Decision code only: no I/O, no clock (the caller waits ``reaction_time`` on its own clock).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from robot_bridge.types import Heading, Pose
from server.deliberation.decisions import PromptResponse

__all__ = [
    "OperatorModel",
    "answer_direction",
    "answer_takeover",
    "answer_victim",
    "heading_to",
    "reaction_time",
    "victim_in_evidence",
    "wrong",
]


@dataclass(frozen=True, slots=True)
class OperatorModel:
    """A simulated participant's parameters (docs/studies.md lists each with its reason).

    Times are seconds of the console's clock, drawn from a log-normal distribution with the
    given median and log-spread ``time_spread``.
    """

    reaction_s: float = 2.5
    """Median time from a prompt appearing to its answer."""
    command_s: float = 1.0
    """Median time from the look after a move to the next teleop command (or tag)."""
    time_spread: float = 0.35
    """Log-normal spread (σ of the logarithm) of both times."""
    answer_error: float = 0.05
    """Chance that a judgement is wrong: a victim prompt answered the other way, a takeover
    refused, a direction other than the one meant, a tag judgement flipped."""
    heat_noise_k: float = 1.0
    """σ (kelvin) of the operator's reading of a thermal image: one offset per look."""
    human_low_k: float = 303.0
    human_high_k: float = 313.0
    """The human heat band (30–40 °C) the operator knows a person shows."""
    tag_pixels: int = 10
    """Teleop: pixels in the human band, facing something that is not open ground, at which
    the operator judges a victim lies in the cell ahead (a mostly buried victim one cell
    away shows 12)."""
    view_cells: int = 3
    """The operator registers the console's map only this close (cells) to the robot."""
    drive_error: float = 0.03
    """Chance that a teleop command is another primitive than the one meant."""
    gives_up_after: int = 4
    """Failed moves into one cell after which the operator stops trying to reach it."""

    def __post_init__(self) -> None:
        for name in ("reaction_s", "command_s", "time_spread", "heat_noise_k"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ValueError(f"OperatorModel.{name} = {value!r}: must be a number ≥ 0")
        for name in ("answer_error", "drive_error"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0 <= value <= 1):
                raise ValueError(f"OperatorModel.{name} = {value!r}: a chance, from 0 to 1")
        if not self.human_low_k < self.human_high_k:
            raise ValueError(
                f"OperatorModel: human_low_k = {self.human_low_k!r} must be below "
                f"human_high_k = {self.human_high_k!r}"
            )
        for name in ("tag_pixels", "view_cells", "gives_up_after"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"OperatorModel.{name} = {value!r}: a whole number ≥ 0")

    def as_dict(self) -> dict[str, Any]:
        """Every parameter by name (the run's record and the report show them)."""
        return dataclasses.asdict(self)


def reaction_time(median_s: float, model: OperatorModel, rng: np.random.Generator) -> float:
    """A log-normal time with median ``median_s`` and log-spread ``model.time_spread``."""
    return float(median_s * math.exp(model.time_spread * rng.standard_normal()))


def wrong(model: OperatorModel, rng: np.random.Generator) -> bool:
    """Whether this judgement is wrong (chance ``model.answer_error``)."""
    return bool(rng.random() < model.answer_error)


def victim_in_evidence(
    kelvin: Sequence[float] | np.ndarray | None,
    p: float | None,
    model: OperatorModel,
    rng: np.random.Generator,
) -> bool:
    """A victim prompt judged from its evidence, before any slip: the crop's hottest pixel,
    as the operator reads it (one offset of σ ``heat_noise_k``), lies in the human band; no
    crop: ``p`` ≥ 0.5."""
    values = np.zeros(0) if kelvin is None else np.asarray(kelvin, dtype=np.float64).ravel()
    if values.size == 0:
        return p is not None and float(p) >= 0.5
    hottest = float(np.max(values)) + float(model.heat_noise_k * rng.standard_normal())
    return model.human_low_k <= hottest <= model.human_high_k


def answer_victim(
    kelvin: Sequence[float] | np.ndarray | None,
    p: float | None,
    model: OperatorModel,
    rng: np.random.Generator,
) -> PromptResponse:
    """``TAG`` or ``REJECT``: ``victim_in_evidence``, flipped when the judgement is wrong."""
    victim = victim_in_evidence(kelvin, p, model, rng)
    if wrong(model, rng):
        victim = not victim
    return PromptResponse.TAG if victim else PromptResponse.REJECT


def answer_takeover(model: OperatorModel, rng: np.random.Generator) -> PromptResponse:
    """``TAKE_CONTROL``, or ``REJECT`` when the judgement is wrong."""
    return PromptResponse.REJECT if wrong(model, rng) else PromptResponse.TAKE_CONTROL


def answer_direction(
    meant: PromptResponse, model: OperatorModel, rng: np.random.Generator
) -> PromptResponse:
    """The direction meant, or (a wrong judgement) one of the three others at random."""
    if wrong(model, rng):
        others = [h for h in ("N", "E", "S", "W") if h != meant.value]
        return PromptResponse(others[int(rng.integers(len(others)))])
    return meant


def heading_to(pose: Pose, cell: tuple[int, int] | None) -> PromptResponse:
    """The heading of the larger offset from ``pose`` to ``cell`` (``None``: the heading
    the robot faces): the direction an operator reads off the map."""
    if cell is None:
        return PromptResponse(pose.heading.name)
    tx, ty = cell
    east, north = tx - pose.x, pose.y - ty
    if abs(east) > abs(north):
        heading = Heading.E if east > 0 else Heading.W
    else:
        heading = Heading.N if north > 0 else Heading.S
    return PromptResponse(heading.name)
