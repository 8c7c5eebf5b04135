"""Training MAXQ and flat Q-learning on freshly generated scenes, as the paper did.

Every trial is a new random layout (``sim.generator.generate_scene``), seeded from the run's
seed and the trial number, so a run is reproducible and the two learners see the same
scenes. HC requests are answered by a ``SimulatedOperator``; tags and exits are judged by the
truth of the scene (``SceneJudge``). Moves are not shielded: collisions must teach. Pure
compute — the command writes the files.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from server.deliberation.baselines.flat_q import FlatQAgent, FlatQTable
from server.deliberation.controller import Brain, Controller
from server.deliberation.decisions import Mode
from server.deliberation.episode import EpisodeResult, run_episode
from server.deliberation.maxq.agent import MaxQAgent
from server.deliberation.maxq.learner import DecaySchedule, MaxQTables
from server.deliberation.operators import SceneJudge
from sim.generator import generate_scene
from sim.scene import Scene

__all__ = ["Learner", "TrainingConfig", "TrainingRun", "TrialRecord", "convergence_trial", "train"]

Learner = Literal["maxq", "flat"]


@dataclass(frozen=True, slots=True)
class TrainingConfig:
    """How to train. ``max_steps`` caps a trial (the early, random ones wander): 1500 robot
    steps, about twice what a good policy needs on 20 × 20."""

    trials: int = 1800
    seed: int = 0
    width: int = 20
    height: int = 20
    max_steps: int = 1500
    gamma: float = 0.95
    schedule: DecaySchedule = field(default_factory=DecaySchedule)

    def __post_init__(self) -> None:
        if self.trials < 1:
            raise ValueError(f"trials = {self.trials!r}: must be at least 1")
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


@dataclass(slots=True)
class TrainingRun:
    """A learner's tables and curve."""

    learner: str
    tables: MaxQTables | FlatQTable
    records: list[TrialRecord]
    steps_done: int

    @property
    def stored_values(self) -> int:
        """How many values the learner stores."""
        return self.tables.stored_values


def trial_scene_seed(seed: int, trial: int) -> int:
    """The generator seed of one trial's scene (shared by both learners)."""
    return seed * 1_000_003 + trial


def train(
    learner: Learner,
    config: TrainingConfig = TrainingConfig(),
    *,
    progress: Callable[[TrialRecord], None] | None = None,
) -> TrainingRun:
    """Train one learner for ``config.trials`` trials."""
    rng = np.random.default_rng(config.seed)
    tables: MaxQTables | FlatQTable
    if learner == "maxq":
        tables = MaxQTables(gamma=config.gamma)
        agent: MaxQAgent | FlatQAgent = MaxQAgent(tables, schedule=config.schedule, rng=rng)
    elif learner == "flat":
        tables = FlatQTable(gamma=config.gamma)
        agent = FlatQAgent(tables, schedule=config.schedule, rng=rng)
    else:
        raise ValueError(f"learner = {learner!r}: expected 'maxq' or 'flat'")
    records: list[TrialRecord] = []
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
            collisions=result.collision_count,
            victims_found=result.victims_found,
            victims_total=result.victims_total,
            false_tags=result.false_tags,
            hc_requests=result.hc_requests,
            epsilon=epsilon,
        )
        records.append(record)
        if progress is not None:
            progress(record)
    return TrainingRun(learner, tables, records, agent.steps_done)


def run_trial(
    scene: Scene, start: int, agent: Brain, config: TrainingConfig, *, seed: int
) -> EpisodeResult:
    """One training trial: semi-autonomous, unshielded, judged by the scene's truth."""
    controller = Controller(
        scene.width,
        scene.height,
        cell_m=scene.cell_m,
        brain=agent,
        mode=Mode.SEMI_AUTO,
        judge=SceneJudge(scene),
        shield=False,
        refuse_early_exit=True,
        seed=seed,
    )
    return run_episode(
        scene, start, controller, seed=seed, max_steps=config.max_steps, points=False
    )


def moving_average(values: list[float], window: int) -> list[float]:
    """The trailing mean over ``window`` values (shorter at the start)."""
    out: list[float] = []
    total = 0.0
    for i, v in enumerate(values):
        total += v
        if i >= window:
            total -= values[i - window]
        out.append(total / min(i + 1, window))
    return out


def convergence_trial(rewards: list[float], *, window: int = 50, share: float = 0.95) -> int:
    """The first trial at which the moving-average reward has covered ``share`` of the way
    from its first value to its final level (the mean of the last tenth of the trials).

    Rewards start negative, so "95 % of the final reward" is read as 95 % of the rise from
    the start to the end: the convention that makes the figure independent of the reward's
    zero point. Returns ``len(rewards)`` if it never does.
    """
    if not rewards:
        raise ValueError("no rewards to measure convergence on")
    if not 0 < share <= 1:
        raise ValueError(f"share = {share!r}: must lie in (0, 1]")
    smooth = moving_average(rewards, window)
    tail = max(1, len(rewards) // 10)
    final = float(np.mean(rewards[-tail:]))
    first = smooth[0]
    goal = first + share * (final - first)
    rising = final >= first
    for i, v in enumerate(smooth):
        if (v >= goal) if rising else (v <= goal):
            return i
    return len(rewards)
