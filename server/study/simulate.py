"""A whole study with simulated participants (``hri-console study simulate``).

``simulate_study`` enrols ``participants`` pseudonyms (``P01`` …) in a fresh manifest, so
each gets the sequence of their slot exactly as live participants would
(``server.study.assignment``), and runs every measured trial of each participant's plan
(``server.study.plan``: condition, scene, start, time limit, relocated victims) through
the real runtime, recorded into ``database`` (``simulate_trial.run_trial``). Each trial's
operator is a fresh ``SimulatedOperator`` with the same ``OperatorModel``.

Seeds: the robot's slips and sensor noise and the controller's draws come from
``derive(seed, "robot", slot, label)``, the operator's from ``derive(seed, "operator", slot,
label)`` (``server.study.seeding``), so a participant's trials differ from each other and
from everyone else's, and the same ``seed`` gives the same study.

The practice trial is not run: a simulated operator does not learn from it, and it is
never analysed. Each trial runs with its condition's mode, weights and prompt policy
(``ask``, the band of ``p``, ``stuck_after``, ``autonomous_tag_p``: the runtime's
``prompt_policy``), as a live trial does.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from server.study.assignment import Manifest, software_version
from server.study.operators import OperatorModel, SimulatedOperator
from server.study.plan import PlannedTrial, plan_slot, victim_layouts
from server.study.results import TrialStatus
from server.study.seeding import derive
from server.study.simulate_record import RecordedParticipant, RecordedTrial, SimulationRecord
from server.study.simulate_trial import SimulationSettings, TrialRun, run_trial
from server.study.study import Condition, Study
from sim.scene_io import save_scene

__all__ = ["Progress", "SimulationPlan", "simulate_study"]


Progress = Callable[[str, PlannedTrial, TrialRun | None], None]
"""Told ``(participant, trial, None)`` as a trial starts and ``(…, run)`` as it ends."""


@dataclass(frozen=True)
class SimulationPlan:
    """What to simulate: how many participants, the seed, the operator model, how trials
    run, and where the database and the run's files go."""

    participants: int
    seed: int
    database: Path
    out: Path
    model: OperatorModel = field(default_factory=OperatorModel)
    settings: SimulationSettings = field(default_factory=SimulationSettings)


def _seed(seed: int, what: str, slot: int, label: str) -> int:
    return derive(seed, what, slot, label) & 0x7FFF_FFFF


async def simulate_study(
    study: Study, plan: SimulationPlan, *, progress: Progress | None = None
) -> SimulationRecord:
    """Run the study with simulated participants (module docstring); the record of the run,
    saved as ``plan.out / "run.json"``."""
    manifest = Manifest.create(
        study=study.name,
        study_sha256=study.sha256,
        seed=study.seed,
        design=study.design,
        planned=plan.participants,
    )
    scenes = plan.out / "scenes"
    scenes.mkdir(parents=True, exist_ok=True)
    people = []
    for _ in range(plan.participants):
        manifest, enrolment = manifest.enrol(study.design)
        slot = enrolment.slot
        participant_plan = plan_slot(study, slot)
        layouts = victim_layouts(study, participant_plan)
        trials = []
        for trial in participant_plan.trials:
            if trial.is_practice:
                continue
            assert trial.position is not None
            layout = layouts.get(trial.label)
            scene = layout.scene if layout is not None else trial.scene.scene
            scene_file = save_scene(scene, scenes / f"{scene.name}.txt")
            if progress is not None:
                progress(enrolment.participant, trial, None)
            operator = SimulatedOperator(
                plan.model, seed=_seed(plan.seed, "operator", slot, trial.label)
            )
            run = await run_trial(
                database=plan.database,
                scene=scene,
                scene_file=scene_file,
                start=trial.scene.start,
                condition=trial.condition,
                time_limit_s=trial.time_limit_s,
                operator=operator,
                participant=enrolment.participant,
                seed=_seed(plan.seed, "robot", slot, trial.label),
                sim=plan.settings,
            )
            if progress is not None:
                progress(enrolment.participant, trial, run)
            trials.append(_recorded(trial, trial.condition, scene.name, run))
        people.append(
            RecordedParticipant(
                enrolment.participant,
                slot,
                tuple(participant_plan.sequence.conditions),
                tuple(trials),
            )
        )
    manifest.save(plan.out / "manifest.json")
    record = SimulationRecord(
        study=study.name,
        study_sha256=study.sha256,
        study_seed=study.seed,
        seed=plan.seed,
        software_version=software_version(),
        database=_relative(plan.database, plan.out),
        operator_model=plan.model.as_dict(),
        settings={
            "move_s": plan.settings.move_s,
            "stall_s": plan.settings.stall_s,
            "brain": plan.settings.brain,
            "record_images_hz": plan.settings.record_images_hz,
        },
        participants=tuple(people),
        notes=(),
    )
    record.save(plan.out / "run.json")
    return record


def _recorded(
    trial: PlannedTrial, condition: Condition, layout: str, run: TrialRun
) -> RecordedTrial:
    assert trial.position is not None
    status: TrialStatus = "aborted" if run.end_reason.startswith("stalled") else "ended"
    return RecordedTrial(
        label=trial.label,
        position=trial.position,
        condition=condition.name,
        scene=trial.scene.name,
        layout=layout,
        start=trial.scene.start,
        session_id=run.session_id,
        status=status,
        end_reason=run.end_reason,
    )


def _relative(path: Path, folder: Path) -> str:
    """``path`` relative to ``folder`` when it lies inside it (the run's folder can move)."""
    try:
        return str(path.resolve().relative_to(folder.resolve()))
    except ValueError:
        return str(path.resolve())
