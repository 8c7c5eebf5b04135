"""Victim identification (the paper's VI): which candidate the robot deals with, and what
became of the ones it dealt with — tagged, rejected by the operator, or dismissed by rule.

The victim tracker (``tracker``) finds the candidates; ``Identification`` applies the rules
the brain does not learn: below the dismiss threshold a candidate is dismissed, and in a
mode without an operator an uncertain one is settled by ``autonomous_tag_p``. A candidate
the robot cannot reach a view of yet waits, open, until the map shows a way (it is not
dismissed: it may be a buried victim).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from robot_bridge.types import Pose
from server.deliberation.belief import BeliefMap
from server.deliberation.config import ControllerConfig
from server.deliberation.decisions import Mode, PromptKind, Tag
from server.deliberation.planning import Cell, Plan, plan_to
from server.deliberation.slot_victim import SlotRun
from server.deliberation.tracker import Candidate, VictimTracker
from server.deliberation.victims import VictimCall, call

__all__ = ["Identification"]

_CERTAINTY = {VictimCall.DISMISS: 0, VictimCall.ASK: 1, VictimCall.TAG: 2}


class Identification:
    """The candidates and tags of one run, on ``belief``; ``emit`` hears each tag and
    dismissal (the controller's event hook)."""

    def __init__(
        self,
        belief: BeliefMap,
        tracker: VictimTracker,
        config: ControllerConfig,
        emit: Callable[[str, dict[str, Any]], None],
    ) -> None:
        self.belief = belief
        self.tracker = tracker
        self.config = config
        self.tagged: list[Tag] = []
        self.candidate: Candidate | None = None
        """The candidate being dealt with."""
        self.slot: SlotRun | None = None
        """Who calls a candidate from its best view when not the rule on ``p``
        (``ControllerConfig.victim_slot``; the controller sets it)."""
        self._emit = emit

    def active(self, pose: Pose, mode: Mode) -> tuple[Candidate | None, Plan | None]:
        """The candidate to deal with from ``pose`` and the plan to face it (``None`` when
        the robot faces it already); settles on the way those the rules settle."""
        ahead = pose.ahead()
        for cand in self.tracker.ranked(pose):
            verdict = self._verdict(cand, mode)
            if verdict is VictimCall.DISMISS:
                self._dismiss(cand)
                continue
            asked = mode is Mode.SEMI_AUTO and PromptKind.VICTIM in self.config.ask
            if verdict is VictimCall.ASK and not asked and cand.adjacent_p is not None:
                if cand.adjacent_p < self.config.autonomous_tag_p:
                    self._dismiss(cand)
                    continue
                cand.adjacent_p = max(cand.adjacent_p, self.config.victims.tag_above + 1e-9)
            if cand.cell == ahead and cand.judged:
                return cand, None
            plan = plan_to(self.belief.grid, pose, face=[cand.cell])
            if plan is None or not plan.actions:
                continue  # no view of it yet
            return cand, plan
        return None, None

    def _verdict(self, cand: Candidate, mode: Mode) -> VictimCall | None:
        """The call on a judged candidate: the slot's when there is one, else the rule's."""
        if self.slot is not None and cand.adjacent_p is not None:
            asked = mode is Mode.SEMI_AUTO and PromptKind.VICTIM in self.config.ask
            made = self.slot.call(cand.cell, cand.adjacent_p, can_ask=asked)
            if made is not None:
                return made
        return self.tracker.verdict(cand)

    def _dismiss(self, cand: Candidate) -> None:
        self.tracker.decide(cand.cell, "dismissed")
        self._emit("dismissed", {"cell": cand.cell, "p": cand.adjacent_p})

    def certainty(self, cand: Candidate) -> int:
        """0 below the dismiss threshold, 1 between, 2 above the tag threshold, of the
        candidate's best-view ``p`` (its far ``p`` before it was seen from next to it)."""
        if self.slot is not None and cand.cell in self.slot.calls:
            return _CERTAINTY[self.slot.calls[cand.cell][1]]
        p = cand.adjacent_p if cand.adjacent_p is not None else cand.p
        return _CERTAINTY[call(p, self.config.victims)]

    def tag(self, cell: Cell, p: float, *, by_operator: bool) -> tuple[Tag, bool]:
        """Tag a victim at ``cell``; the tag, and whether the map did not hold it yet."""
        tag = Tag(cell, float(p), by_operator)
        new = self.belief.mark_victim(*cell)
        self.tracker.decide(cell, "tagged")
        self.tagged.append(tag)
        return tag, new

    def park(self, cell: Cell) -> None:
        """The operator is asked about ``cell`` and the robot goes on: it is no candidate
        until the answer (a tag or a reject) settles it."""
        self.tracker.decide(cell, "parked")
        if self.candidate is not None and self.candidate.cell == cell:
            self.candidate = None

    def reject(self, cell: Cell) -> None:
        """The operator says no victim lies at ``cell``."""
        self.tracker.decide(cell, "rejected")
        self.belief.clear_victim(*cell)
        self.candidate = None

    def operator_tag(self, pose: Pose) -> Tag | None:
        """The operator tags the cell ``pose`` faces; ``None`` if it is already tagged or
        lies beyond the map."""
        cell = pose.ahead()
        if not self.belief.in_bounds(*cell) or any(t.cell == cell for t in self.tagged):
            return None
        tag, _ = self.tag(cell, 1.0, by_operator=True)
        self._emit("tag", {"cell": cell, "p": 1.0, "by_operator": True})
        return tag
