"""The paper's evaluation protocol (Sec. VI-B): every scene × every start × each weighting case
× repeats, one semi-autonomous run each, with a simulated operator answering the prompts.

A run is seeded from (base seed, scene name, start, case, repeat) and from nothing else, so
every controller meets the same wheel slips and the same sensor noise in the same run: the
controllers are compared on common random numbers. The controller is chosen by name:
``"maxq"`` and ``"flat"`` are greedy agents over a trained ``Policy``'s tables,
``"frontier"`` the nearest-frontier baseline (which ignores the exploration weights: it
always heads for the nearest cell of interest, so its cases differ only in their seeds).
Two controls attribute MAXQ's figures (issue 16): ``"frontier-rule"`` is nearest-frontier's
hand-written brain with MAXQ's own target rule (the ``DirectionPicker``: ``isolated_first``,
D_E's tie-breaks) — the rule without any learning; ``"maxq-untrained"`` is MAXQ's hierarchy
and target rule over all-zero tables — the learning without its tables.

Pure compute: scenes and policies come in as objects, records go out
(``evaluation_stats.summarize`` turns them into the paper's figures). ``jobs > 1`` spreads
the runs over local worker processes, and an ``executor`` (``server.lab.executor``: local
processes or a Ray cluster) wherever it says; the records are the same as with one process.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict
from typing import Any, cast

from server.deliberation.baselines.nearest_frontier import FrontierBrain
from server.deliberation.brain import Brain, default_brain
from server.deliberation.config import ControllerConfig
from server.deliberation.decisions import Mode
from server.deliberation.maxq_paper import PaperPicker, PaperTables, bind, evaluation_agent
from server.deliberation.policy import Policy, PolicyError
from server.deliberation.targeting import DirectionPicker, NearestFrontierPicker, TargetPicker
from server.deliberation.training_rules import TrainingRules
from server.lab.episode import run_episode
from server.lab.errors import EvaluationError
from server.lab.evaluation_config import (
    ATTRIBUTION,
    CONTROLLERS,
    CUSTOM_CASE,
    HAND_RULES,
    ControllerName,
    EvaluationConfig,
    RunRecord,
    RunSpec,
    select_cases,
)
from server.lab.evaluation_criteria import CriteriaProbe, ProbedController, ProbedPicker
from server.lab.executor import Executor, LocalExecutor, Outcome
from server.lab.operators import SceneJudge, make_operator
from sim.scene import Scene

__all__ = [
    "ATTRIBUTION",
    "CONTROLLERS",
    "CUSTOM_CASE",
    "HAND_RULES",
    "ControllerName",
    "EvaluationConfig",
    "RunRecord",
    "RunSpec",
    "evaluate",
    "plan_runs",
    "run_one",
    "run_seed",
    "select_cases",
    "work_run",
    "worker_state",
]


def run_seed(base: int, scene: str, start: int, case: str, repeat: int) -> int:
    """The seed of one run, from (base seed, scene name, start, case, repeat) only: stable
    across processes and Python versions (BLAKE2b, not ``hash``), below 2**48 so that any
    JSON reader holds it exactly."""
    key = f"{base}\x1f{scene}\x1f{start}\x1f{case}\x1f{repeat}".encode()
    return int.from_bytes(hashlib.blake2b(key, digest_size=6).digest(), "big")


def plan_runs(scenes: Sequence[Scene], config: EvaluationConfig) -> list[RunSpec]:
    """Every run of the protocol, scene by scene, start by start, case by case."""
    _check_names(scenes)
    return [
        RunSpec(
            scene.name, start, case, repeat, run_seed(config.seed, scene.name, start, case, repeat)
        )
        for scene in scenes
        for start in range(len(scene.starts))
        for case, _ in config.cases
        for repeat in range(config.repeats)
    ]


def _check_names(scenes: Sequence[Scene]) -> None:
    if not scenes:
        raise ValueError("no scenes to evaluate on")
    seen: set[str] = set()
    for scene in scenes:
        if scene.name in seen:
            raise ValueError(
                f"two scenes are both named {scene.name!r}: records are keyed by the scene's "
                "name, so give every scene its own '# scene:' name"
            )
        seen.add(scene.name)


def _brain(config: EvaluationConfig, policy: Policy | None, seed: int) -> Brain:
    if config.controller in HAND_RULES:
        return FrontierBrain()
    if config.controller == "maxq-untrained":
        return default_brain(None, seed)  # MAXQ over all-zero tables
    if config.controller == "maxq-paper" and policy is not None:
        policy.brain("maxq-paper")  # PolicyError when the policy has no maxq-paper tables
        tables = policy.tables["maxq-paper"]
        assert isinstance(tables, PaperTables)
        return evaluation_agent(tables, seed)  # learns on during the run, from a copy
    if policy is None:
        raise PolicyError(
            f"the {config.controller} controller needs a policy; pass one "
            "(`hri-console train --out FILE`, then --policy FILE)"
        )
    agent = policy.brain(config.controller, learning=False, seed=seed)
    # The agents expose ``identifying`` as a read-only property where ``Brain`` declares a
    # plain attribute; the controller only reads it.
    return cast(Brain, agent)


def _picker(config: EvaluationConfig) -> TargetPicker:
    """The baseline explores the nearest frontier; the learners, and the hand rule given
    their target rule (``frontier-rule``), by direction (eqs. 7–10)."""
    if config.controller == "frontier":
        return NearestFrontierPicker()
    if config.controller == "maxq-paper":
        return PaperPicker(coefficients=config.coefficients)  # its D_E is its own
    return DirectionPicker(coefficients=config.coefficients)


def run_one(
    scene: Scene, spec: RunSpec, config: EvaluationConfig, policy: Policy | None = None
) -> RunRecord:
    """One run: a semi-autonomous controller with ``spec.case``'s weights, its prompts
    answered by ``config.operator`` (``make_operator``, seeded by the run's seed); the
    ``SceneJudge`` only scores the reward (a greedy agent does not learn from it)."""
    probe = CriteriaProbe(scene)
    brain = _brain(config, policy, spec.seed)
    controller = ProbedController(
        scene.width,
        scene.height,
        cell_m=scene.cell_m,
        brain=brain,
        mode=Mode.SEMI_AUTO,
        weights=config.weights_of(spec.case),
        picker=ProbedPicker(_picker(config), probe),
        rules=TrainingRules(SceneJudge(scene), shield=True),
        seed=spec.seed,
        config=ControllerConfig(victim_slot=config.victim_slot),
    )
    controller.probe = probe
    bind(brain, controller)  # maxq-paper reads the controller's map
    try:
        result = run_episode(
            scene,
            spec.start,
            controller,
            seed=spec.seed,
            max_steps=config.step_limit(scene),
            operator=make_operator(config.operator, scene, seed=spec.seed),
        )
    except Exception as exc:
        raise EvaluationError(
            f"run scene {spec.scene!r} start {spec.start} case {spec.case!r} repeat "
            f"{spec.repeat} (seed {spec.seed}) of the {config.controller} controller failed: "
            f"{type(exc).__name__}: {exc}"
        ) from exc
    limit = config.step_limit(scene)
    return RunRecord(
        **asdict(spec),
        controller=config.controller,
        max_steps=limit,
        operator=config.operator,
        **result.measures(),
        **probe.measures(),
    )


# -- the workers: each gets the scenes and the policy once -------------------------------------
def worker_state(context: tuple[Mapping[str, Scene], EvaluationConfig, bytes | None]) -> Any:
    """A worker's state from the context ``evaluate`` ships: (scenes by name, config, the
    policy as bytes); the policy is read back once per worker, not once per run."""
    scenes, config, policy_bytes = context
    policy = None if policy_bytes is None else Policy.from_bytes(policy_bytes, source="the policy")
    return scenes, config, policy


def work_run(state: Any, spec: RunSpec) -> RunRecord:
    """One run in a worker (``executor.Executor``'s ``work``)."""
    scenes, config, policy = state
    return run_one(scenes[spec.scene], spec, config, policy)


def evaluate(
    scenes: Iterable[Scene],
    config: EvaluationConfig,
    *,
    policy: Policy | None = None,
    jobs: int = 1,
    progress: Callable[[RunRecord], None] | None = None,
    executor: Executor | None = None,
) -> list[RunRecord]:
    """Run the protocol; the records in ``plan_runs`` order. ``progress`` is called once per
    finished run (in finishing order when ``jobs > 1``). The runs go to ``executor`` when one
    is given, else to ``jobs`` local processes when ``jobs > 1``, else run here. Refuses,
    before any run, scenes with the same name, a learned controller without a policy or a
    policy without its tables (``PolicyError``), and ``jobs < 1``. A failed run ends the
    evaluation with its error (a run whose worker died is run once more first)."""
    scene_list = list(scenes)
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs = {jobs!r}: must be a whole number, at least 1")
    specs = plan_runs(scene_list, config)
    if config.needs_policy:
        _brain(config, policy, 0)  # PolicyError now, not in the first run
    by_name = {scene.name: scene for scene in scene_list}
    if executor is None and (jobs == 1 or len(specs) == 1):
        records = []
        for spec in specs:
            record = run_one(by_name[spec.scene], spec, config, policy)
            records.append(record)
            if progress is not None:
                progress(record)
        return records
    if executor is None:
        executor = LocalExecutor(min(jobs, len(specs)))

    def finished(outcome: Outcome[RunSpec, RunRecord]) -> None:
        if not outcome.ok:
            # A failed run ends the evaluation: the executor drops the queued runs.
            if outcome.exception is not None:
                raise outcome.exception
            raise EvaluationError(f"run {outcome.unit} failed: {outcome.error}")
        if progress is not None:
            progress(cast(RunRecord, outcome.result))

    outcomes = executor.run(
        work_run,
        specs,
        context=(by_name, config, None if policy is None else policy.to_bytes()),
        setup=worker_state,
        on_outcome=finished,
    )
    return [cast(RunRecord, o.result) for o in outcomes]
