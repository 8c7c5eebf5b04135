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
from dataclasses import asdict, dataclass, field
from typing import Any, Literal, cast

from server.deliberation.baselines.nearest_frontier import FrontierBrain
from server.deliberation.brain import Brain, default_brain
from server.deliberation.config import ControllerConfig
from server.deliberation.decisions import Mode
from server.deliberation.exploration import (
    WEIGHTING_CASES,
    ExplorationCoefficients,
    ExplorationWeights,
)
from server.deliberation.maxq_paper import PaperPicker, PaperTables, bind, evaluation_agent
from server.deliberation.policy import Policy, PolicyError
from server.deliberation.slot_victim import VictimSlot
from server.deliberation.targeting import DirectionPicker, NearestFrontierPicker, TargetPicker
from server.deliberation.training_rules import TrainingRules
from server.lab.episode import Measures, run_episode
from server.lab.errors import EvaluationError
from server.lab.evaluation_criteria import CriteriaProbe, ProbedController, ProbedPicker
from server.lab.executor import Executor, LocalExecutor, Outcome
from server.lab.operators import OPERATORS, SceneJudge, make_operator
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

ControllerName = Literal[
    "maxq", "flat", "frontier", "frontier-rule", "maxq-untrained", "maxq-paper"
]
CONTROLLERS: tuple[ControllerName, ...] = (
    "maxq",
    "flat",
    "frontier",
    "frontier-rule",
    "maxq-untrained",
    "maxq-paper",
)
"""The controllers the protocol can evaluate; ``maxq``, ``flat`` and ``maxq-paper`` (the
paper-faithful MAXQ of ``server.deliberation.maxq_paper``) need a policy."""

ATTRIBUTION: tuple[ControllerName, ...] = (
    "frontier",
    "frontier-rule",
    "maxq",
    "maxq-untrained",
    "flat",
)
"""The controllers of the attribution table, in its order: the hand rules first."""

HAND_RULES: tuple[ControllerName, ...] = ("frontier", "frontier-rule")
"""The controllers that learn nothing and whose every decision is written down."""

CUSTOM_CASE = "custom"
"""The name of an extra weighting case with the operator's own w_l, w_p, w_q."""

DEFAULT_MAX_STEPS = 3000
STEPS_PER_CELL = 4
"""The default step limit: ``DEFAULT_MAX_STEPS``, or this many per cell of a larger grid."""

_LEARNED = ("maxq", "flat", "maxq-paper")


def select_cases(
    spec: str, *, custom: ExplorationWeights | None = None
) -> tuple[tuple[str, ExplorationWeights], ...]:
    """The weighting cases named by ``spec``: ``"all"`` or a comma-separated list of
    ``WEIGHTING_CASES`` names, in the order given (repeats dropped); ``custom`` weights add
    a case named ``"custom"``. ``ValueError`` names an unknown case."""
    names = [part.strip() for part in spec.split(",")]
    if spec.strip() == "all":
        names = list(WEIGHTING_CASES)
    chosen: dict[str, ExplorationWeights] = {}
    for name in names:
        if name not in WEIGHTING_CASES:
            known = ", ".join(WEIGHTING_CASES)
            shown = "an empty name" if not name else repr(name)
            raise ValueError(
                f"--cases {spec!r}: {shown} is not a weighting case; give 'all' or a "
                f"comma-separated list of {known}"
            )
        chosen.setdefault(name, WEIGHTING_CASES[name])
    if custom is not None:
        chosen[CUSTOM_CASE] = custom
    return tuple(chosen.items())


@dataclass(frozen=True, slots=True)
class EvaluationConfig:
    """How to evaluate: the controller, the weighting cases (name, weights), the repeats of
    every scene × start × case, the step limit of a run, the base seed and the coefficients
    of eqs. (8)–(10), and the simulated operator who answers the prompts (``operator``:
    ``"console"``, the default, sees only what the console shows; ``"oracle"`` answers from
    the scene's truth, for comparison only). ``ValueError`` names a bad field.

    ``max_steps = None`` scales the limit with the scene (``step_limit``): 3000 steps, as in
    training (about four times what a good explorer needs on 20 × 20), or 4 per cell on a
    larger grid (nearest frontier needs about 1.8 per cell on generated 40 × 40 and 60 × 60
    scenes), so that a big scene is not cut short by a limit meant for a small one."""

    controller: ControllerName
    cases: tuple[tuple[str, ExplorationWeights], ...] = tuple(WEIGHTING_CASES.items())
    repeats: int = 6
    max_steps: int | None = None
    seed: int = 0
    coefficients: ExplorationCoefficients = field(default_factory=ExplorationCoefficients)
    operator: str = OPERATORS[0]
    victim_slot: VictimSlot | None = None
    """Who calls a possible victim from its best view (``slot_victim``; issue 16, point
    2): ``None`` keeps the paper's rule on ``p``."""

    def __post_init__(self) -> None:
        if self.operator not in OPERATORS:
            raise ValueError(
                f"operator = {self.operator!r}: expected one of {', '.join(OPERATORS)}"
            )
        if self.controller not in CONTROLLERS:
            raise ValueError(
                f"controller = {self.controller!r}: expected one of {', '.join(CONTROLLERS)}"
            )
        if not self.cases:
            raise ValueError("cases: give at least one weighting case")
        names = [name for name, _ in self.cases]
        if len(set(names)) != len(names):
            raise ValueError(f"cases {names}: every case name must be different")
        for name, weights in self.cases:
            if not isinstance(weights, ExplorationWeights):
                raise ValueError(f"case {name!r}: weights must be ExplorationWeights")
        if isinstance(self.repeats, bool) or not isinstance(self.repeats, int):
            raise ValueError(f"repeats = {self.repeats!r}: must be a whole number")
        if self.repeats < 1:
            raise ValueError(f"repeats = {self.repeats!r}: must be at least 1")
        if self.max_steps is not None and self.max_steps < 1:
            raise ValueError(f"max_steps = {self.max_steps!r}: must be at least 1")
        if not isinstance(self.coefficients, ExplorationCoefficients):
            raise ValueError("coefficients must be ExplorationCoefficients")

    @property
    def needs_policy(self) -> bool:
        """Whether the controller is a learned one (``maxq``, ``flat``)."""
        return self.controller in _LEARNED

    def step_limit(self, scene: Scene) -> int:
        """The step limit of a run on ``scene``."""
        if self.max_steps is not None:
            return self.max_steps
        return max(DEFAULT_MAX_STEPS, STEPS_PER_CELL * scene.width * scene.height)

    def weights_of(self, case: str) -> ExplorationWeights:
        """The weights of the case called ``case``."""
        for name, weights in self.cases:
            if name == case:
                return weights
        raise KeyError(case)


@dataclass(frozen=True, slots=True)
class RunSpec:
    """One run of the protocol: which scene, start, case and repeat, and its seed."""

    scene: str
    start: int
    case: str
    repeat: int
    seed: int


@dataclass(frozen=True, slots=True, kw_only=True)
class RunRecord(Measures):
    """One run of the protocol: which (scene, start, case, repeat, controller, seed, step
    limit ``max_steps``) and what it did (``Measures``, and each weight's criterion:
    ``evaluation_criteria.CRITERIA``)."""

    scene: str
    start: int
    case: str
    repeat: int
    controller: str
    seed: int
    max_steps: int
    operator: str = OPERATORS[0]
    climb_moves: int = 0
    turns: int = 0
    targets: int = 0
    target_steps: float = 0.0
    target_jump: float = 0.0
    frontier_mean: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        """The record as plain JSON-able values (with the totals ``collision_total`` and
        ``missed_victims``)."""
        return {
            **asdict(self),
            "collision_total": self.collision_total,
            "missed_victims": self.missed_victims,
        }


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
