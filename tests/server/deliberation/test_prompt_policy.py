"""The prompt policy of ``ControllerConfig.ask`` (a study condition's ``prompts.ask``): a
prompt kind left out is never put to the operator in semi_auto, and what it would have
asked is decided as in autonomous mode; the kinds left in are asked as before."""

from __future__ import annotations

from pathlib import Path

import pytest

from server.deliberation.baselines.nearest_frontier import FrontierBrain
from server.deliberation.config import ControllerConfig
from server.deliberation.controller import Controller
from server.deliberation.decisions import Mode, PromptKind
from server.deliberation.errors import ConfigError
from server.deliberation.maxq.agent import allowed_children
from server.deliberation.maxq.hierarchy import Task
from server.deliberation.targeting import NearestFrontierPicker
from server.deliberation.training_rules import TrainingRules
from server.lab.episode import run_episode
from server.lab.operators import SceneJudge
from sim.scene_io import load_scene
from tests.server.deliberation.test_maxq import situation


def controller(scene_path: Path, ask: frozenset[PromptKind]) -> Controller:
    scene = load_scene(scene_path)
    made = Controller(
        scene.width,
        scene.height,
        cell_m=scene.cell_m,
        brain=FrontierBrain(),
        mode=Mode.SEMI_AUTO,
        picker=NearestFrontierPicker(),
        config=ControllerConfig(ask=ask),
        rules=TrainingRules(SceneJudge(scene)),
    )
    return made


def asked_kinds(made: Controller) -> list[str]:
    kinds: list[str] = []
    made.on_event = lambda kind, d: kinds.append(d["kind"]) if kind == "prompt" else None
    return kinds


def test_a_study_that_asks_nothing_gets_no_prompt_and_still_finds_the_victims(
    shipped_scenes: Path,
) -> None:
    scene = load_scene(shipped_scenes / "A.txt")
    everything = controller(shipped_scenes / "A.txt", frozenset(PromptKind))
    asked = asked_kinds(everything)
    run_episode(scene, 0, everything, seed=0)
    assert "victim" in asked  # the buried victims go to the operator by default

    silent = controller(shipped_scenes / "A.txt", frozenset())
    none = asked_kinds(silent)
    result = run_episode(scene, 0, silent, seed=0)
    assert none == [] and result.hc_requests == 0
    assert result.exited and result.fully_explored
    assert result.victims_found > 0  # the uncertain ones settled by autonomous_tag_p


def test_only_the_kinds_asked_for_are_asked(shipped_scenes: Path) -> None:
    scene = load_scene(shipped_scenes / "A.txt")
    made = controller(shipped_scenes / "A.txt", frozenset({PromptKind.TAKEOVER}))
    asked = asked_kinds(made)
    run_episode(scene, 0, made, seed=0, stuck_probability=0.5)
    assert asked and set(asked) == {"takeover"}


def test_navigate_hands_over_when_stuck_only_if_take_overs_are_asked() -> None:
    stuck = situation(can_ask=True, stuck=True)
    assert allowed_children(Task.NAVIGATE, stuck, False, shield=True) == (Task.HUMAN_NAVIGATE,)
    no_takeover = situation(can_ask=True, stuck=True, asks=frozenset({PromptKind.VICTIM}))
    children = allowed_children(Task.NAVIGATE, no_takeover, False, shield=True)
    assert Task.HUMAN_NAVIGATE not in children and children


def test_explore_asks_for_a_direction_only_if_directions_are_asked() -> None:
    toss_up = situation(can_ask=True, ambiguous=True)
    assert Task.HUMAN_EXPLORE in allowed_children(Task.EXPLORE, toss_up, False, shield=True)
    assert Task.HUMAN_ROOT in allowed_children(Task.ROOT, toss_up, False, shield=True)
    victims_only = situation(can_ask=True, ambiguous=True, asks=frozenset({PromptKind.VICTIM}))
    assert Task.HUMAN_EXPLORE not in allowed_children(
        Task.EXPLORE, victims_only, False, shield=True
    )
    assert Task.HUMAN_ROOT not in allowed_children(Task.ROOT, victims_only, False, shield=True)


@pytest.mark.parametrize("ask", [{"victim"}, ("victim",), frozenset({"victim"})])
def test_ask_must_be_a_frozenset_of_prompt_kinds(ask: object) -> None:
    with pytest.raises(ConfigError, match=r"ControllerConfig\.ask"):
        ControllerConfig(ask=ask)  # type: ignore[arg-type]
