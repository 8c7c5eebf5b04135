"""Training MAXQ and flat Q-learning on freshly generated scenes, as the paper did.

Every trial is a new random layout (``sim.generator.generate_scene``), seeded from the run's
seed and the trial number, so a run is reproducible and the two learners see the same
scenes. HC requests are answered by the ``OracleOperator``; tags and exits are judged by the
truth of the scene (``SceneJudge``). Moves are not shielded: collisions must teach. Pure
compute — the command writes the files.

Two curves come out of a run. The *training* curve is each trial's reward while learning:
epsilon-greedy, under the paper's schedule (``DecaySchedule``), so early on it measures the
exploration noise as much as what was learned. The *evaluation* curve is the standard RL
complement: at checkpoints (``evaluation_checkpoints``) a frozen copy of the tables drives
a greedy, non-learning agent over a fixed set of held-out generated scenes
(``eval_scene_seed``, apart from every training scene), and the mean reward, steps,
coverage and collisions are recorded (``EvaluationRecord``). Evaluation touches nothing
training uses — not the tables, not the agent's step counter or RNG — so a run's training
is bit for bit the same with and without it. ``convergence.settled_trial`` reads
convergence off it.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from server.deliberation.baselines.flat_q import FlatQAgent, FlatQTable
from server.deliberation.brain import Brain
from server.deliberation.controller import Controller
from server.deliberation.decisions import Mode
from server.deliberation.maxq.agent import MaxQAgent
from server.deliberation.maxq.learner import DecaySchedule, MaxQTables
from server.deliberation.maxq_paper import (
    PaperMaxQAgent,
    PaperPicker,
    PaperTables,
    bind,
    evaluation_agent,
    paper_schedule,
)
from server.deliberation.targeting import DirectionPicker, TargetPicker
from server.deliberation.training_rules import TrainingRules
from server.lab.episode import EpisodeResult, run_episode
from server.lab.operators import OracleOperator, SceneJudge
from sim.generator import generate_scene
from sim.scene import Scene

__all__ = [
    "EvaluationRecord",
    "Learner",
    "TrainingConfig",
    "TrainingRun",
    "TrialRecord",
    "eval_scene_seed",
    "evaluate",
    "evaluation_checkpoints",
    "train",
]

Learner = Literal["maxq", "flat", "maxq-paper"]


@dataclass(frozen=True, slots=True)
class TrainingConfig:
    """How to train. ``max_steps`` caps a trial (the early, random ones wander): 1500 robot
    steps, about twice what a good policy needs on 20 × 20.

    Greedy evaluation (see ``evaluation_checkpoints``): ``eval_scenes`` held-out scenes
    (0: no evaluation), after every trial up to ``eval_dense`` and then every
    ``eval_every`` trials. The defaults, 6 scenes, dense to 30, then every 100, are chosen
    from where learning happens and what it costs: under the paper's schedule epsilon
    reaches 0 and alpha its floor after 10,000 primitive steps, about 13 trials of 20 × 20,
    so the curves move within the first 20–30 trials and trial-by-trial resolution is
    needed there; after that the learning rate is at its floor (0.05) and a checkpoint
    every 100 trials shows whether the greedy policy holds. A checkpoint costs about as
    much as ``eval_scenes`` trials, so 1,800 trials add 49 checkpoints, ~300 evaluation
    episodes (17–20 % more simulated steps than training, measured) — 6 scenes, each start
    of the generator used twice, keep one bad scene from deciding the mean within that
    budget.
    """

    trials: int = 1800
    seed: int = 0
    width: int = 20
    height: int = 20
    max_steps: int = 1500
    gamma: float = 0.95
    schedule: DecaySchedule = field(default_factory=DecaySchedule)
    eval_scenes: int = 6
    eval_dense: int = 30
    eval_every: int = 100

    def __post_init__(self) -> None:
        if self.trials < 1:
            raise ValueError(f"trials = {self.trials!r}: must be at least 1")
        if not 0 <= self.eval_scenes <= MAX_EVAL_SCENES:
            raise ValueError(
                f"eval_scenes = {self.eval_scenes!r}: must lie in 0..{MAX_EVAL_SCENES}"
            )
        if self.eval_dense < 0:
            raise ValueError(f"eval_dense = {self.eval_dense!r}: must be ≥ 0")
        if self.eval_every < 1:
            raise ValueError(f"eval_every = {self.eval_every!r}: must be at least 1")
        if not (8 <= self.width <= 60 and 8 <= self.height <= 60):
            raise ValueError(
                f"training scenes of {self.width}×{self.height}: sizes run from 8 to 60"
            )
        if self.max_steps < 10:
            raise ValueError(f"max_steps = {self.max_steps!r}: must be at least 10")


@dataclass(frozen=True, slots=True)
class TrialRecord:
    """One trial's outcome: a point of the learning curve."""

    trial: int
    learner: str
    reward: float
    steps: int
    fully_explored: bool
    coverage: float
    collisions: int
    victims_found: int
    victims_total: int
    false_tags: int
    hc_requests: int
    epsilon: float


@dataclass(frozen=True, slots=True)
class EvaluationRecord:
    """One checkpoint of the evaluation curve: the greedy policy after ``trial`` training
    trials (0: untrained), averaged over the held-out scenes."""

    trial: int
    learner: str
    scenes: int
    reward: float
    reward_min: float
    steps: float
    coverage: float
    collisions: float
    fully_explored: int
    exited_early: int
    victims_found: int
    victims_total: int


@dataclass(slots=True)
class TrainingRun:
    """A learner's tables and curves."""

    learner: str
    tables: MaxQTables | FlatQTable | PaperTables
    records: list[TrialRecord]
    steps_done: int
    evaluations: list[EvaluationRecord] = field(default_factory=list)

    @property
    def stored_values(self) -> int:
        """How many values the learner stores."""
        return self.tables.stored_values


MAX_EVAL_SCENES = 1000
_EVAL_SEED_BASE = 1 << 50
"""Held-out scene seeds start here: training seeds (``seed * 1_000_003 + trial``) stay far
below it for any seed under 10⁹."""


def trial_scene_seed(seed: int, trial: int) -> int:
    """The generator seed of one trial's scene (shared by both learners)."""
    return seed * 1_000_003 + trial


def eval_scene_seed(seed: int, index: int) -> int:
    """The generator seed of held-out scene ``index`` of a run: a range no training scene
    of any run uses, so the evaluation scenes are never trained on."""
    if not 0 <= index < MAX_EVAL_SCENES:
        raise ValueError(f"index = {index!r}: must lie in 0..{MAX_EVAL_SCENES - 1}")
    return _EVAL_SEED_BASE + seed * MAX_EVAL_SCENES + index


def evaluation_checkpoints(trials: int, *, dense: int, every: int) -> list[int]:
    """The numbers of training trials after which the greedy policy is evaluated: 0 (the
    untrained policy), every trial up to ``dense``, then every ``every``-th, and the last."""
    points = set(range(min(dense, trials) + 1))
    points.update(range(every, trials + 1, every))
    points.add(trials)
    return sorted(points)


def _agent(
    learner: Learner,
    tables: MaxQTables | FlatQTable | PaperTables,
    *,
    schedule: DecaySchedule | None,
    rng: np.random.Generator,
    learning: bool,
) -> MaxQAgent | FlatQAgent | PaperMaxQAgent:
    if learner == "maxq-paper":
        assert isinstance(tables, PaperTables)
        return PaperMaxQAgent(tables, schedule=schedule, rng=rng, learning=learning)
    if learner == "maxq":
        assert isinstance(tables, MaxQTables)
        return MaxQAgent(tables, schedule=schedule, rng=rng, learning=learning)
    assert isinstance(tables, FlatQTable)
    return FlatQAgent(tables, schedule=schedule, rng=rng, learning=learning)


def train(
    learner: Learner,
    config: TrainingConfig = TrainingConfig(),
    *,
    progress: Callable[[TrialRecord], None] | None = None,
    on_evaluation: Callable[[EvaluationRecord], None] | None = None,
) -> TrainingRun:
    """Train one learner for ``config.trials`` trials, evaluating its greedy policy at the
    checkpoints of ``config`` (see the module docstring)."""
    rng = np.random.default_rng(config.seed)
    tables: MaxQTables | FlatQTable | PaperTables
    if learner == "maxq":
        tables = MaxQTables(gamma=config.gamma)
    elif learner == "flat":
        tables = FlatQTable(gamma=config.gamma)
    elif learner == "maxq-paper":
        tables = PaperTables(gamma=config.gamma)
    else:
        raise ValueError(f"learner = {learner!r}: expected 'maxq', 'flat' or 'maxq-paper'")
    schedule = config.schedule
    if learner == "maxq-paper" and schedule == DecaySchedule():
        schedule = paper_schedule(config.trials, config.max_steps)  # see its docstring
    agent = _agent(learner, tables, schedule=schedule, rng=rng, learning=True)
    held_out = [
        generate_scene(config.width, config.height, seed=eval_scene_seed(config.seed, i))
        for i in range(config.eval_scenes)
    ]
    checkpoints = set(
        evaluation_checkpoints(config.trials, dense=config.eval_dense, every=config.eval_every)
    )
    records: list[TrialRecord] = []
    evaluations: list[EvaluationRecord] = []

    def checkpoint(done: int) -> None:
        if held_out and done in checkpoints:
            evaluations.append(evaluate(learner, tables, held_out, config, trial=done))
            if on_evaluation is not None:
                on_evaluation(evaluations[-1])

    checkpoint(0)
    for trial in range(config.trials):
        trial_seed = trial_scene_seed(config.seed, trial)
        scene = generate_scene(config.width, config.height, seed=trial_seed)
        start = trial % len(scene.starts)
        epsilon = agent.epsilon
        result = run_trial(scene, start, agent, config, seed=trial_seed)
        record = TrialRecord(
            trial=trial,
            learner=learner,
            reward=result.reward,
            steps=result.steps,
            fully_explored=result.fully_explored,
            coverage=result.coverage,
            collisions=result.collision_total,
            victims_found=result.victims_found,
            victims_total=result.victims_total,
            false_tags=result.false_tags,
            hc_requests=result.hc_requests,
            epsilon=epsilon,
        )
        records.append(record)
        if progress is not None:
            progress(record)
        checkpoint(trial + 1)
    return TrainingRun(learner, tables, records, agent.steps_done, evaluations)


def evaluate(
    learner: Learner,
    tables: MaxQTables | FlatQTable | PaperTables,
    scenes: list[Scene],
    config: TrainingConfig,
    *,
    trial: int,
) -> EvaluationRecord:
    """The greedy policy of ``tables`` on ``scenes``: one checkpoint of the evaluation curve.

    The tables are copied and driven by a fresh agent that does not learn (epsilon 0, no
    updates, its own RNG), so training's tables, step counter and RNG are untouched. The
    conditions are training's — same rewards, simulated operator answering HC, unshielded
    (the policy's own collisions count), ``max_steps`` — without the trainer's hand: no
    exploration, no learning, and an exit is an exit (training refuses early exits so that
    random trials explore; a frozen greedy policy that wants to leave would repeat the
    refused exit forever, so here it leaves, paying the paper's −10 and losing the cells it
    did not explore). Scene ``i`` starts at start ``i mod 3`` with seed ``i``.
    """
    if not scenes:
        raise ValueError("no scenes to evaluate on")
    frozen = copy.deepcopy(tables)
    results: list[EpisodeResult] = []
    for i, scene in enumerate(scenes):
        agent: Brain
        if isinstance(frozen, PaperTables):
            agent = evaluation_agent(frozen, i)  # learns on, from its own copy
        else:
            agent = _agent(
                learner, frozen, schedule=None, rng=np.random.default_rng(i), learning=False
            )
        start = i % len(scene.starts)
        results.append(run_trial(scene, start, agent, config, seed=i, refuse_early_exit=False))
    n = len(results)
    return EvaluationRecord(
        trial=trial,
        learner=learner,
        scenes=n,
        reward=sum(r.reward for r in results) / n,
        reward_min=min(r.reward for r in results),
        steps=sum(r.steps for r in results) / n,
        coverage=sum(r.coverage for r in results) / n,
        collisions=sum(r.collision_total for r in results) / n,
        fully_explored=sum(r.fully_explored for r in results),
        exited_early=sum(r.exited and not r.fully_explored for r in results),
        victims_found=sum(r.victims_found for r in results),
        victims_total=sum(r.victims_total for r in results),
    )


def run_trial(
    scene: Scene,
    start: int,
    agent: Brain,
    config: TrainingConfig,
    *,
    seed: int,
    refuse_early_exit: bool = True,
) -> EpisodeResult:
    """One training trial: semi-autonomous, unshielded, judged by the scene's truth
    (``refuse_early_exit=False``: an evaluation run, where an exit ends it). Prompts are
    answered by the ``OracleOperator``, named here so that the shipped tables reproduce
    (they were trained so); ``evaluate`` uses the fallible ``ConsoleOperator``. A
    ``maxq-paper`` agent gets its ``PaperPicker`` and is bound to the controller."""
    paper = isinstance(agent, PaperMaxQAgent)
    picker: TargetPicker = PaperPicker() if paper else DirectionPicker()
    controller = Controller(
        scene.width,
        scene.height,
        cell_m=scene.cell_m,
        brain=agent,
        mode=Mode.SEMI_AUTO,
        rules=TrainingRules(SceneJudge(scene), shield=False, refuse_early_exit=refuse_early_exit),
        seed=seed,
        picker=picker,
    )
    bind(agent, controller)
    result = run_episode(
        scene,
        start,
        controller,
        seed=seed,
        max_steps=config.max_steps,
        points=False,
        operator=OracleOperator(scene),
    )
    if isinstance(agent, PaperMaxQAgent):
        # Its curve shows what it learns from: Table I's rewards for its own moves.
        return dataclasses.replace(result, reward=agent.run_reward)
    return result
