"""The settings of direction-based exploration (paper Sec. V, eqs. 8–10): the coefficients
``ExplorationCoefficients`` and the operator's weights ``ExplorationWeights``.

The paper's rules for the coefficients (l1 > l2 > l3 > 1 and so on) are enforced; a broken
rule is a ``ValueError`` naming the coefficient, the rule and the values.
``WEIGHTING_CASES`` are the four weightings of the paper's evaluation (Sec. VI-B).
``SteeringGains`` and ``steering_strengths`` say how much a weight that stands above the
others steers the target choice (``steering``, issue 16 point 6).
"""

from __future__ import annotations

import math
import types
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

__all__ = [
    "WEIGHTING_CASES",
    "ExplorationCoefficients",
    "ExplorationWeights",
    "SteeringGains",
    "steering_strengths",
]


def _as_numbers(name: str, values: object, count: int) -> tuple[float, ...]:
    """``values`` as ``count`` finite floats, or a ``ValueError`` naming the coefficient."""
    if not isinstance(values, Iterable) or isinstance(values, str | bytes):
        raise ValueError(
            f"exploration coefficient {name} = {values!r} must be a sequence of {count} numbers"
        )
    items = tuple(values)
    if len(items) != count:
        raise ValueError(
            f"exploration coefficient {name} = {items!r} must have {count} values, not {len(items)}"
        )
    numbers: list[float] = []
    for index, item in enumerate(items, start=1):
        if isinstance(item, bool) or not isinstance(item, int | float | np.integer | np.floating):
            raise ValueError(
                f"exploration coefficient {name}{index} = {item!r} in {name} = {items!r} "
                "is not a number"
            )
        if not math.isfinite(float(item)):
            raise ValueError(
                f"exploration coefficient {name}{index} = {item!r} in {name} = {items!r} "
                "is not finite"
            )
        numbers.append(float(item))
    return tuple(numbers)


def _check_decreasing(name: str, values: tuple[float, ...], equation: str) -> None:
    """Enforce ``name1 > name2 > ... > 1`` (eqs. 8–10)."""
    rule = " > ".join(f"{name}{i}" for i in range(1, len(values) + 1)) + " > 1"
    for i in range(len(values) - 1):
        if not values[i] > values[i + 1]:
            raise ValueError(
                f"exploration coefficient {name} = {values} breaks the paper's rule {rule} "
                f"({equation}): {name}{i + 1} = {values[i]:g} is not greater than "
                f"{name}{i + 2} = {values[i + 1]:g}"
            )
    if not values[-1] > 1:
        raise ValueError(
            f"exploration coefficient {name} = {values} breaks the paper's rule {rule} "
            f"({equation}): {name}{len(values)} = {values[-1]:g} is not greater than 1"
        )


@dataclass(frozen=True, slots=True)
class ExplorationCoefficients:
    """The coefficients of eqs. (8)–(10); the defaults are PAPER.md's values.

    ``l`` = (l1, l2, l3) of the terrain coefficient ω (eq. 8), ``p`` = (p1, …, p4) of the
    neighbours coefficient λ (eq. 9), ``q`` = (q1, …, q4) of the travel coefficient δ and
    ``d`` = (d1, …, d4) its distance thresholds in cells (eq. 10). The paper requires
    l1 > l2 > l3 > 1, p1 > p2 > p3 > p4 > 1, q1 > q2 > q3 > q4 > 1 and (ours, for the bands
    to mean anything) 0 < d1 < d2 < d3 < d4; a ``ValueError`` names the coefficient and the
    rule broken. Table II's values are not in our copy of the paper; any values meeting the
    rules give the same directions in the paper's argument. ``d`` = (3, 6, 12, 24) cells is
    our choice for 20×20 simulated scenes (the physical runs used 1.5, 3, 6, 12).
    """

    l: tuple[float, float, float] = (4.0, 3.0, 2.0)  # noqa: E741 — the paper's symbol
    p: tuple[float, float, float, float] = (5.0, 4.0, 3.0, 2.0)
    q: tuple[float, float, float, float] = (5.0, 4.0, 3.0, 2.0)
    d: tuple[float, float, float, float] = (3.0, 6.0, 12.0, 24.0)

    def __post_init__(self) -> None:
        l_values = _as_numbers("l", self.l, 3)
        p_values = _as_numbers("p", self.p, 4)
        q_values = _as_numbers("q", self.q, 4)
        d_values = _as_numbers("d", self.d, 4)
        _check_decreasing("l", l_values, "eq. 8")
        _check_decreasing("p", p_values, "eq. 9")
        _check_decreasing("q", q_values, "eq. 10")
        if not d_values[0] > 0:
            raise ValueError(
                f"exploration coefficient d = {d_values} breaks the rule "
                f"0 < d1 < d2 < d3 < d4 (eq. 10): d1 = {d_values[0]:g} is not positive"
            )
        for i in range(3):
            if not d_values[i] < d_values[i + 1]:
                raise ValueError(
                    f"exploration coefficient d = {d_values} breaks the rule "
                    f"0 < d1 < d2 < d3 < d4 (eq. 10): d{i + 1} = {d_values[i]:g} is not "
                    f"less than d{i + 2} = {d_values[i + 1]:g}"
                )
        object.__setattr__(self, "l", l_values)
        object.__setattr__(self, "p", p_values)
        object.__setattr__(self, "q", q_values)
        object.__setattr__(self, "d", d_values)


@dataclass(frozen=True, slots=True)
class ExplorationWeights:
    """The operator's weights: ``w_l`` scales l1–l3 (ω, eq. 8), ``w_p`` the neighbour sum
    (λ, eq. 9), ``w_q`` q1–q4 (δ, eq. 10). Each must be a positive finite number."""

    w_l: float = 1.0
    w_p: float = 1.0
    w_q: float = 1.0

    def __post_init__(self) -> None:
        for name, meaning in (
            ("w_l", "it scales l1..l3 of the terrain coefficient, eq. 8"),
            ("w_p", "it scales the neighbour sum of eq. 9"),
            ("w_q", "it scales q1..q4 of the travel coefficient, eq. 10"),
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(
                value, int | float | np.integer | np.floating
            ):
                raise ValueError(
                    f"exploration weight {name} = {value!r} is not a number; "
                    f"give a positive finite number ({meaning})"
                )
            if not (math.isfinite(float(value)) and float(value) > 0):
                raise ValueError(
                    f"exploration weight {name} = {value!r} must be a positive finite number "
                    f"({meaning})"
                )
            object.__setattr__(self, name, float(value))


WEIGHTING_CASES: Mapping[str, ExplorationWeights] = types.MappingProxyType(
    {
        "equal": ExplorationWeights(1.0, 1.0, 1.0),
        "terrain": ExplorationWeights(20.0, 1.0, 1.0),
        "neighbours": ExplorationWeights(1.0, 20.0, 1.0),
        "travel": ExplorationWeights(1.0, 1.0, 20.0),
    }
)
"""The four weighting cases of the paper's evaluation (Sec. VI-B): all weights 1, or 20 on
one of w_l ("terrain"), w_p ("neighbours"), w_q ("travel")."""


@dataclass(frozen=True, slots=True)
class SteeringGains:
    """How much a weight that stands out steers the target choice (issue 16, point 6).

    A weight's *strength* is how far it stands above the others (``steering_strengths``);
    the target picker then scores the reachable cells of interest by their plan's steps,
    with ``climb`` × the terrain strength added for every climbable cell the way passes
    over (the target itself, if climbable, is entered anyway and not charged), ``turn`` ×
    the travel strength for every 90° turn, and ``isolation`` × the neighbours strength ×
    the share of the target's 8 neighbours already explored taken off (a cell nearly
    enclosed by explored cells is a hole the robot would leave behind), and ``spread`` ×
    the neighbours strength added per cell of the target's distance from the middle of the
    cells visited so far (the explored area grows round, not in arms). All in robot steps;
    each must be a positive finite number."""

    climb: float = 2.0
    turn: float = 0.5
    isolation: float = 2.0
    spread: float = 0.25

    def __post_init__(self) -> None:
        for name in ("climb", "turn", "isolation", "spread"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(
                value, int | float | np.integer | np.floating
            ):
                raise ValueError(f"steering gain {name} = {value!r} is not a number")
            if not (math.isfinite(float(value)) and float(value) > 0):
                raise ValueError(
                    f"steering gain {name} = {value!r} must be a positive finite number"
                )
            object.__setattr__(self, name, float(value))


def steering_strengths(weights: ExplorationWeights) -> tuple[float, float, float]:
    """How far each of w_l, w_p, w_q stands above the others: ``max(0, ln w − mean ln w)``
    over the three. Equal weights (1, 1, 1 or 5, 5, 5) give (0, 0, 0): the target rule as it
    was measured; only the weights' ratios count. The paper's cases (20 on one, 1 on the
    others) give (2/3)·ln 20 ≈ 2.0 to the high one and 0 to the others."""
    logs = [math.log(w) for w in (weights.w_l, weights.w_p, weights.w_q)]
    mean = sum(logs) / 3
    s_l, s_p, s_q = (max(0.0, v - mean) for v in logs)
    # Equal weights must give exactly zero, not a rounding error of one.
    return tuple(0.0 if s < 1e-12 else s for s in (s_l, s_p, s_q))  # type: ignore[return-value]
