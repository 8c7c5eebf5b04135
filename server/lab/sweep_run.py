"""A sweep's plan, its units and its summary (issue 17).

``plan_sweep`` turns a ``SweepSpec`` and the loaded scenes into groups (controller, policy,
base seed: one ``EvaluationConfig`` each) and units (one run of a group: ``SweepUnit``), in a
fixed order. A unit's run is seeded by ``evaluation.run_seed`` from the group's base seed and
the run's scene, start, case and repeat, never by the worker, so a sweep gives the same runs
on every executor. ``run_sweep`` sends the units not done yet to an ``Executor``;
``summarize_sweep`` gives every group's figures (``evaluation_stats``) and, where several
controllers ran the same plan, the attribution table over scene × start clusters
(``attribution``, ``cluster_stats``).
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

from server.deliberation.exploration import WEIGHTING_CASES
from server.deliberation.policy import Policy
from server.lab.attribution import attribute
from server.lab.evaluation import EvaluationConfig, RunRecord, RunSpec, plan_runs, run_one
from server.lab.evaluation_stats import summarize
from server.lab.executor import Executor, Outcome
from server.lab.seeds import over_seeds
from server.lab.sweep import SweepSpec
from sim.scene import Scene

__all__ = [
    "RECORD_FIELDS",
    "Group",
    "RunKey",
    "SweepPlan",
    "SweepUnit",
    "plan_sweep",
    "record_of",
    "run_key",
    "run_sweep",
    "summarize_sweep",
]

RunKey = tuple[str, str | None, int, str, int, str, int]
"""A run's place in a sweep: controller, policy, base seed, scene, start, case, repeat."""
RECORD_FIELDS = tuple(f.name for f in fields(RunRecord))


@dataclass(frozen=True, slots=True)
class Group:
    """The runs of one controller with one policy (its label; ``None``: uses none) and
    one base seed."""

    controller: str
    policy: str | None
    policy_index: int | None
    seed: int

    def label(self) -> str:
        policy = "" if self.policy is None else f", policy {self.policy}"
        return f"{self.controller}{policy}, seed {self.seed}"


@dataclass(frozen=True, slots=True)
class SweepUnit:
    """One run: its group's index and the run."""

    group: int
    spec: RunSpec


@dataclass(frozen=True, slots=True)
class SweepPlan:
    """Every group (with its config) and every unit, in the sweep's order."""

    spec: SweepSpec
    groups: tuple[Group, ...]
    configs: tuple[EvaluationConfig, ...]
    units: tuple[SweepUnit, ...]

    def key(self, unit: SweepUnit) -> RunKey:
        group, spec = self.groups[unit.group], unit.spec
        return (
            group.controller,
            group.policy,
            group.seed,
            spec.scene,
            spec.start,
            spec.case,
            spec.repeat,
        )

    def run_dict(self, unit: SweepUnit, record: RunRecord) -> dict[str, Any]:
        """A run as in ``evaluate``'s JSON, with its ``policy`` and ``base_seed``."""
        group = self.groups[unit.group]
        return {**record.as_dict(), "policy": group.policy, "base_seed": group.seed}


def run_key(run: Mapping[str, Any]) -> RunKey:
    """The key of a run as written in the JSON."""
    return (
        run["controller"],
        run["policy"],
        run["base_seed"],
        run["scene"],
        run["start"],
        run["case"],
        run["repeat"],
    )


def record_of(run: Mapping[str, Any]) -> RunRecord:
    """A run of the JSON back as a ``RunRecord``."""
    return RunRecord(**{name: run[name] for name in RECORD_FIELDS})


def plan_sweep(spec: SweepSpec, scenes: Sequence[Scene], policy_labels: Sequence[str]) -> SweepPlan:
    """The groups — by seed, then controller, then policy — and their runs, each group's
    runs in ``evaluation.plan_runs`` order. ``policy_labels``: how each of ``spec.policies``
    is named in the runs. ``ValueError`` for a bad grid (scenes with the same name)."""
    if len(policy_labels) != len(spec.policies):
        raise ValueError("give one label per policy")
    cases = tuple((name, WEIGHTING_CASES[name]) for name in spec.cases)
    groups: list[Group] = []
    configs: list[EvaluationConfig] = []
    units: list[SweepUnit] = []
    for seed in spec.seeds:
        for controller in spec.controllers:
            config = EvaluationConfig(
                controller=controller,  # type: ignore[arg-type]
                cases=cases,
                repeats=spec.repeats,
                max_steps=spec.max_steps,
                seed=seed,
            )
            choices: list[tuple[str | None, int | None]] = [(None, None)]
            if config.needs_policy:
                choices = [(label, i) for i, label in enumerate(policy_labels)]
            for label, index in choices:
                units += [SweepUnit(len(groups), run) for run in plan_runs(scenes, config)]
                groups.append(Group(controller, label, index, seed))
                configs.append(config)
    return SweepPlan(spec, tuple(groups), tuple(configs), tuple(units))


# -- the workers ---------------------------------------------------------------------------------
def worker_state(context: tuple[Mapping[str, Scene], Sequence[EvaluationConfig], Any]) -> Any:
    """A worker's scenes, configs and policies (read back from bytes once per worker)."""
    scenes, configs, policies = context
    return scenes, configs, [Policy.from_bytes(b, source="the policy") for b in policies]


def work_unit(state: Any, unit: tuple[int, int | None, RunSpec]) -> RunRecord:
    """One unit in a worker: (config index, policy index, run)."""
    scenes, configs, policies = state
    config_index, policy_index, spec = unit
    policy = None if policy_index is None else policies[policy_index]
    return run_one(scenes[spec.scene], spec, configs[config_index], policy)


def run_sweep(
    plan: SweepPlan,
    scenes: Sequence[Scene],
    policies: Sequence[Policy],
    executor: Executor,
    *,
    skip: Collection[RunKey] = (),
    on_outcome: Callable[[SweepUnit, Outcome[Any, RunRecord]], None] | None = None,
) -> list[tuple[SweepUnit, Outcome[Any, RunRecord]]]:
    """Run the plan's units whose key is not in ``skip`` on ``executor``; ``on_outcome``
    hears of each as it finishes. A learned group's policy must be in ``policies``
    (``spec.policies``' order)."""
    todo = [u for u in plan.units if plan.key(u) not in skip]
    for group in plan.groups:
        if group.policy_index is not None:
            policies[group.policy_index].brain(group.controller)  # PolicyError now
    by_name = {scene.name: scene for scene in scenes}
    context = (by_name, plan.configs, [p.to_bytes() for p in policies])
    work = [(u.group, plan.groups[u.group].policy_index, u.spec) for u in todo]

    def heard(outcome: Outcome[Any, Any]) -> None:
        if on_outcome is not None:
            on_outcome(todo[outcome.index], outcome)

    outcomes = executor.run(work_unit, work, context=context, setup=worker_state, on_outcome=heard)
    return list(zip(todo, outcomes, strict=True))


def summarize_sweep(
    plan: SweepPlan, runs: Sequence[Mapping[str, Any]], failed: Sequence[Mapping[str, Any]]
) -> dict[str, Any]:
    """Every group's summary, the attribution of each (policy, seed) where several
    controllers ran, and mean steps over the seeds of each controller and policy."""
    by_key: dict[tuple[str, str | None, int], list[RunRecord]] = {}
    for run in runs:
        by_key.setdefault((run["controller"], run["policy"], run["base_seed"]), []).append(
            record_of(run)
        )
    groups = []
    for group in plan.groups:
        records = by_key.get((group.controller, group.policy, group.seed), [])
        planned = sum(1 for u in plan.units if plan.groups[u.group] == group)
        entry: dict[str, Any] = {
            "controller": group.controller,
            "policy": group.policy,
            "base_seed": group.seed,
            "runs": len(records),
            "planned": planned,
        }
        entry["summary"] = summarize(records).as_dict() if records else None
        groups.append(entry)
    attributions = []
    if len(plan.spec.controllers) > 1:
        labels: list[str | None] = list(dict.fromkeys(g.policy for g in plan.groups if g.policy))
        for seed in plan.spec.seeds:
            for label in labels or [None]:
                chosen = {
                    g.controller: by_key.get((g.controller, g.policy, seed), [])
                    for g in plan.groups
                    if g.seed == seed and g.policy in (None, label)
                }
                entry = {"policy": label, "base_seed": seed}
                try:
                    table = attribute(chosen)
                except ValueError as exc:  # failed units: not the same plan any more
                    entry["note"] = str(exc)
                else:
                    entry["attribution"] = table.as_dict()
                    entry["markdown"] = table.markdown()
                attributions.append(entry)
    seeds: dict[str, Any] = {}
    for controller in plan.spec.controllers:
        for label in dict.fromkeys(g.policy for g in plan.groups if g.controller == controller):
            means: list[float | None] = []
            for seed in plan.spec.seeds:
                records = by_key.get((controller, label, seed), [])
                means.append(sum(r.steps for r in records) / len(records) if records else None)
            spread = over_seeds(means)
            name = controller if label is None else f"{controller}, policy {label}"
            seeds[name] = {"mean_steps": means, "mean": spread.mean, "sd": spread.sd}
    return {
        "groups": groups,
        "attribution": attributions,
        "over_seeds": seeds,
        "failed": list(failed),
    }
