"""Reading one trial's event log, item by item: the replay behind
``server.study.metrics.trial_metrics`` (docs/study-metrics.md defines each figure).

Each kind of item updates what it tells: a tally (moves, collisions, drops), a record
(tags, prompts, handovers, control changes), the belief map (map deltas, and tags, which
mark a cell a victim without a delta, as ``BeliefMap.mark_victim`` does) and the timeline
of driving states: flags that events set when they happen, set again by each ``state``
(a snapshot of the console at that moment, so a flag no event ends still ends).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Literal

from server.deliberation.cells import CellBelief
from server.recording import StoredItem
from server.study.metrics_log import (
    NONE,
    belief_of,
    cell_of,
    field_of,
    first_mode,
    trial_start,
    trial_window,
)
from server.study.metrics_records import (
    COLLISION_KINDS,
    DRIVING_STATES,
    Cell,
    ControlChange,
    EventLogError,
    GroundTruth,
    Handover,
    PromptRecord,
    TagRecord,
    TrialMetrics,
)

__all__ = ["TrialReplay"]

_UNCLASSIFIED = (CellBelief.UNKNOWN, CellBelief.UNKNOWN_OBSTACLE)
_VISITED = (CellBelief.OPEN_VISITED, CellBelief.CLIMBABLE_VISITED)


def _xy(cell: object, where: str) -> Cell:
    """The cell of a map entry ``[x, y, category]``."""
    if (
        not isinstance(cell, list | tuple)
        or len(cell) != 3
        or not all(isinstance(v, int) and not isinstance(v, bool) for v in cell[:2])
    ):
        raise EventLogError(f"{where}: {cell!r} is not [x, y, category] with integer x and y")
    return (cell[0], cell[1])


@dataclass(slots=True)
class _Flags:
    """What decides the driving state now (see ``bucket``)."""

    mode: str | None = None
    estop: bool = False
    prompt_open: bool = False
    faults: set[str] = field(default_factory=set)
    reconnect: bool = False
    takeover: bool = False

    def bucket(self) -> str:
        """The driving state: e-stopped before waiting for an operator (a prompt, a fault,
        a reconnect) before the operator driving (teleop mode, a takeover) before the
        robot driving."""
        if self.estop:
            return "estopped"
        if self.prompt_open or self.faults or self.reconnect:
            return "waiting_for_operator"
        if self.mode == "teleop" or self.takeover:
            return "operator_driving"
        return "robot_driving"


@dataclass(slots=True)
class _OpenPrompt:
    prompt_id: int
    kind: str
    reason: str
    cell: Cell | None
    opened_s: float
    closed: PromptRecord | None = None


class TrialReplay:
    """One replay of one trial's log (``run`` once)."""

    def __init__(
        self,
        truth: GroundTruth,
        cell_m: float,
        initial_cells: Iterable[Sequence[int]],
        tolerance_cells: int,
    ) -> None:
        self.truth, self.cell_m, self.tolerance = truth, cell_m, tolerance_cells
        self.start = 0.0
        self.flags = _Flags()
        self.belief: dict[Cell, CellBelief] = {}
        self.visited: set[Cell] = set()
        for i, cell in enumerate(initial_cells):
            where = f"the session's initial map, cell {i}"
            self._map_cell(_xy(cell, where), belief_of(cell[2], where))
        self.time_s = dict.fromkeys(DRIVING_STATES, 0.0)
        self.last = 0.0
        self.tags: list[TagRecord] = []
        self.found: set[Cell] = set()
        self._answered_tag: Cell | None = None
        """The cell of a victim prompt just answered ``tag``: its tag event comes next."""
        self.prompts: list[_OpenPrompt] = []
        self.handovers: list[Handover] = []
        self.takeover_start: tuple[float, str] | None = None
        self.mode_start: tuple[float, str] | None = None
        self.control: list[ControlChange] = []
        self.collisions: Counter[str] = Counter(dict.fromkeys(COLLISION_KINDS, 0))
        self.collisions_by_mover: Counter[str] = Counter(controller=0, operator=0)
        self.operator_moves: Counter[str] = Counter()
        self.distance: Counter[str] = Counter(controller=0, operator=0)
        self.counts: Counter[str] = Counter()
        self.coverage: float | None = None

    # -- the run ------------------------------------------------------------------------------
    def run(self, items: Iterable[StoredItem]) -> TrialMetrics:
        """Replay the trial's items and measure it."""
        window, ended = trial_window(list(items))
        self.start = self.last = trial_start(window)
        self.flags.mode = first_mode(window)
        for item in window:
            if item.time >= self.start:  # waiting for Start takes no trial time
                self._advance(item.time)
            handler = getattr(self, f"_on_{item.kind}", None)
            if handler is not None:
                handler(item)
        end = window[-1].time
        self._advance(end)
        self._set_takeover(False, end, "", "trial_end")
        self._set_mode("", end, "", "trial_end")
        reason = None if ended is None else str(field_of(ended, "data.reason", (str,)))
        return self._metrics(end, ended is not None, reason)

    def _advance(self, time: float) -> None:
        self.time_s[self.flags.bucket()] += time - self.last
        self.last = time

    def _s(self, item: StoredItem) -> float:
        return item.time - self.start

    # -- spans --------------------------------------------------------------------------------
    def _set_takeover(
        self, on: bool, at: float, reason: str, ended_by: Literal["control_back", "trial_end"]
    ) -> None:
        if on and not self.flags.takeover:
            self.takeover_start = (at - self.start, reason)
        elif not on and self.flags.takeover and self.takeover_start is not None:
            start, why = self.takeover_start
            self.handovers.append(Handover("takeover", why, start, at - self.start, ended_by))
            self.takeover_start = None
        self.flags.takeover = on

    def _set_mode(
        self, mode: str, at: float, reason: str, ended_by: Literal["mode_changed", "trial_end"]
    ) -> None:
        previous = self.flags.mode
        if mode == "teleop" and previous not in (None, "teleop"):
            self.mode_start = (at - self.start, reason)
        elif previous == "teleop" and mode != "teleop" and self.mode_start is not None:
            start, why = self.mode_start
            self.handovers.append(Handover("mode", why, start, at - self.start, ended_by))
            self.mode_start = None
        if mode:
            self.flags.mode = mode

    # -- the items ----------------------------------------------------------------------------
    def _on_deadman_stop(self, item: StoredItem) -> None:
        self.counts["deadman_stops"] += 1

    def _on_command_dropped(self, item: StoredItem) -> None:
        self.counts["dropped_commands"] += 1

    def _on_session_started(self, item: StoredItem) -> None:
        self.flags.mode = str(field_of(item, "data.mode", (str,)))

    def _on_state(self, item: StoredItem) -> None:
        flags = self.flags
        self._set_mode(
            field_of(item, "mode", (str,)), item.time, "teleop seen in a state", "mode_changed"
        )
        flags.estop = field_of(item, "estop", (bool,))
        flags.prompt_open = field_of(item, "pending_prompt", (int, NONE)) is not None
        waiting = field_of(item, "waiting_for_operator", (str, NONE))
        flags.reconnect = waiting == "reconnect"
        if waiting != "fault":
            flags.faults.clear()
        elif not flags.faults:
            flags.faults.add("(seen in a state)")
        driving = field_of(item, "operator_driving", (bool,))
        self._set_takeover(driving, item.time, "operator_driving seen in a state", "control_back")
        coverage = field_of(item, "coverage", (float, int, NONE))
        self.coverage = None if coverage is None else float(coverage)

    def _on_map_changed(self, item: StoredItem) -> None:
        if field_of(item, "full", (bool,)):
            self.belief.clear()
            self.visited.clear()
        for i, cell in enumerate(field_of(item, "cells", (list,))):
            where = f"event log item seq {item.seq} (map_changed), cell {i}"
            self._map_cell(_xy(cell, where), belief_of(cell[2], where))

    def _map_cell(self, cell: Cell, belief: CellBelief) -> None:
        # A visited cell stays visited (BeliefMap.visits) until the map is cleared.
        if belief is CellBelief.UNKNOWN:
            self.visited.discard(cell)
        elif belief in _VISITED:
            self.visited.add(cell)
        self.belief[cell] = belief

    def _on_move_finished(self, item: StoredItem) -> None:
        action = field_of(item, "data.action", (str,))
        result = field_of(item, "data.result", (str,))
        by = field_of(item, "data.by", (str,))
        self.counts["moves"] += 1
        if by == "operator":
            self.counts["operator_moves"] += 1
            self.operator_moves[result] += 1
        if action in ("forward", "backward") and result == "done":
            self.distance[by] += 1

    def _on_collision(self, item: StoredItem) -> None:
        self.counts["collisions"] += 1
        self.collisions[field_of(item, "data.result", (str,))] += 1
        self.collisions_by_mover[field_of(item, "data.by", (str,))] += 1

    def _on_victim_tagged(self, item: StoredItem) -> None:
        self.counts["tags"] += 1
        by_operator = field_of(item, "data.by_operator", (bool,))
        cell = cell_of(item, "data.cell")
        answered = by_operator and cell == self._answered_tag
        self._answered_tag = None
        self._tag(self._s(item), cell, by_operator, "prompt" if answered else "event")

    def _tag(
        self, at: float, cell: Cell, by_operator: bool, via: Literal["event", "prompt"]
    ) -> None:
        victim = self._victim_near(cell)
        verdict: Literal["victim", "duplicate", "false"] = (
            "false" if victim is None else "duplicate" if victim in self.found else "victim"
        )
        if victim is not None:
            self.found.add(victim)
        self.tags.append(TagRecord(at, cell, by_operator, via, verdict, victim))
        self.belief[cell] = CellBelief.VICTIM  # BeliefMap.mark_victim: no map delta for it

    def _victim_near(self, cell: Cell) -> Cell | None:
        """The true victim a tag at ``cell`` finds: its own cell, else the nearest within
        the tolerance, one not found yet first (then reading order)."""
        if cell in self.truth.victims:
            return cell
        near = [
            v
            for v in self.truth.victims
            if max(abs(v[0] - cell[0]), abs(v[1] - cell[1])) <= self.tolerance
        ]
        if not near:
            return None
        return min(
            near,
            key=lambda v: (
                v in self.found,
                max(abs(v[0] - cell[0]), abs(v[1] - cell[1])),
                v[1],
                v[0],
            ),
        )

    def _on_prompt_opened(self, item: StoredItem) -> None:
        self.counts["prompts"] += 1
        cell = None if field_of(item, "cell", (list, NONE)) is None else cell_of(item, "cell")
        prompt = _OpenPrompt(
            field_of(item, "prompt_id", (int,)),
            field_of(item, "kind", (str,)),
            field_of(item, "reason", (str,)),
            cell,
            self._s(item),
        )
        self.prompts.append(prompt)
        self.flags.prompt_open = True

    def _on_prompt_closed(self, item: StoredItem) -> None:
        prompt_id = field_of(item, "prompt_id", (int,))
        opened = [p for p in self.prompts if p.prompt_id == prompt_id and p.closed is None]
        if not opened:
            raise EventLogError(
                f"event log item seq {item.seq} (prompt_closed) closes prompt {prompt_id}, "
                "which no earlier item of this log opened: pass the trial's whole log"
            )
        prompt = opened[-1]
        response = field_of(item, "response", (str, NONE))
        by = field_of(item, "by", (str,))
        prompt.closed = PromptRecord(
            prompt.prompt_id,
            prompt.kind,
            prompt.reason,
            prompt.opened_s,
            self._s(item),
            response,
            by,
            "withdrawn" if response is None else "answered",
        )
        self.flags.prompt_open = any(p.closed is None for p in self.prompts)
        if response is None:
            return
        self.counts["answers"] += 1
        # A victim prompt answered "tag" is followed by its ``victim_tagged`` event (the
        # runtime publishes one for every tag), which counts it as the prompt's.
        if response == "tag" and prompt.kind == "victim" and prompt.cell is not None:
            self._answered_tag = prompt.cell
        if response == "take_control":
            self._set_takeover(True, item.time, prompt.reason, "control_back")

    def _on_control_changed(self, item: StoredItem) -> None:
        self.control.append(
            ControlChange(
                self._s(item),
                field_of(item, "data.holder", (str, NONE)),
                field_of(item, "data.previous", (str, NONE)),
                field_of(item, "data.reason", (str,)),
            )
        )

    def _on_mode_changed(self, item: StoredItem) -> None:
        mode = field_of(item, "data.mode", (str,))
        by = field_of(item, "data.by", (str,))
        self._set_mode(mode, item.time, f"mode set to teleop by {by}", "mode_changed")

    def _on_estop_changed(self, item: StoredItem) -> None:
        self.flags.estop = field_of(item, "data.latched", (bool,))

    def _on_robot_fault(self, item: StoredItem) -> None:
        self.flags.faults.add(field_of(item, "data.code", (str,)))

    def _on_fault_acknowledged(self, item: StoredItem) -> None:
        self.flags.faults.difference_update(field_of(item, "data.codes", (list,)))
        self.flags.faults.discard("(seen in a state)")

    def _on_link_reconnected(self, item: StoredItem) -> None:
        self.flags.reconnect = True

    def _on_reconnect_confirmed(self, item: StoredItem) -> None:
        self.flags.reconnect = False

    # -- the result ---------------------------------------------------------------------------
    def _metrics(self, end: float, complete: bool, end_reason: str | None) -> TrialMetrics:
        truth, belief = self.truth, self.belief
        explored = len(self.visited & truth.reachable) + sum(
            1 for c in truth.border if belief.get(c, CellBelief.UNKNOWN) not in _UNCLASSIFIED
        )
        prompts = tuple(
            p.closed
            or PromptRecord(p.prompt_id, p.kind, p.reason, p.opened_s, None, None, None, "open")
            for p in self.prompts
        )
        counts = {
            k: self.counts[k]
            for k in ("moves", "operator_moves", "collisions", "prompts", "answers", "tags")
        } | {k: self.counts[k] for k in ("deadman_stops", "dropped_commands")}
        return TrialMetrics(
            complete=complete,
            end_reason=end_reason,
            total_time_s=end - self.start,
            victims=tuple(sorted(truth.victims, key=lambda v: (v[1], v[0]))),
            tags=tuple(self.tags),
            explored_cells=explored,
            explorable_cells=truth.explorable,
            explored_percent_reported=None if self.coverage is None else 100.0 * self.coverage,
            collisions=dict(self.collisions),
            collisions_by_mover=dict(self.collisions_by_mover),
            handovers=tuple(sorted(self.handovers, key=lambda h: h.start_s)),
            control_changes=tuple(self.control),
            prompts=prompts,
            operator_moves_by_result=dict(self.operator_moves),
            commands_dropped=self.counts["dropped_commands"],
            deadman_stops=self.counts["deadman_stops"],
            distance_cells_by_mover=dict(self.distance),
            cell_m=self.cell_m,
            driving_time_s=dict(self.time_s),
            counts=counts,
        )
