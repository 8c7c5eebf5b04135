"""A study's results from the study store: the trials run at the experimenter's page.

``hri-console study report STUDY --database PATH`` reads a study that people ran on the
console: its participants, every attempt at their trials, and the questionnaires they
answered, all from the session database the console recorded into (the study tables of
schema version 2, ``server.study.store``). Each trial's metrics are recomputed from its
recorded session's raw event log, its ground truth the victim layout the study planned for
it (``StudyStore.trial_scene``), exactly as for a simulation (``simulate_record``).

Which attempt counts: per trial, the latest attempt that ended; when none ended, the latest
that was aborted or interrupted (kept with its status: the report names it and leaves it
out of the analysis). A trial still planned or running has no measures and is left out,
and so is the practice trial (recorded, never analysed). A withdrawn participant is left
out (their sequence went to their replacement) and named in the notes.

Questionnaires: the stored answers, item by item, are scored by their instrument
(``server.study.questionnaires``) — the answers after a trial belong to that trial's
attempt, the closing questionnaire to the participant. An answer stored under an instrument
version this software does not score is refused with the version named.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path

from server.recording import RecordingError, SessionNotFoundError, SessionStore, open_for_reading
from server.study.errors import AnswerError
from server.study.metrics import EventLogError, GroundTruth, session_metrics
from server.study.plan import plan_slot
from server.study.questionnaires import Answer, Scores, instrument
from server.study.records import StoredAnswer, TrialRecord
from server.study.results import ParticipantResult, ResultsError, StudyResults, TrialResult
from server.study.store import StudyStore

__all__ = ["chosen_attempts", "results_from_store", "scores_of"]


def chosen_attempts(trials: Sequence[TrialRecord]) -> tuple[list[TrialRecord], list[str]]:
    """Of one participant's attempts, the one that counts per trial (module docstring), in
    sequence order, and a note for each trial left out."""
    by_label: dict[str, list[TrialRecord]] = defaultdict(list)
    for trial in trials:
        if not trial.practice:
            by_label[trial.label].append(trial)
    chosen, notes = [], []
    for label in sorted(by_label, key=int):
        attempts = sorted(by_label[label], key=lambda t: t.attempt)
        ended = [t for t in attempts if t.status == "ended"]
        over = [t for t in attempts if t.status in ("aborted", "interrupted")]
        if ended:
            chosen.append(ended[-1])
        elif over:
            chosen.append(over[-1])
        else:
            last = attempts[-1]
            notes.append(f"{last.title()}: {last.status}, no measures yet; left out")
    return chosen, notes


def scores_of(
    answers: Sequence[StoredAnswer], conditions: Sequence[str]
) -> dict[int | None, dict[str, Scores]]:
    """The scores of ``answers`` (one participant's), by trial id (``None``: the closing
    questionnaire) and instrument. ``ResultsError`` for a version this software does not
    score, or answers that its instrument refuses."""
    grouped: dict[tuple[int | None, str], dict[str, Answer]] = defaultdict(dict)
    versions: dict[tuple[int | None, str], str] = {}
    for answer in answers:
        key = (answer.trial_id, answer.instrument)
        grouped[key][answer.item] = answer.value
        versions[key] = answer.version
    out: dict[int | None, dict[str, Scores]] = defaultdict(dict)
    for (trial_id, name), items in grouped.items():
        where = f"participant {answers[0].participant}, " + (
            f"trial id {trial_id}" if trial_id is not None else "closing questionnaire"
        )
        tool = instrument(name, conditions=conditions)
        if versions[(trial_id, name)] != tool.version:
            raise ResultsError(
                f"{where}: {name} was answered in version {versions[(trial_id, name)]}, and "
                f"this software scores version {tool.version}: report it with the version "
                "that collected it"
            )
        try:
            out[trial_id][name] = tool.score(items)
        except AnswerError as error:  # the stored answers were changed by hand
            raise ResultsError(f"{where}: {name}: {error}") from None
    return out


def results_from_store(database: Path, name: str) -> StudyResults:
    """The results of study ``name`` as run on the console that recorded into
    ``database`` (module docstring)."""
    store = StudyStore(database)
    record = store.study(name)
    study = record.study
    conditions = tuple(c.name for c in study.conditions)
    notes: list[str] = []
    people: list[ParticipantResult] = []
    with open_for_reading(database) as connection:
        sessions = SessionStore(database, connection)
        for person in store.participants(name):
            if person.status != "active":
                notes.append(f"participant {person.pseudonym}: withdrawn; left out")
                continue
            chosen, left_out = chosen_attempts(store.trials(name, person.pseudonym))
            notes.extend(left_out)
            scores = scores_of(store.answers(name, person.pseudonym), conditions)
            planned = {t.label: t.scene.name for t in plan_slot(study, person.slot).trials}
            trials = tuple(
                _trial(store, sessions, name, trial, planned[trial.label], scores.get(trial.id, {}))
                for trial in chosen
            )
            sequence = tuple(t.condition for t in trials)
            people.append(
                ParticipantResult(person.pseudonym, sequence, trials, scores.get(None, {}))
            )
    return StudyResults(
        study=study.name,
        conditions=conditions,
        study_sha256=record.sha256,
        seed=record.seed,
        software_version=record.software_version,
        simulated=False,
        participants=tuple(people),
        notes=tuple(notes),
    )


def _trial(
    store: StudyStore,
    sessions: SessionStore,
    name: str,
    trial: TrialRecord,
    scene_name: str,
    scores: Mapping[str, Scores],
) -> TrialResult:
    assert trial.position is not None
    where = f"{trial.title()} (trial id {trial.id})"
    if trial.session_id is None:
        raise ResultsError(
            f"{where}: its recorded session is gone (deleted with `hri-console sessions "
            "delete`?); its measures cannot be recomputed: repeat the trial or restore the "
            "database from a backup"
        )
    scene = store.trial_scene(name, trial)
    try:
        metrics = session_metrics(sessions, trial.session_id, GroundTruth.from_scene(scene))
    except (EventLogError, RecordingError, SessionNotFoundError) as error:
        raise ResultsError(f"{where}: session {trial.session_id}: {error}") from None
    status = trial.status
    assert status in ("ended", "aborted", "interrupted")
    return TrialResult(
        position=trial.position,
        condition=trial.condition,
        scene=scene_name,
        layout=trial.scene,
        session_id=trial.session_id,
        status=status,
        metrics=metrics,
        questionnaires=dict(scores),
    )
