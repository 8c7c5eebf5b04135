"""Training the victim-call slot (``server.deliberation.slot_victim``; issue 16, point 2).

The product controller — MAXQ over the shipped policy, its target rule, semi-autonomous,
the lab's fallible ``ConsoleOperator`` answering — runs on generated mixed-heat scenes
(``GeneratorConfig(heat="mixed")``: warm objects inside the human band, cooled and buried
victims, a real sensor) with an ``ExploringSlot``: every possible victim seen from its best
view gets a uniform random call (tag, dismiss, ask). After each run the truth of the scene
scores each call (``slot_victim.call_reward``: +1 a victim tagged, −1 anything else tagged,
0 a dismissal, ``call_cost`` more for each ask), and the bandit's table (``SlotTable``)
averages the rewards per observed state and call. Uniform calls make every state's means
unbiased estimates of what each call earns there (a contextual bandit: a call changes what
the robot learns of that candidate, not the states it meets next, apart from the prompt's
wait). The truth scores only: the state is what the robot's thermal image showed.

``OBJECTIVE``: what the slot is for, per run — victims found − false tags − ``COST_PER_S``
× the operator's seconds; ``call_cost`` in training is that price of one answer at the
operator's median reaction time. Pure compute; ``jobs > 1`` runs trials in local
processes (each with the policy once).
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from server.deliberation.config import ControllerConfig
from server.deliberation.controller import Controller
from server.deliberation.decisions import Mode
from server.deliberation.operator_model import OperatorModel
from server.deliberation.policy import Policy
from server.deliberation.slot_victim import (
    ACTIONS,
    ExploringSlot,
    LearnedSlot,
    SlotState,
    SlotTable,
    VictimSlot,
    call_reward,
)
from server.deliberation.targeting import DirectionPicker
from server.deliberation.training_rules import TrainingRules
from server.lab.episode import run_episode
from server.lab.evaluation import RunRecord, run_seed
from server.lab.operators import ConsoleOperator, SceneJudge
from sim.generator import GeneratorConfig, generate_scene
from sim.scene import Scene

__all__ = [
    "COST_PER_S",
    "OBJECTIVE",
    "TRAIN_SEED",
    "CallSample",
    "call_cost",
    "mixed_scenes",
    "objective",
    "rule_value",
    "slot_samples",
    "train_slot",
]

COST_PER_S = 0.05
"""What one second of the operator's time is worth, in victims: 20 s of answering (about
eight prompts at the median 2.5 s) is worth one victim found, or one false tag avoided."""
OBJECTIVE = f"victims found − false tags − {COST_PER_S} × operator seconds"
TRAIN_SEED = 200_000
"""The first generator seed of the training scenes (the unseen test scenes: 91000 …)."""


def call_cost(model: OperatorModel | None = None) -> float:
    """The price of one ask in training: ``COST_PER_S`` × the median reaction time."""
    return COST_PER_S * (model or OperatorModel()).reaction_s


def objective(record: RunRecord) -> float:
    """``OBJECTIVE`` of one run."""
    return record.victims_found - record.false_tags - COST_PER_S * record.operator_s


def mixed_scenes(count: int, seed: int) -> list[Scene]:
    """``count`` generated 20 × 20 mixed-heat scenes, generator seeds ``seed`` …, named as
    ``hri-console scene generate`` names them (``gen-SEED``)."""
    config = GeneratorConfig(heat="mixed")
    return [
        generate_scene(seed=seed + i, config=config, name=f"gen-{seed + i}") for i in range(count)
    ]


@dataclass(frozen=True, slots=True)
class CallSample:
    """One call of a run, scored: the state's table row, the call's index, its reward, and
    the view's ``p`` (for the off-policy value of a hand rule, ``rule_value``)."""

    state: int
    call: int
    reward: float
    p: float


def _run(
    scene: Scene, start: int, seed: int, policy: Policy, slot: VictimSlot, cost: float
) -> list[CallSample]:
    controller = Controller(
        scene.width,
        scene.height,
        cell_m=scene.cell_m,
        brain=policy.brain("maxq", learning=False, seed=seed),
        mode=Mode.SEMI_AUTO,
        picker=DirectionPicker(),
        rules=TrainingRules(SceneJudge(scene), shield=True),
        seed=seed,
        config=ControllerConfig(victim_slot=slot),
    )
    run_episode(scene, start, controller, seed=seed, operator=ConsoleOperator(seed=seed))
    assert controller.victims.slot is not None
    tagged = {t.cell for t in controller.tagged}
    out = []
    for cell, (state, made, p) in controller.victims.slot.calls.items():
        assert isinstance(state, SlotState)
        reward = call_reward(
            made, tagged=cell in tagged, victim=scene.kind(*cell).is_victim, call_cost=cost
        )
        out.append(CallSample(state.index, ACTIONS.index(made), reward, p))
    return out


_WORKER: dict[str, Policy] = {}


def _init(policy_bytes: bytes) -> None:
    _WORKER["policy"] = Policy.from_bytes(policy_bytes, source="the policy")


def _work(job: tuple[Scene, int, int, VictimSlot, float]) -> list[CallSample]:
    scene, start, seed, slot, cost = job
    return _run(scene, start, seed, _WORKER["policy"], slot, cost)


def slot_samples(
    scenes: Sequence[Scene],
    policy: Policy,
    *,
    slot: VictimSlot | None = None,
    seed: int = 0,
    cost: float | None = None,
    jobs: int = 1,
) -> list[CallSample]:
    """Every call of one run per scene × start (``slot``: an ``ExploringSlot`` by default),
    scored; each run seeded as ``evaluate`` seeds it (base ``seed``, case ``"train"``)."""
    used = slot or ExploringSlot()
    price = call_cost() if cost is None else cost
    jobs_list = [
        (scene, start, run_seed(seed, scene.name, start, "train", 0), used, price)
        for scene in scenes
        for start in range(len(scene.starts))
    ]
    if jobs <= 1:
        _WORKER["policy"] = policy
        return [s for job in jobs_list for s in _work(job)]
    with ProcessPoolExecutor(jobs, initializer=_init, initargs=(policy.to_bytes(),)) as pool:
        return [s for found in pool.map(_work, jobs_list) for s in found]


def train_slot(samples: Sequence[CallSample], *, min_count: int = 5) -> LearnedSlot:
    """The greedy slot over the samples' means (``SlotTable``)."""
    table = SlotTable()
    for s in samples:
        table.add(SlotState.of_index(s.state), ACTIONS[s.call], s.reward)
    return table.learned(min_count=min_count)


def rule_value(samples: Sequence[CallSample], slot: VictimSlot) -> float:
    """The mean reward per call that ``slot`` would earn on the calls of ``samples``, made
    uniformly at random among the three (an ``ExploringSlot`` in semi_auto): the inverse-
    propensity estimate, 3 × the mean of the rewards where the random call was ``slot``'s
    own (unbiased for any slot; it picks the best hand rule on the training scenes without
    running it)."""
    if not samples:
        raise ValueError("rule_value: no samples")
    rng = np.random.default_rng(0)
    total = 0.0
    for s in samples:
        made = slot.choose(s.p, SlotState.of_index(s.state), ACTIONS, rng)
        if ACTIONS.index(made) == s.call:
            total += len(ACTIONS) * s.reward
    return total / len(samples)
