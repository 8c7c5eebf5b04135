"""The book of prompts (``prompts.PromptDesk``): numbering, one open at a time, and every
check of an answer — the one place where answers are checked."""

from __future__ import annotations

import numpy as np
import pytest

from server.deliberation.decisions import Prompt, PromptKind, PromptResponse
from server.deliberation.errors import (
    InvalidAnswerError,
    PhaseError,
    PromptClosedError,
    UnknownPromptError,
)
from server.deliberation.exploration import region_utilities
from server.deliberation.maxq.hierarchy import Task
from server.deliberation.prompts import PromptDesk, prompt_kind
from server.deliberation.tracker import Candidate
from server.deliberation.victims import VictimParams
from sim.geometry import Heading, Pose
from tests.server.deliberation.plans import B, explored

POSE = Pose(2, 2, Heading.N)


def ask(desk: PromptDesk, kind: PromptKind, candidate: Candidate | None = None) -> Prompt:
    return desk.ask(
        kind,
        candidate=candidate,
        params=VictimParams(),
        thermal_k=np.full((24, 32), 300.0),
        stuck=2,
        utility=None,
        pose=POSE,
    )


def test_prompts_are_numbered_from_one_and_worded_by_kind() -> None:
    desk = PromptDesk()
    victim = ask(desk, PromptKind.VICTIM, Candidate((2, 1), 0.4, adjacent_p=0.5))
    assert (victim.id, victim.kind, victim.cell, victim.p) == (1, PromptKind.VICTIM, (2, 1), 0.5)
    assert "p = 0.50 is between the dismiss (0.3) and tag (0.7) thresholds" in victim.reason
    assert victim.thermal_crop is not None and victim.thermal_crop.shape == (24, 32)
    desk.take_answer(1, PromptResponse.TAG)
    takeover = ask(desk, PromptKind.TAKEOVER)
    assert takeover.id == 2 and "the last 2 moves did not succeed" in takeover.reason
    desk.withdraw()
    # Without a candidate a victim prompt asks for a direction instead.
    direction = ask(desk, PromptKind.VICTIM)
    assert direction.id == 3 and direction.kind is PromptKind.DIRECTION
    assert desk.asked == 3 and desk.open_prompt is direction


def test_the_direction_prompt_shows_the_region_utilities() -> None:
    grid = explored(5, 5)
    grid[0, 2] = B.UNKNOWN
    utility = region_utilities(grid, 2, 2)
    prompt = PromptDesk().ask(
        PromptKind.DIRECTION,
        candidate=None,
        params=VictimParams(),
        thermal_k=None,
        stuck=0,
        utility=utility,
        pose=POSE,
    )
    assert prompt.reason.startswith("which way to search? region utilities: N ")
    assert prompt.cell == (2, 2)
    # Shares of the four in whole percent, not raw utilities (issue 15, point 5).
    shares = [int(part.split()[1].rstrip("%")) for part in prompt.reason.split(": ")[1].split(", ")]
    assert prompt.reason.count("%") == 4 and abs(sum(shares) - 100) <= 2
    total = sum(utility.utilities.values())
    north = round(100 * utility.utilities[next(iter(utility.utilities))] / total)
    assert shares[0] == north


def test_every_answer_is_checked_before_it_closes_the_prompt() -> None:
    desk = PromptDesk()
    prompt = ask(desk, PromptKind.TAKEOVER)
    with pytest.raises(UnknownPromptError, match="no prompt 2: prompt 1 is open"):
        desk.take_answer(2, PromptResponse.REJECT)
    with pytest.raises(InvalidAnswerError, match=r"prompt 1 \(takeover\) does not take 'tag'"):
        desk.take_answer(1, PromptResponse.TAG)
    with pytest.raises(InvalidAnswerError, match=r"'yes' is no answer.*take_control, reject"):
        desk.take_answer(1, "yes")
    assert desk.open_prompt is prompt
    assert desk.take_answer(1, "take_control") == (prompt, PromptResponse.TAKE_CONTROL)
    with pytest.raises(PromptClosedError, match="prompt 1 is already closed"):
        desk.take_answer(1, PromptResponse.TAKE_CONTROL)
    with pytest.raises(UnknownPromptError, match="no prompt 5: no prompt is open"):
        desk.take_answer(5, PromptResponse.REJECT)


def test_a_withdrawn_prompt_is_closed_and_one_prompt_is_open_at_a_time() -> None:
    desk = PromptDesk()
    assert desk.withdraw() is None
    first = ask(desk, PromptKind.TAKEOVER)
    with pytest.raises(PhaseError, match="prompt 1 is still open"):
        ask(desk, PromptKind.TAKEOVER)
    assert desk.withdraw() is first and desk.open_prompt is None
    with pytest.raises(PromptClosedError):
        desk.take_answer(first.id, PromptResponse.REJECT)
    with pytest.raises(PhaseError, match="cannot open again"):
        desk.open(first)


def test_each_hc_node_asks_its_kind() -> None:
    assert prompt_kind(Task.HUMAN_IDENTIFY, adjacent=False) is PromptKind.VICTIM
    assert prompt_kind(Task.HUMAN_EXPLORE, adjacent=True) is PromptKind.DIRECTION
    assert prompt_kind(Task.HUMAN_NAVIGATE, adjacent=True) is PromptKind.TAKEOVER
    assert prompt_kind(Task.HUMAN_ROOT, adjacent=True) is PromptKind.VICTIM
    assert prompt_kind(Task.HUMAN_ROOT, adjacent=False) is PromptKind.DIRECTION
    with pytest.raises(PhaseError, match="no HC node"):
        prompt_kind(Task.EXPLORE, adjacent=False)
