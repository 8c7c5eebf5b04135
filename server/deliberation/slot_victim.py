"""A learned slot of the product controller (issue 16, point 2): the call on a possible victim.

When the robot stands next to a possible victim and faces it (its best view), it must call
it: **tag** it itself, **dismiss** it, or **ask** the operator to confirm (a prompt: it costs
the operator's time, and the operator can be wrong too). The paper's rule decides from ``p``
alone (tag above 0.7, dismiss below 0.3, ask between: ``victims.call``). With warm objects
inside the human band (radiators, pipes, embers: ``docs/scenes.md``, heat options) ``p``
separates victims from the rest no better than chance, and what would separate them — the
shape of the warm region in the image — is in no written rule. This module gives that call
to a learner: a tabular contextual bandit over what the robot's own thermal image shows
(``SlotState``: ``p``'s band and the warm region's height, whether it reaches the floor in
front, whether it is wide). No ground truth enters the state;
the truth only scores the calls in training (``server.lab.slot_training``).

Callers (``VictimSlot``): ``ThresholdRule``, the hand rules on ``p`` (``HAND_RULES``);
``LearnedSlot``, greedy over a trained table (``SlotTable``; the paper's rule where it knows
too little); ``ExploringSlot``, uniform random calls for training. ``SlotRun``: one
controller's states and calls, each made once per candidate and kept. No I/O, no clock.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from robot_bridge.types import Pose
from server.deliberation.tracker import Candidate
from server.deliberation.victims import VictimCall, VictimParams, human_band

__all__ = [
    "ACTIONS",
    "HAND_RULES",
    "N_STATES",
    "ExploringSlot",
    "LearnedSlot",
    "SlotRun",
    "SlotState",
    "SlotTable",
    "ThresholdRule",
    "VictimSlot",
    "call_reward",
    "slot_state",
]

Cell = tuple[int, int]
ACTIONS: tuple[VictimCall, ...] = (VictimCall.TAG, VictimCall.DISMISS, VictimCall.ASK)
"""The slot's choices, in table order."""
ROW_BINS = (0, 1, 4, 9, 16)
"""Lower edges of the warm region's height bins (image rows): none, 1–3, 4–8, 9–15, ≥ 16."""
WIDE_COLUMNS = 15
"""A region this many columns wide (of 32) is wide: a whole body or a heap of embers one cell
away spans 20–26, a buried victim's patch about 10."""
N_STATES = 3 * len(ROW_BINS) * 2 * 2


@dataclass(frozen=True, slots=True)
class SlotState:
    """What the robot's thermal image shows at a candidate's best view, discretised.

    ``p_band``: 0 below ``dismiss_below``, 1 between, 2 above ``tag_above`` (``p`` of that
    view); ``rows``: the height bin (``ROW_BINS``) of the largest human-band region (rim
    pixels of something hotter dropped, as ``estimate_victim`` does); ``floor``: that region
    reaches the image's bottom row (it lies on the floor just ahead, as a person does, not
    on a wall); ``wide``: that region spans at least ``WIDE_COLUMNS`` of the image's columns
    (a whole body or a heap across the view, not a patch).
    """

    p_band: int
    rows: int
    floor: bool
    wide: bool

    def __post_init__(self) -> None:
        if not (0 <= self.p_band < 3 and 0 <= self.rows < len(ROW_BINS)):
            raise ValueError(f"SlotState {self}: p_band in 0..2, rows in 0..{len(ROW_BINS) - 1}")

    @property
    def index(self) -> int:
        """Its row in a ``SlotTable``."""
        return ((self.p_band * len(ROW_BINS) + self.rows) * 2 + self.floor) * 2 + self.wide

    @classmethod
    def of_index(cls, index: int) -> SlotState:
        """The state of table row ``index``."""
        if not 0 <= index < N_STATES:
            raise ValueError(f"slot state {index!r}: rows run from 0 to {N_STATES - 1}")
        rest, wide = divmod(index, 2)
        rest, floor = divmod(rest, 2)
        p_band, rows = divmod(rest, len(ROW_BINS))
        return cls(p_band, rows, bool(floor), bool(wide))

    def describe(self) -> str:  # in words, for the docs and the report
        band = ("p < 0.3", "0.3 ≤ p ≤ 0.7", "p > 0.7")[self.p_band]
        edges = [*ROW_BINS[1:], None]
        lo, hi = ROW_BINS[self.rows], edges[self.rows]
        rows = "no region" if self.rows == 0 else f"{lo}–{hi - 1} rows" if hi else f"≥ {lo} rows"
        return (
            f"{band}, {rows}, {'on the floor' if self.floor else 'off the floor'}"
            f"{', wide' if self.wide else ', narrow'}"
        )


def _largest_region(mask: np.ndarray) -> np.ndarray:
    """(row, column) of each pixel of ``mask``'s largest 8-connected region (none: 0 × 2)."""
    seen = np.zeros(mask.shape, dtype=bool)
    best: list[tuple[int, int]] = []
    h, w = mask.shape
    for y0, x0 in zip(*np.nonzero(mask), strict=True):
        if seen[y0, x0]:
            continue
        rows: list[tuple[int, int]] = []
        queue = deque([(int(y0), int(x0))])
        seen[y0, x0] = True
        while queue:
            y, x = queue.popleft()
            rows.append((y, x))
            for dy in (-1, 0, 1):
                for dx in (-1, 0, 1):
                    ny, nx = y + dy, x + dx
                    if 0 <= ny < h and 0 <= nx < w and mask[ny, nx] and not seen[ny, nx]:
                        seen[ny, nx] = True
                        queue.append((ny, nx))
        if len(rows) > len(best):
            best = rows
    return np.array(best, dtype=int).reshape(-1, 2)


def slot_state(thermal_k: np.ndarray, p: float, params: VictimParams) -> SlotState:
    """The ``SlotState`` of a best view: its image ``thermal_k`` (kelvin) and its ``p``."""
    image = np.asarray(thermal_k, dtype=np.float64)
    if image.ndim != 2 or image.size == 0:
        raise ValueError(f"thermal_k has shape {image.shape}: expected rows × columns")
    if not (isinstance(p, int | float) and 0.0 <= p <= 1.0):
        raise ValueError(f"p = {p!r}: a victim probability must be a number in [0, 1]")
    band = human_band(image, params)
    region = _largest_region(band)
    rows, cols = region[:, 0], region[:, 1]
    height = 0 if rows.size == 0 else int(rows.max() - rows.min() + 1)
    width = 0 if cols.size == 0 else int(cols.max() - cols.min() + 1)
    bin_ = max(i for i, edge in enumerate(ROW_BINS) if height >= edge)
    floor = rows.size > 0 and int(rows.max()) == image.shape[0] - 1
    p_band = 0 if p < params.dismiss_below else 2 if p > params.tag_above else 1
    return SlotState(p_band, bin_, bool(floor), width >= WIDE_COLUMNS)


class VictimSlot(Protocol):
    """Who makes the call: ``choose`` among ``allowed`` (``ACTIONS``, ask only where an
    operator is asked), from the view's ``p`` and ``state``."""

    @property
    def name(self) -> str: ...

    def choose(
        self,
        p: float,
        state: SlotState,
        allowed: tuple[VictimCall, ...],
        rng: np.random.Generator,
    ) -> VictimCall: ...


def _settle(call: VictimCall, p: float, allowed: tuple[VictimCall, ...]) -> VictimCall:
    """An ask where no operator is asked: tag at ``p`` ≥ 0.5, else dismiss."""
    if call in allowed:
        return call
    return VictimCall.TAG if p >= 0.5 else VictimCall.DISMISS


@dataclass(frozen=True, slots=True)
class ThresholdRule:
    """A hand rule on ``p``: dismiss below ``low``, tag above ``high``, ask from one to the
    other (both included). The paper's is (0.3, 0.7)."""

    name: str
    low: float
    high: float

    def __post_init__(self) -> None:
        if not 0.0 <= self.low <= self.high <= 1.0:
            raise ValueError(f"ThresholdRule {self.name}: need 0 ≤ low ≤ high ≤ 1")

    def choose(
        self, p: float, state: SlotState, allowed: tuple[VictimCall, ...], rng: Any
    ) -> VictimCall:
        """The rule's call."""
        call = (
            VictimCall.DISMISS
            if p < self.low
            else VictimCall.TAG
            if p > self.high
            else VictimCall.ASK
        )
        return _settle(call, p, allowed)


PAPER_RULE = ThresholdRule("paper", 0.3, 0.7)
HAND_RULES: dict[str, ThresholdRule] = {
    rule.name: rule
    for rule in (
        PAPER_RULE,
        ThresholdRule("alone", 0.5, 0.5),  # never asks: tag at p > 0.5, else dismiss
        ThresholdRule("ask-all", 0.3, 1.0),  # never tags itself: asks from p = 0.3 up
        ThresholdRule("tag-all", 0.3, 0.3),  # tags everything from p = 0.3 up, never asks
    )
}
"""Today's rule (``paper``) and the alternatives a designer would try, by name."""


@dataclass(frozen=True, slots=True)
class ExploringSlot:
    """Training: a uniform random call among those allowed."""

    name: str = "exploring"

    def choose(
        self, p: float, state: SlotState, allowed: tuple[VictimCall, ...], rng: Any
    ) -> VictimCall:
        """A random call."""
        return allowed[int(rng.integers(len(allowed)))]


@dataclass(frozen=True, slots=True)
class LearnedSlot:
    """Greedy over a trained table: per state, the allowed call of the highest mean reward,
    when each allowed call was tried at least ``min_count`` times there; else ``fallback``'s
    call (a state training rarely saw). ``means`` and ``counts``: ``N_STATES`` rows of one
    value per ``ACTIONS``."""

    means: tuple[tuple[float, ...], ...]
    counts: tuple[tuple[int, ...], ...]
    min_count: int = 5
    fallback: ThresholdRule = PAPER_RULE
    name: str = "learned"

    def __post_init__(self) -> None:
        if len(self.means) != N_STATES or len(self.counts) != N_STATES:
            raise ValueError(f"LearnedSlot: {N_STATES} rows of means and counts expected")
        for row in (*self.means, *self.counts):
            if len(row) != len(ACTIONS):
                raise ValueError(f"LearnedSlot: every row holds {len(ACTIONS)} values")
        if self.min_count < 1:
            raise ValueError(f"LearnedSlot.min_count = {self.min_count!r}: at least 1")

    def greedy(self, state: SlotState, allowed: tuple[VictimCall, ...]) -> VictimCall | None:
        """The table's call in ``state``, ``None`` where it knows too little."""
        i = state.index
        tried = [a for a in allowed if self.counts[i][ACTIONS.index(a)] >= self.min_count]
        if len(tried) < len(allowed):
            return None
        return max(tried, key=lambda a: self.means[i][ACTIONS.index(a)])

    def choose(
        self, p: float, state: SlotState, allowed: tuple[VictimCall, ...], rng: Any
    ) -> VictimCall:
        """The table's call, or the fallback's."""
        call = self.greedy(state, allowed)
        return call if call is not None else self.fallback.choose(p, state, allowed, rng)

    def p_only(self) -> LearnedSlot:
        """The ablation: the same samples pooled by ``p``'s band alone (each state gets its
        band's counts and mean rewards), i.e. the bandit without the image's shape."""
        sums = np.array(self.means) * np.array(self.counts)
        counts = np.array(self.counts)
        bands = np.array([SlotState.of_index(i).p_band for i in range(N_STATES)])
        means, pooled = np.zeros_like(sums), np.zeros_like(counts)
        for band in range(3):
            rows = bands == band
            n = counts[rows].sum(axis=0)
            means[rows] = sums[rows].sum(axis=0) / np.maximum(n, 1)
            pooled[rows] = n
        return LearnedSlot(
            means=tuple(tuple(float(v) for v in row) for row in means),
            counts=tuple(tuple(int(v) for v in row) for row in pooled),
            min_count=self.min_count,
            fallback=self.fallback,
            name=f"{self.name}-p-only",
        )

    def as_dict(self) -> dict[str, Any]:
        """JSON-able: the table, with each state in words."""
        return {
            "slot": "victim-call",
            "actions": [a.value for a in ACTIONS],
            "min_count": self.min_count,
            "fallback": [self.fallback.name, self.fallback.low, self.fallback.high],
            "states": [
                {
                    "index": i,
                    "state": SlotState.of_index(i).describe(),
                    "means": list(self.means[i]),
                    "counts": list(self.counts[i]),
                }
                for i in range(N_STATES)
            ],
        }

    @classmethod
    def from_dict(cls, data: Any, *, source: str = "the slot table") -> LearnedSlot:
        """Read ``as_dict``'s output back; ``ValueError`` says what is wrong."""
        try:
            if data["slot"] != "victim-call":
                raise ValueError(f"slot {data['slot']!r} is not 'victim-call'")
            if data["actions"] != [a.value for a in ACTIONS]:
                raise ValueError(f"actions {data['actions']!r}: expected tag, dismiss, ask")
            rows = sorted(data["states"], key=lambda s: int(s["index"]))
            name, low, high = data["fallback"]
            return cls(
                means=tuple(tuple(float(v) for v in s["means"]) for s in rows),
                counts=tuple(tuple(int(v) for v in s["counts"]) for s in rows),
                min_count=int(data["min_count"]),
                fallback=ThresholdRule(str(name), float(low), float(high)),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{source}: not a victim-call slot table ({exc})") from None


@dataclass(slots=True)
class SlotTable:
    """The bandit's running sums: per state and call, the rewards seen and how many."""

    sums: np.ndarray = field(default_factory=lambda: np.zeros((N_STATES, len(ACTIONS))))
    counts: np.ndarray = field(
        default_factory=lambda: np.zeros((N_STATES, len(ACTIONS)), dtype=np.int64)
    )

    def add(self, state: SlotState, call: VictimCall, reward: float) -> None:
        """One call's reward."""
        if not math.isfinite(reward):
            raise ValueError(f"reward {reward!r} is not finite")
        j = ACTIONS.index(call)
        self.sums[state.index, j] += reward
        self.counts[state.index, j] += 1

    def learned(self, *, min_count: int = 5) -> LearnedSlot:
        """The greedy slot over the means so far."""
        means = np.divide(self.sums, np.maximum(self.counts, 1))
        return LearnedSlot(
            means=tuple(tuple(float(v) for v in row) for row in means),
            counts=tuple(tuple(int(v) for v in row) for row in self.counts),
            min_count=min_count,
        )


def call_reward(call: VictimCall, *, tagged: bool, victim: bool, call_cost: float) -> float:
    """What one call earned, as the objective counts it: +1 for a victim tagged, −1 for a
    tag of anything else (whoever tagged: the robot, or the operator asked), 0 for a
    dismissal; an ask costs ``call_cost`` on top (the operator's time)."""
    value = (1.0 if victim else -1.0) if tagged else 0.0
    return value - (call_cost if call is VictimCall.ASK else 0.0)


class SlotRun:
    """One controller's use of a ``VictimSlot``: the state at each candidate's best view
    (``note``) and the call on it, made once and kept (``call``); ``calls`` in order."""

    def __init__(self, slot: VictimSlot, params: VictimParams, *, seed: int) -> None:
        self.slot = slot
        self.params = params
        self.rng = np.random.default_rng([seed, 0x5107])
        self.states: dict[Cell, SlotState] = {}
        self.calls: dict[Cell, tuple[SlotState, VictimCall, float]] = {}

    def note(self, cell: Cell, thermal_k: np.ndarray, p: float) -> None:
        """The robot sees ``cell`` from its best view: ``thermal_k``, with ``p``."""
        if cell not in self.calls:
            self.states[cell] = slot_state(thermal_k, p, self.params)

    def see(self, candidates: Mapping[Cell, Candidate], pose: Pose, thermal_k: np.ndarray) -> None:
        """After a frame: ``note`` the candidate the robot faces, once it judged it."""
        facing = candidates.get(pose.ahead())
        if facing is not None and facing.adjacent_p is not None:
            self.note(facing.cell, thermal_k, facing.adjacent_p)

    def call(self, cell: Cell, p: float, *, can_ask: bool) -> VictimCall | None:
        """The call on ``cell`` (made the first time, then kept); ``None`` before its best
        view was seen."""
        if cell in self.calls:
            return self.calls[cell][1]
        state = self.states.get(cell)
        if state is None:
            return None
        allowed = ACTIONS if can_ask else ACTIONS[:2]
        made = self.slot.choose(p, state, allowed, self.rng)
        self.calls[cell] = (state, made, p)
        return made
