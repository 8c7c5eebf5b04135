"""What a trial's metrics are made of: the ground truth, the records of what happened
(tags, prompts, handovers, control changes), ``TrialMetrics`` and the table of scalar
measures (``MEASURES``: name, unit, definition). ``server.study.metrics`` computes them from
the event log; docs/study-metrics.md defines each."""

from __future__ import annotations

import dataclasses
import statistics
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

import sim
from server.errors import ConsoleError

__all__ = [
    "COLLISION_KINDS",
    "DRIVING_STATES",
    "MEASURES",
    "PROMPT_KINDS",
    "ControlChange",
    "EventLogError",
    "GroundTruth",
    "Handover",
    "Measure",
    "PromptRecord",
    "TagRecord",
    "TrialMetrics",
]

Cell = tuple[int, int]
DRIVING_STATES = ("robot_driving", "operator_driving", "estopped", "waiting_for_operator")
"""The buckets of a trial's time, in the order of precedence of ``_Timeline.bucket``."""
COLLISION_KINDS = ("collided", "fell")
"""The move results a ``collision`` event carries (``server.runtime.loop._FAILED``)."""
PROMPT_KINDS = ("victim", "direction", "takeover")
"""``server.deliberation.decisions.PromptKind``'s values."""


@dataclass(frozen=True, slots=True)
class Measure:
    """One scalar measure of a trial: its name (a column of the tidy CSV), unit, meaning."""

    name: str
    unit: str
    definition: str


_COUNT = "count"
MEASURES: tuple[Measure, ...] = (
    Measure("victims_found", _COUNT, "true victims tagged at least once"),
    Measure("false_tags", _COUNT, "tags that found no true victim"),
    Measure("duplicate_tags", _COUNT, "tags of a victim found already"),
    Measure("victims_missed", _COUNT, "true victims never tagged"),
    Measure("explored_percent", "%", "explorable cells known at the end (sim.coverage)"),
    Measure("collisions", _COUNT, "collision events (collided + fell)"),
    Measure("collisions_collided", _COUNT, "collision events with result collided"),
    Measure("collisions_fell", _COUNT, "collision events with result fell"),
    Measure("total_time_s", "s", "the trial's start to its end"),
    Measure("time_to_first_victim_s", "s", "the trial's start to the first victim found"),
    Measure("mean_time_to_victim_s", "s", "mean over found victims of start to first tag"),
    Measure("handovers", _COUNT, "spans in which the operator drove for the robot"),
    Measure("handover_time_s", "s", "total duration of the handovers"),
    Measure("prompts", _COUNT, "prompts opened"),
    Measure("prompt_response_mean_s", "s", "mean of prompt opened to answered"),
    Measure("prompt_response_mean_s_victim", "s", "the same, victim prompts"),
    Measure("prompt_response_mean_s_direction", "s", "the same, direction prompts"),
    Measure("prompt_response_mean_s_takeover", "s", "the same, takeover prompts"),
    Measure("operator_moves", _COUNT, "moves the operator ordered (move_finished by operator)"),
    Measure("commands_dropped", _COUNT, "teleop commands not carried out (command_dropped)"),
    Measure("teleop_commands", _COUNT, "operator_moves + commands_dropped"),
    Measure("distance_cells", "cells", "forward/backward moves that ended done"),
    Measure("distance_m", "m", "distance_cells × the session's cell side"),
    Measure("time_robot_driving_s", "s", "time the robot drove itself"),
    Measure("time_operator_driving_s", "s", "time the operator drove (teleop or takeover)"),
    Measure("time_estopped_s", "s", "time the e-stop was latched"),
    Measure("time_waiting_for_operator_s", "s", "time a prompt, fault or reconnect waited"),
)
"""Every scalar measure of ``TrialMetrics.measures()``, in its order."""


class EventLogError(ConsoleError):
    """An event log that cannot be read as one trial: names the item (seq, kind) and field."""

    code = "bad_event_log"


@dataclass(frozen=True)
class GroundTruth:
    """What the trial's scene really held: the victims' cells, and the cells to explore
    (``sim.coverage``: the reachable cells, to visit, and their 4-border, to classify)."""

    victims: frozenset[Cell]
    reachable: frozenset[Cell]
    border: frozenset[Cell]

    @classmethod
    def from_scene(cls, scene: sim.Scene) -> GroundTruth:
        """The ground truth of ``scene`` (victims visible or buried)."""
        return cls(frozenset(scene.victims), _cells(scene.reachable), _cells(scene.border))

    @property
    def explorable(self) -> int:
        """How many cells must be known for the scene to be fully explored."""
        return len(self.reachable) + len(self.border)


def _cells(mask: np.ndarray) -> frozenset[Cell]:
    ys, xs = np.nonzero(mask)
    return frozenset((int(x), int(y)) for x, y in zip(xs, ys, strict=True))


@dataclass(frozen=True, slots=True)
class TagRecord:
    """One tag: when (s since the trial's start), which cell, who, and how it was judged."""

    time_s: float
    cell: Cell
    by_operator: bool
    via: Literal["event", "prompt"]
    """``event``: a ``victim_tagged`` event; ``prompt``: a victim prompt answered ``tag``."""
    verdict: Literal["victim", "duplicate", "false"]
    victim: Cell | None
    """The true victim it found (``victim``) or found again (``duplicate``)."""


@dataclass(frozen=True, slots=True)
class PromptRecord:
    """One prompt: opened and closed (s since the trial's start), and how it ended."""

    prompt_id: int
    kind: str
    reason: str
    opened_s: float
    closed_s: float | None
    response: str | None
    by: str | None
    outcome: Literal["answered", "withdrawn", "open"]

    @property
    def response_time_s(self) -> float | None:
        """From the prompt to its answer; ``None`` if it was withdrawn or never answered."""
        if self.outcome != "answered" or self.closed_s is None:
            return None
        return self.closed_s - self.opened_s


@dataclass(frozen=True, slots=True)
class Handover:
    """A span in which the operator drove in the robot's place: a takeover (a takeover
    prompt answered ``take_control``, or ``operator_driving`` in a state) or a switch to
    teleop mode. Times in s since the trial's start."""

    kind: Literal["takeover", "mode"]
    reason: str
    start_s: float
    end_s: float
    ended_by: Literal["control_back", "mode_changed", "trial_end"]

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


@dataclass(frozen=True, slots=True)
class ControlChange:
    """A ``control_changed`` event: who holds driving control from ``time_s`` on, and why."""

    time_s: float
    holder: str | None
    previous: str | None
    reason: str


@dataclass(frozen=True)
class TrialMetrics:
    """Everything measured of one trial. Times ending ``_s`` in records are seconds since the
    trial's start; ``measures()`` gives the scalar measures of ``MEASURES``."""

    complete: bool
    """The log holds the trial's end (``trial_ended`` or ``session_ended``); else it stops
    where it stops."""
    end_reason: str | None
    total_time_s: float
    victims: tuple[Cell, ...]
    tags: tuple[TagRecord, ...]
    explored_cells: int
    explorable_cells: int
    explored_percent_reported: float | None
    """The last ``state``'s coverage × 100 (the console's own figure), for comparison."""
    collisions: dict[str, int]
    collisions_by_mover: dict[str, int]
    handovers: tuple[Handover, ...]
    control_changes: tuple[ControlChange, ...]
    prompts: tuple[PromptRecord, ...]
    operator_moves_by_result: dict[str, int]
    commands_dropped: int
    deadman_stops: int
    distance_cells_by_mover: dict[str, int]
    cell_m: float
    driving_time_s: dict[str, float]
    counts: dict[str, int]
    """What the runtime also counts (``Runtime.counts``'s keys), counted from the log."""
    time_to_victim_s: dict[Cell, float] = field(init=False)

    def __post_init__(self) -> None:
        found = {t.victim: t.time_s for t in self.tags if t.verdict == "victim" and t.victim}
        object.__setattr__(self, "time_to_victim_s", found)

    @property
    def victims_found(self) -> int:
        return len(self.time_to_victim_s)

    @property
    def missed_victims(self) -> tuple[Cell, ...]:
        return tuple(v for v in self.victims if v not in self.time_to_victim_s)

    @property
    def explored_percent(self) -> float:
        return (
            100.0 * self.explored_cells / self.explorable_cells if self.explorable_cells else 100.0
        )

    @property
    def distance_cells(self) -> int:
        return sum(self.distance_cells_by_mover.values())

    def measures(self) -> dict[str, float | None]:
        """The scalar measures, by ``MEASURES`` name (``None``: not defined for this trial,
        e.g. the time to the first victim when none was found)."""
        verdicts = [t.verdict for t in self.tags]
        times = list(self.time_to_victim_s.values())
        answered = [p for p in self.prompts if p.response_time_s is not None]

        def mean_response(kind: str | None) -> float | None:
            got = [p.response_time_s for p in answered if kind is None or p.kind == kind]
            return statistics.fmean(t for t in got if t is not None) if got else None

        operator_moves = sum(self.operator_moves_by_result.values())
        values: dict[str, float | None] = {
            "victims_found": self.victims_found,
            "false_tags": verdicts.count("false"),
            "duplicate_tags": verdicts.count("duplicate"),
            "victims_missed": len(self.missed_victims),
            "explored_percent": self.explored_percent,
            "collisions": sum(self.collisions.values()),
            **{f"collisions_{k}": self.collisions[k] for k in COLLISION_KINDS},
            "total_time_s": self.total_time_s,
            "time_to_first_victim_s": times[0] if times else None,
            "mean_time_to_victim_s": statistics.fmean(times) if times else None,
            "handovers": len(self.handovers),
            "handover_time_s": sum(h.duration_s for h in self.handovers),
            "prompts": len(self.prompts),
            "prompt_response_mean_s": mean_response(None),
            **{f"prompt_response_mean_s_{k}": mean_response(k) for k in PROMPT_KINDS},
            "operator_moves": operator_moves,
            "commands_dropped": self.commands_dropped,
            "teleop_commands": operator_moves + self.commands_dropped,
            "distance_cells": self.distance_cells,
            "distance_m": self.distance_cells * self.cell_m,
            **{f"time_{k}_s": self.driving_time_s[k] for k in DRIVING_STATES},
        }
        assert list(values) == [m.name for m in MEASURES]
        return values

    def as_dict(self) -> dict[str, Any]:
        """Every figure and record, JSON-ready (cells as ``[x, y]``)."""
        return {
            "measures": self.measures(),
            "complete": self.complete,
            "end_reason": self.end_reason,
            "victims": [list(v) for v in self.victims],
            "missed_victims": [list(v) for v in self.missed_victims],
            "time_to_victim_s": [[list(v), t] for v, t in self.time_to_victim_s.items()],
            "tags": [{**_record(t), "cell": list(t.cell)} for t in self.tags],
            "explored_cells": self.explored_cells,
            "explorable_cells": self.explorable_cells,
            "explored_percent_reported": self.explored_percent_reported,
            "collisions": dict(self.collisions),
            "collisions_by_mover": dict(self.collisions_by_mover),
            "handovers": [{**_record(h), "duration_s": h.duration_s} for h in self.handovers],
            "control_changes": [_record(c) for c in self.control_changes],
            "prompts": [{**_record(p), "response_time_s": p.response_time_s} for p in self.prompts],
            "operator_moves_by_result": dict(self.operator_moves_by_result),
            "commands_dropped": self.commands_dropped,
            "deadman_stops": self.deadman_stops,
            "distance_cells_by_mover": dict(self.distance_cells_by_mover),
            "cell_m": self.cell_m,
            "driving_time_s": dict(self.driving_time_s),
            "counts": dict(self.counts),
        }


def _record(value: Any) -> dict[str, Any]:
    out = {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
    return {k: list(v) if isinstance(v, tuple) else v for k, v in out.items()}
