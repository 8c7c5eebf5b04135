"""The lab's default simulated operator (issue 16, point 5): it decides only from what the
console shows (the prompt's evidence, the robot's belief map), its error rate and reaction
times are honoured, and the oracle is there only by name."""

from __future__ import annotations

import gc
import json
import math
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest

import sim
from robot_bridge.types import Action
from server.deliberation.baselines.nearest_frontier import FrontierBrain
from server.deliberation.belief import BeliefMap
from server.deliberation.cells import CellBelief
from server.deliberation.controller import Controller
from server.deliberation.decisions import Mode, Prompt, PromptKind, PromptResponse
from server.deliberation.targeting import NearestFrontierPicker
from server.deliberation.training_rules import TrainingRules
from server.lab.episode import run_episode
from server.lab.evaluation import EvaluationConfig, RunSpec, run_one
from server.lab.operators import (
    ConsoleOperator,
    OperatorModel,
    OracleOperator,
    SceneJudge,
    make_operator,
)
from sim import Heading, Pose, Scene
from tests.server.lab.test_evaluation import TINY, invoke

N = 4000
"""Draws per statistical check: a share's 4σ band is about ±0.025 at 0.2."""


def band(share: float, n: int = N) -> float:
    return 4 * math.sqrt(share * (1 - share) / n)


# -- the operator never reads the scene --------------------------------------------------------
class _Trap:
    armed = False


@contextmanager
def armed() -> Iterator[None]:
    _Trap.armed = True
    try:
        yield
    finally:
        _Trap.armed = False


class Guarded:
    """An operator whose every call runs with the scene trap armed, and whose arguments are
    checked: a prompt, the belief map, a pose (and the take-over's goal cell)."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.calls = 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def answer(self, prompt: Any, belief: Any, pose: Any) -> PromptResponse:
        assert type(prompt) is Prompt and type(belief) is BeliefMap and type(pose) is Pose
        self.calls += 1
        with armed():
            return self.inner.answer(prompt, belief, pose)

    def drive(self, belief: Any, pose: Any, goal: Any) -> Action:
        assert type(belief) is BeliefMap and type(pose) is Pose
        assert goal is None or (isinstance(goal, tuple) and len(goal) == 2)
        self.calls += 1
        with armed():
            return self.inner.drive(belief, pose, goal)

    def watch(self, belief: Any, pose: Any) -> None:
        with armed():
            self.inner.watch(belief, pose)


@pytest.fixture
def scene_trap(monkeypatch: pytest.MonkeyPatch) -> None:
    """Any attribute of any ``Scene`` read while the trap is armed fails the test."""
    original = object.__getattribute__

    def trapped(self: Scene, name: str) -> Any:
        if _Trap.armed:
            raise AssertionError(f"the operator read the scene's {name!r}")
        return original(self, name)

    monkeypatch.setattr(Scene, "__getattribute__", trapped)


def controller(scene: Scene, seed: int = 0) -> Controller:
    return Controller(
        scene.width,
        scene.height,
        cell_m=scene.cell_m,
        brain=FrontierBrain(),
        mode=Mode.SEMI_AUTO,
        picker=NearestFrontierPicker(),
        rules=TrainingRules(SceneJudge(scene), shield=True),
        seed=seed,
    )


def reaches_a_scene(root: object) -> bool:
    """Whether any object reachable from ``root`` is a ``Scene``."""
    seen: set[int] = set()
    stack = [root]
    while stack:
        obj = stack.pop()
        if id(obj) in seen or isinstance(obj, type):
            continue
        seen.add(id(obj))
        if isinstance(obj, Scene):
            return True
        stack.extend(gc.get_referents(obj))
    return False


def test_the_console_operator_runs_a_whole_episode_without_touching_the_scene(scene_trap: None):
    scene = sim.resolve_scene("A")
    operator = Guarded(ConsoleOperator(seed=3))
    result = run_episode(
        scene, 0, controller(scene), seed=0, operator=operator, stuck_probability=0.4
    )
    assert operator.calls > 3 and result.hc_requests > 0 and result.operator_moves > 0
    assert not reaches_a_scene(operator.inner)


def test_the_trap_catches_an_operator_that_reads_the_truth(scene_trap: None):
    scene = sim.resolve_scene("A")
    operator = Guarded(OracleOperator(scene))
    with pytest.raises(AssertionError, match="the operator read the scene"):
        run_episode(scene, 0, controller(scene), seed=0, operator=operator)
    assert reaches_a_scene(operator.inner)


def test_a_victim_prompt_is_judged_from_its_evidence_not_the_cell():
    """Person-warm evidence about an empty cell is tagged; cold evidence about a victim's
    cell is rejected: the operator has only the prompt."""
    operator = ConsoleOperator(OperatorModel(answer_error=0.0, heat_noise_k=0.0), seed=0)
    belief = BeliefMap(3, 3, cell_m=0.9)
    pose = Pose(1, 2, Heading.N)
    warm = np.full((24, 32), 293.0, dtype=np.float32)
    warm[10:14, 10:20] = 308.0  # a radiator or a person: the operator cannot tell
    ask = Prompt(1, PromptKind.VICTIM, "?", cell=(1, 1), p=0.5, thermal_crop=warm)
    assert operator.answer(ask, belief, pose) is PromptResponse.TAG
    cold = Prompt(2, PromptKind.VICTIM, "?", cell=(1, 1), p=0.5, thermal_crop=warm * 0 + 295)
    assert operator.answer(cold, belief, pose) is PromptResponse.REJECT
    assert operator.answer(Prompt(3, PromptKind.VICTIM, "?", p=0.6), belief, pose).value == "tag"
    assert operator.answer(Prompt(4, PromptKind.VICTIM, "?", p=0.4), belief, pose).value == "reject"


# -- error rate and reaction time, statistically with a fixed seed -----------------------------
@pytest.mark.parametrize("error", [0.0, 0.05, 0.2])
def test_the_error_rate_is_honoured(error: float):
    operator = ConsoleOperator(OperatorModel(answer_error=error, heat_noise_k=0.0), seed=11)
    belief, pose = BeliefMap(3, 3, cell_m=0.9), Pose(1, 1, Heading.N)
    warm = np.full((24, 32), 307.0, dtype=np.float32)
    victim = Prompt(1, PromptKind.VICTIM, "?", cell=(1, 0), p=0.5, thermal_crop=warm)
    rejects = sum(operator.answer(victim, belief, pose) is PromptResponse.REJECT for _ in range(N))
    assert abs(rejects / N - error) <= band(error) + 1e-9
    takeover = Prompt(2, PromptKind.TAKEOVER, "stuck")
    refused = sum(
        operator.answer(takeover, belief, pose) is PromptResponse.REJECT for _ in range(N)
    )
    assert abs(refused / N - error) <= band(error) + 1e-9


def test_a_wrong_direction_is_one_of_the_three_others_at_random():
    operator = ConsoleOperator(OperatorModel(answer_error=0.3), seed=5)
    belief = BeliefMap(9, 9, cell_m=0.9)
    belief.grid[:, :] = int(CellBelief.NON_CLIMBABLE)
    belief.grid[4, 4:7] = int(CellBelief.OPEN_VISITED)
    belief.grid[4, 6] = int(CellBelief.OPEN_UNVISITED)  # the way on lies east, in view
    pose = Pose(4, 4, Heading.N)
    ask = Prompt(1, PromptKind.DIRECTION, "which way?")
    answers = [operator.answer(ask, belief, pose).value for _ in range(N)]
    assert abs(answers.count("E") / N - 0.7) <= band(0.7)
    for other in "NSW":
        assert abs(answers.count(other) / N - 0.1) <= band(0.1)


def test_reaction_times_have_the_median_and_spread_asked_for():
    model = OperatorModel(reaction_s=3.0, command_s=0.8, time_spread=0.4)
    operator = ConsoleOperator(model, seed=2)
    belief, pose = BeliefMap(3, 3, cell_m=0.9), Pose(1, 1, Heading.N)
    for _ in range(N):
        operator.answer(Prompt(1, PromptKind.TAKEOVER, "stuck"), belief, pose)
    times = np.array(operator.times_s)
    assert abs(float(np.median(times)) / 3.0 - 1) < 0.03
    assert abs(float(np.log(times).std()) / 0.4 - 1) < 0.05
    for _ in range(N):
        operator.drive(belief, pose, None)
    moves = np.array(operator.times_s[N:])
    assert abs(float(np.median(moves)) / 0.8 - 1) < 0.03


def test_the_drive_error_is_honoured_and_the_map_is_never_left():
    """With nothing passable on its map but the robot's cell, the operator only turns (a
    slip aside); the share of slips is ``drive_error``."""
    operator = ConsoleOperator(OperatorModel(drive_error=0.1), seed=9)
    belief = BeliefMap(5, 5, cell_m=0.9)
    belief.grid[2, 2] = int(CellBelief.OPEN_VISITED)
    pose = Pose(2, 2, Heading.N)
    actions = [operator.drive(belief, pose, (2, 0)) for _ in range(N)]
    slips = sum(a is not Action.ROTATE_RIGHT for a in actions)
    assert abs(slips / N - 0.1) <= band(0.1)
    careful = ConsoleOperator(OperatorModel(drive_error=0.0), seed=9)
    assert {careful.drive(belief, pose, (2, 0)) for _ in range(50)} == {Action.ROTATE_RIGHT}


def test_the_operator_sees_only_the_cells_near_the_robot_it_watched():
    operator = ConsoleOperator(OperatorModel(view_cells=2), seed=0)
    belief = BeliefMap(12, 3, cell_m=0.9)
    belief.grid[:, :] = int(CellBelief.OPEN_VISITED)
    operator.watch(belief, Pose(1, 1, Heading.E))
    assert operator.seen is not None
    assert (operator.seen[:, :4] == int(CellBelief.OPEN_VISITED)).all()
    assert (operator.seen[:, 4:] == int(CellBelief.UNKNOWN)).all()


def test_an_episode_adds_up_the_operators_time_and_scales_with_it():
    scene = sim.resolve_scene("A")
    fast = ConsoleOperator(OperatorModel(reaction_s=1.0, command_s=0.5), seed=4)
    slow = ConsoleOperator(OperatorModel(reaction_s=2.0, command_s=1.0), seed=4)
    a = run_episode(scene, 0, controller(scene), seed=1, operator=fast, stuck_probability=0.4)
    b = run_episode(scene, 0, controller(scene), seed=1, operator=slow, stuck_probability=0.4)
    assert a.hc_requests > 0
    assert a.operator_s == pytest.approx(sum(fast.times_s)) and a.operator_s > 0
    assert len(fast.times_s) == fast.answers + fast.moves
    # The same draws, twice the medians: the same run, twice the operator's time.
    assert (a.steps, a.victims_found, a.false_tags) == (b.steps, b.victims_found, b.false_tags)
    assert b.operator_s == pytest.approx(2 * a.operator_s)


# -- the lab's default, and the oracle by name only --------------------------------------------
def test_evaluation_uses_the_console_operator_unless_the_oracle_is_named():
    assert EvaluationConfig("frontier").operator == "console"
    with pytest.raises(ValueError, match="operator = 'human': expected one of console, oracle"):
        EvaluationConfig("frontier", operator="human")
    scene = sim.parse_scene(TINY)
    spec = RunSpec(scene.name, 0, "equal", 0, 7)
    cases = (("equal", EvaluationConfig("frontier").weights_of("equal")),)
    record = run_one(scene, spec, EvaluationConfig("frontier", cases=cases))
    assert record.operator == "console"
    oracle = run_one(scene, spec, EvaluationConfig("frontier", cases=cases, operator="oracle"))
    assert oracle.operator == "oracle" and oracle.operator_s == 0.0
    assert record.as_dict()["missed_victims"] == record.victims_total - record.victims_found
    assert isinstance(make_operator("console", scene, seed=1), ConsoleOperator)
    assert isinstance(make_operator("oracle", scene, seed=1), OracleOperator)
    with pytest.raises(ValueError, match="oracle operator has no OperatorModel"):
        make_operator("oracle", scene, seed=1, model=OperatorModel())


def test_the_evaluate_command_takes_the_operator_by_name(tmp_path):
    path = tmp_path / "tiny.txt"
    path.write_text(TINY)
    out = tmp_path / "o.json"
    args = ["--scenes", str(path), "--controller", "frontier", "--cases", "equal", "--repeats", "1"]
    code, stdout, _ = invoke(*args, "--json", str(out))
    assert code == 0 and "missed" in stdout
    data = json.loads(out.read_text())
    assert data["summary"]["config"]["operator"] == "console"
    assert {r["operator"] for r in data["runs"]} == {"console"}
    code, _, _ = invoke(*args, "--operator", "oracle", "--json", str(out))
    assert code == 0
    assert json.loads(out.read_text())["summary"]["config"]["operator"] == "oracle"
    code, _, stderr = invoke(*args, "--operator", "human")
    assert code == 2 and "--operator 'human': give one of console, oracle" in stderr


def test_the_robots_mind_never_calls_the_operators_judgement():
    """``operator_model`` sits in ``server.deliberation`` only so that the study and the lab
    share it; no decision of the robot imports it."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[3] / "server" / "deliberation"
    for path in sorted(root.rglob("*.py")):
        if path.name == "operator_model.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                assert node.module != "server.deliberation.operator_model", path
