"""What the evaluation protocol (``server.lab.evaluation``) runs and records: the controllers by
name, the weighting cases, ``EvaluationConfig``, one run's ``RunSpec`` and its ``RunRecord``."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Literal

from server.deliberation.exploration import (
    WEIGHTING_CASES,
    ExplorationCoefficients,
    ExplorationWeights,
)
from server.deliberation.slot_victim import VictimSlot
from server.lab.episode import Measures
from server.lab.operators import OPERATORS
from sim.scene import Scene

__all__ = [
    "ATTRIBUTION",
    "CONTROLLERS",
    "CUSTOM_CASE",
    "DEFAULT_MAX_STEPS",
    "HAND_RULES",
    "LEARNED",
    "STEPS_PER_CELL",
    "ControllerName",
    "EvaluationConfig",
    "RunRecord",
    "RunSpec",
    "select_cases",
]

ControllerName = Literal[
    "maxq", "flat", "frontier", "frontier-rule", "maxq-untrained", "maxq-paper"
]
CONTROLLERS: tuple[ControllerName, ...] = (
    "maxq",
    "flat",
    "frontier",
    "frontier-rule",
    "maxq-untrained",
    "maxq-paper",
)
"""The controllers the protocol can evaluate; ``maxq``, ``flat`` and ``maxq-paper`` (the
paper-faithful MAXQ of ``server.deliberation.maxq_paper``) need a policy."""

ATTRIBUTION: tuple[ControllerName, ...] = (
    "frontier",
    "frontier-rule",
    "maxq",
    "maxq-untrained",
    "flat",
)
"""The controllers of the attribution table, in its order: the hand rules first."""

HAND_RULES: tuple[ControllerName, ...] = ("frontier", "frontier-rule")
"""The controllers that learn nothing and whose every decision is written down."""

CUSTOM_CASE = "custom"
"""The name of an extra weighting case with the operator's own w_l, w_p, w_q."""

DEFAULT_MAX_STEPS = 3000
STEPS_PER_CELL = 4
"""The default step limit: ``DEFAULT_MAX_STEPS``, or this many per cell of a larger grid."""

LEARNED = ("maxq", "flat", "maxq-paper")


def select_cases(
    spec: str, *, custom: ExplorationWeights | None = None
) -> tuple[tuple[str, ExplorationWeights], ...]:
    """The weighting cases named by ``spec``: ``"all"`` or a comma-separated list of
    ``WEIGHTING_CASES`` names, in the order given (repeats dropped); ``custom`` weights add
    a case named ``"custom"``. ``ValueError`` names an unknown case."""
    names = [part.strip() for part in spec.split(",")]
    if spec.strip() == "all":
        names = list(WEIGHTING_CASES)
    chosen: dict[str, ExplorationWeights] = {}
    for name in names:
        if name not in WEIGHTING_CASES:
            known = ", ".join(WEIGHTING_CASES)
            shown = "an empty name" if not name else repr(name)
            raise ValueError(
                f"--cases {spec!r}: {shown} is not a weighting case; give 'all' or a "
                f"comma-separated list of {known}"
            )
        chosen.setdefault(name, WEIGHTING_CASES[name])
    if custom is not None:
        chosen[CUSTOM_CASE] = custom
    return tuple(chosen.items())


@dataclass(frozen=True, slots=True)
class EvaluationConfig:
    """How to evaluate: the controller, the weighting cases (name, weights), the repeats of
    every scene × start × case, the step limit of a run, the base seed and the coefficients
    of eqs. (8)–(10), and the simulated operator who answers the prompts (``operator``:
    ``"console"``, the default, sees only what the console shows; ``"oracle"`` answers from
    the scene's truth, for comparison only). ``ValueError`` names a bad field.

    ``max_steps = None`` scales the limit with the scene (``step_limit``): 3000 steps, as in
    training (about four times what a good explorer needs on 20 × 20), or 4 per cell on a
    larger grid (nearest frontier needs about 1.8 per cell on generated 40 × 40 and 60 × 60
    scenes), so that a big scene is not cut short by a limit meant for a small one."""

    controller: ControllerName
    cases: tuple[tuple[str, ExplorationWeights], ...] = tuple(WEIGHTING_CASES.items())
    repeats: int = 6
    max_steps: int | None = None
    seed: int = 0
    coefficients: ExplorationCoefficients = field(default_factory=ExplorationCoefficients)
    operator: str = OPERATORS[0]
    victim_slot: VictimSlot | None = None
    """Who calls a possible victim from its best view (``slot_victim``; issue 16, point
    2): ``None`` keeps the paper's rule on ``p``."""

    def __post_init__(self) -> None:
        if self.operator not in OPERATORS:
            raise ValueError(
                f"operator = {self.operator!r}: expected one of {', '.join(OPERATORS)}"
            )
        if self.controller not in CONTROLLERS:
            raise ValueError(
                f"controller = {self.controller!r}: expected one of {', '.join(CONTROLLERS)}"
            )
        if not self.cases:
            raise ValueError("cases: give at least one weighting case")
        names = [name for name, _ in self.cases]
        if len(set(names)) != len(names):
            raise ValueError(f"cases {names}: every case name must be different")
        for name, weights in self.cases:
            if not isinstance(weights, ExplorationWeights):
                raise ValueError(f"case {name!r}: weights must be ExplorationWeights")
        if isinstance(self.repeats, bool) or not isinstance(self.repeats, int):
            raise ValueError(f"repeats = {self.repeats!r}: must be a whole number")
        if self.repeats < 1:
            raise ValueError(f"repeats = {self.repeats!r}: must be at least 1")
        if self.max_steps is not None and self.max_steps < 1:
            raise ValueError(f"max_steps = {self.max_steps!r}: must be at least 1")
        if not isinstance(self.coefficients, ExplorationCoefficients):
            raise ValueError("coefficients must be ExplorationCoefficients")

    @property
    def needs_policy(self) -> bool:
        """Whether the controller is a learned one (``maxq``, ``flat``)."""
        return self.controller in LEARNED

    def step_limit(self, scene: Scene) -> int:
        """The step limit of a run on ``scene``."""
        if self.max_steps is not None:
            return self.max_steps
        return max(DEFAULT_MAX_STEPS, STEPS_PER_CELL * scene.width * scene.height)

    def weights_of(self, case: str) -> ExplorationWeights:
        """The weights of the case called ``case``."""
        for name, weights in self.cases:
            if name == case:
                return weights
        raise KeyError(case)


@dataclass(frozen=True, slots=True)
class RunSpec:
    """One run of the protocol: which scene, start, case and repeat, and its seed."""

    scene: str
    start: int
    case: str
    repeat: int
    seed: int


@dataclass(frozen=True, slots=True, kw_only=True)
class RunRecord(Measures):
    """One run of the protocol: which (scene, start, case, repeat, controller, seed, step
    limit ``max_steps``) and what it did (``Measures``, and each weight's criterion:
    ``evaluation_criteria.CRITERIA``)."""

    scene: str
    start: int
    case: str
    repeat: int
    controller: str
    seed: int
    max_steps: int
    operator: str = OPERATORS[0]
    climb_moves: int = 0
    turns: int = 0
    targets: int = 0
    target_steps: float = 0.0
    target_jump: float = 0.0
    frontier_mean: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        """The record as plain JSON-able values (with the totals ``collision_total`` and
        ``missed_victims``)."""
        return {
            **asdict(self),
            "collision_total": self.collision_total,
            "missed_victims": self.missed_victims,
        }
