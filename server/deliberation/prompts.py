"""The prompts one controller asks (HC requests): what each says, and the book of them.

``PromptDesk`` asks them (``ask``), holds the prompts that are open — one the robot waits
for at most, besides any number of parked ones (``Prompt.parked``: the robot went on) — and
the ids of those answered or withdrawn; ``take_answer`` is the one place where an answer is checked
— the prompt must be the open one, the response one its kind accepts — before anything acts
on it. The runtime relies on it and checks nothing itself. ``victim_prompt``,
``takeover_prompt`` and ``direction_prompt`` word the three kinds.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from robot_bridge.types import Heading, Pose
from server.deliberation.decisions import Prompt, PromptKind, PromptResponse
from server.deliberation.errors import (
    InvalidAnswerError,
    PhaseError,
    PromptClosedError,
    UnknownPromptError,
)
from server.deliberation.exploration import ExplorationUtility
from server.deliberation.maxq.hierarchy import Task
from server.deliberation.tracker import Candidate
from server.deliberation.victims import VictimParams

__all__ = ["PromptDesk", "direction_prompt", "prompt_kind", "takeover_prompt", "victim_prompt"]


def prompt_kind(node: Task, *, adjacent: bool) -> PromptKind:
    """What the brain's HC node asks: Root's asks about the victim the robot faces
    (``adjacent``), else for a direction."""
    if node is Task.HUMAN_ROOT:
        return PromptKind.VICTIM if adjacent else PromptKind.DIRECTION
    kinds = {
        Task.HUMAN_IDENTIFY: PromptKind.VICTIM,
        Task.HUMAN_EXPLORE: PromptKind.DIRECTION,
        Task.HUMAN_NAVIGATE: PromptKind.TAKEOVER,
    }
    if node not in kinds:
        raise PhaseError(f"{node} is no HC node: only those ask the operator")
    return kinds[node]


class PromptDesk:
    """The prompts of one controller: numbered from 1, each answered once; open at a time,
    one the robot waits for at most, and any number of parked ones."""

    def __init__(self) -> None:
        self.asked = 0
        """Prompts asked so far (HC requests); the last one's id."""
        self._open: dict[int, Prompt] = {}
        self._closed: set[int] = set()

    @property
    def open_prompt(self) -> Prompt | None:
        """The oldest prompt waiting for its answer, if any."""
        return next(iter(self._open.values()), None)

    @property
    def open_prompts(self) -> tuple[Prompt, ...]:
        """Every prompt waiting for its answer, oldest first (the operator's queue)."""
        return tuple(self._open.values())

    @property
    def waiting(self) -> Prompt | None:
        """The open prompt the robot waits for (not parked), if any."""
        return next((p for p in self._open.values() if not p.parked), None)

    def is_open(self, kind: PromptKind) -> bool:
        """Whether a prompt of ``kind`` waits for its answer."""
        return any(p.kind is kind for p in self._open.values())

    def ask(
        self,
        kind: PromptKind,
        *,
        candidate: Candidate | None,
        params: VictimParams,
        thermal_k: np.ndarray | None,
        stuck: int,
        utility: ExplorationUtility | None,
        pose: Pose | None,
        park: bool = False,
    ) -> Prompt:
        """Open the next prompt of ``kind``, worded from what the robot knows: about the
        ``candidate`` (a victim prompt needs one; without it the robot asks for a
        direction), the ``stuck`` moves, the region ``utility``. ``park``: a victim or
        direction prompt is parked (a take-over never is: the robot is stuck)."""
        self.asked += 1
        if kind is PromptKind.VICTIM and candidate is not None:
            prompt = victim_prompt(self.asked, candidate, params, thermal_k)
        elif kind is PromptKind.TAKEOVER:
            prompt = takeover_prompt(self.asked, stuck, pose)
        else:
            prompt = direction_prompt(self.asked, utility, pose)
        if park and prompt.kind is not PromptKind.TAKEOVER:
            prompt = dataclasses.replace(prompt, parked=True)
        self.open(prompt)
        return prompt

    def open(self, prompt: Prompt) -> None:
        """Ask ``prompt``: it is open until answered or withdrawn. Beside a prompt the robot
        waits for, nothing opens (one question at a time); beside parked ones, anything."""
        waiting = self.waiting
        if waiting is not None:
            raise PhaseError(
                f"prompt {prompt.id} cannot open: prompt {waiting.id} is still open "
                "(one question at a time)"
            )
        if prompt.id in self._closed or prompt.id in self._open:
            raise PhaseError(f"prompt {prompt.id} cannot open again: it was asked already")
        self._open[prompt.id] = prompt

    def withdraw(self) -> Prompt | None:
        """Close every open prompt unanswered (nobody is asked any more); the oldest, if any."""
        first = self.open_prompt
        self._closed.update(self._open)
        self._open.clear()
        return first

    def take_answer(
        self, prompt_id: int, response: PromptResponse | str
    ) -> tuple[Prompt, PromptResponse]:
        """Check the operator's answer to ``prompt_id`` and close that prompt.

        ``PromptClosedError``: it was answered or withdrawn already; ``UnknownPromptError``:
        no such prompt is open; ``InvalidAnswerError``: ``response`` is no answer, or not one
        this prompt's kind accepts (the prompt stays open).
        """
        prompt = self._open.get(prompt_id)
        if prompt is None:
            if prompt_id in self._closed:
                raise PromptClosedError(
                    f"prompt {prompt_id} is already closed (answered or withdrawn); "
                    "a prompt is answered once"
                )
            ids = ", ".join(str(i) for i in self._open)
            open_id = (
                "no prompt is open"
                if not ids
                else f"prompt {ids} is open"
                if len(self._open) == 1
                else f"prompts {ids} are open"
            )
            raise UnknownPromptError(f"no prompt {prompt_id}: {open_id}")
        options = ", ".join(o.value for o in prompt.options)
        try:
            answer = PromptResponse(response)
        except ValueError:
            raise InvalidAnswerError(
                f"{response!r} is no answer; prompt {prompt_id} ({prompt.kind.value}) takes "
                f"one of: {options}"
            ) from None
        if answer not in prompt.options:
            raise InvalidAnswerError(
                f"prompt {prompt_id} ({prompt.kind.value}) does not take {answer.value!r}; "
                f"it takes one of: {options}"
            )
        del self._open[prompt_id]
        self._closed.add(prompt_id)
        return prompt, answer


def _cell(pose: Pose | None) -> tuple[int, int] | None:
    return None if pose is None else (pose.x, pose.y)


def victim_prompt(
    prompt_id: int, candidate: Candidate, params: VictimParams, thermal_k: np.ndarray | None
) -> Prompt:
    """Is ``candidate`` a victim? Its best-view ``p`` lies between the two thresholds."""
    p = candidate.adjacent_p if candidate.adjacent_p is not None else candidate.p
    return Prompt(
        prompt_id,
        PromptKind.VICTIM,
        reason=f"possible victim at {candidate.cell}: p = {p:.2f} is between the "
        f"dismiss ({params.dismiss_below}) and tag ({params.tag_above}) thresholds",
        cell=candidate.cell,
        p=p,
        thermal_crop=None if thermal_k is None else thermal_k.copy(),
    )


def takeover_prompt(prompt_id: int, stuck: int, pose: Pose | None) -> Prompt:
    """Take control: the last ``stuck`` moves did not succeed."""
    return Prompt(
        prompt_id,
        PromptKind.TAKEOVER,
        reason=f"stuck: the last {stuck} moves did not succeed; take control "
        "and drive until a move succeeds",
        cell=_cell(pose),
    )


def direction_prompt(
    prompt_id: int, utility: ExplorationUtility | None, pose: Pose | None
) -> Prompt:
    """Which way to search? With the region utilities u_j (eq. 7) the robot weighed, each as
    its share of the four in whole percent (they are only compared with one another)."""
    utilities = "" if utility is None else _shares(list(utility.utilities.items()))
    return Prompt(
        prompt_id,
        PromptKind.DIRECTION,
        reason=f"which way to search? region utilities: {utilities}",
        cell=_cell(pose),
    )


def _shares(pairs: list[tuple[Heading, float]]) -> str:
    """``N 41%, E 22%, …``; the rounded numbers when the shares mean nothing (all zero, or a
    negative or non-finite utility)."""
    total = sum(u for _, u in pairs)
    if total <= 0 or any(u < 0 or not math.isfinite(u) for _, u in pairs):
        return ", ".join(f"{h.name} {u:.0f}" for h, u in pairs)
    return ", ".join(f"{h.name} {round(100 * u / total)}%" for h, u in pairs)
