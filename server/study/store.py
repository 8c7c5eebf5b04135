"""The studies run on this console, kept in its session database beside the sessions their
trials recorded (schema version 2, ``server.recording.schema``).

``StudyStore(path)`` is the one way in: load a study file, enrol and withdraw participants,
plan, start, end, abort and repeat trials, hand out questionnaire links and store answers.
Each operation is one SQLite transaction (``BEGIN IMMEDIATE``), and every check comes
before any write, so a refused request — a second trial while one runs, an unknown
participant, a duplicate pseudonym, an answer out of range — changes nothing: the error
says what was wrong and what to do, and the database is byte for byte as it was.

Assignment follows ``server.study.assignment``'s rules: the manifest is rebuilt from the
participants' rows (their enrolment and withdrawal steps) and its ``enrol``/``withdraw``
decide; a participant's trials are ``server.study.plan.plan_slot``'s, written as ``planned``
rows when they enrol. What a trial's recorded session says of its end is brought into the
trial at the start of every transaction (``store_trials.reconcile``): a session a crash
left running is ``interrupted`` at the console's next start, and so is its trial.

The store opens a connection of its own for each operation (the recorder's thread has its
own): SQLite in WAL mode lets both work on the file, one writer at a time.
"""

from __future__ import annotations

import contextlib
import sqlite3
import time
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path

import sim
from server.recording.database import explain
from server.recording.schema import SCHEMA_VERSION, version_of
from server.study import store_answers, store_studies, store_trials
from server.study.assignment import Manifest
from server.study.errors import (
    AssignmentError,
    Problem,
    StudyError,
    StudyFileError,
)
from server.study.records import (
    ParticipantRecord,
    QuestionnaireLink,
    StoredAnswer,
    StudyDatabaseError,
    StudyRecord,
    TrialRecord,
    TrialStatus,
)
from server.study.store_studies import StudyCache
from server.study.study import Study
from server.study.studyfile import decode_study, load_study, parse_study

__all__ = ["StudyStore"]

BUSY_TIMEOUT_S = 5.0


class StudyStore:
    """The studies of the session database at ``path`` (module docstring); ``wall`` is the
    clock of every stored time (Unix seconds)."""

    def __init__(self, path: Path, *, wall: Callable[[], float] = time.time) -> None:
        self.path = Path(path)
        self._wall = wall
        self._cache = StudyCache()

    # -- the database ---------------------------------------------------------------------
    def _connect(self) -> sqlite3.Connection:
        if not self.path.is_file():
            raise StudyDatabaseError(
                f"{self.path}: no such database; studies are kept in the database the "
                "console records into (hri-console serve --database)"
            )
        connection = sqlite3.connect(
            self.path, timeout=BUSY_TIMEOUT_S, isolation_level=None, check_same_thread=False
        )
        connection.execute("PRAGMA foreign_keys = ON")
        version = version_of(connection)
        if version != SCHEMA_VERSION:
            connection.close()
            raise StudyDatabaseError(
                f"{self.path}: schema version {version}, not this console's "
                f"{SCHEMA_VERSION}; `hri-console serve --database {self.path}` migrates an "
                "older one (a newer one needs a newer console)"
            )
        return connection

    @contextlib.contextmanager
    def transaction(self, doing: str) -> Iterator[sqlite3.Connection]:
        """One write transaction: the trials brought up to date with their sessions first,
        then the caller's checks and writes; any exception rolls all of it back."""
        try:
            connection = self._connect()
        except sqlite3.Error as error:
            raise StudyDatabaseError(str(explain(self.path, error, doing))) from None
        try:
            connection.execute("BEGIN IMMEDIATE")
            store_trials.reconcile(connection)
            yield connection
            connection.execute("COMMIT")
        except sqlite3.Error as error:
            if connection.in_transaction:
                connection.execute("ROLLBACK")
            raise StudyDatabaseError(str(explain(self.path, error, doing))) from None
        except BaseException:
            if connection.in_transaction:
                connection.execute("ROLLBACK")
            raise
        finally:
            connection.close()

    def now(self) -> float:
        """The store's wall clock now."""
        return self._wall()

    # -- studies --------------------------------------------------------------------------
    def load_file(self, path: str | Path) -> tuple[StudyRecord, bool]:
        """Load the study file at ``path`` (a ``.toml`` on the server); ``(record,
        created)``: the same file loaded again is the study already there (``created``
        false). ``StudyFileError`` lists every fault of the file with its line."""
        path = Path(path)
        if path.suffix.lower() != ".toml":
            raise StudyFileError(
                str(path), [Problem("", "is not a study file: give the path of a .toml file")]
            )
        study = load_study(path)
        text = path.read_bytes().decode("utf-8")
        return self._create(study, text, source=str(path), base_dir=path.parent.resolve())

    def load_upload(self, data: bytes, *, filename: str) -> tuple[StudyRecord, bool]:
        """Load an uploaded study file (``filename`` names it in errors); its scene paths,
        if any, are relative to the console's working directory."""
        source = f"upload: {filename or 'study.toml'}"
        text = decode_study(data, source)
        base_dir = Path.cwd().resolve()
        study = parse_study(text, source=source, base_dir=base_dir)
        return self._create(study, text, source=source, base_dir=base_dir)

    def _create(
        self, study: Study, text: str, *, source: str, base_dir: Path
    ) -> tuple[StudyRecord, bool]:
        with self.transaction(f"loading study {study.name}") as connection:
            created = store_studies.insert(
                connection, study, text, source=source, base_dir=base_dir, now=self._wall()
            )
            if created:
                self._cache.remember(study)
            return self._record(connection, study.name), created

    def studies(self) -> list[StudyRecord]:
        """Every loaded study, in the order they were loaded."""
        with self.transaction("listing the studies") as connection:
            return [self._record(connection, n) for n in store_studies.names(connection)]

    def study(self, name: str) -> StudyRecord:
        """The study called ``name``; ``StudyNotFoundError`` lists the loaded ones."""
        with self.transaction(f"reading study {name}") as connection:
            return self._record(connection, name)

    def _record(self, connection: sqlite3.Connection, name: str) -> StudyRecord:
        return store_studies.record(connection, self._cache, name, self.path)

    def manifest(self, name: str) -> Manifest:
        """The study's manifest (``server.study.assignment``), rebuilt from its rows."""
        with self.transaction(f"reading the manifest of {name}") as connection:
            return store_studies.manifest(connection, self._record(connection, name))

    # -- participants ---------------------------------------------------------------------
    def enrol(self, study: str, pseudonym: str | None = None) -> ParticipantRecord:
        """Enrol ``pseudonym`` (``None``: the next ``P``-number) in ``study``: the next open
        slot (a withdrawn participant's first), its sequence, and its trials planned.
        ``AssignmentError`` for a pseudonym that is not one, ``DuplicateParticipantError``
        for one used before in this study."""
        if pseudonym is not None and not isinstance(pseudonym, str):
            raise AssignmentError(f"{pseudonym!r} is not a pseudonym: give text such as P07")
        who = None if pseudonym is None else pseudonym.strip()
        with self.transaction(f"enrolling a participant in {study}") as connection:
            record = self._record(connection, study)
            return store_studies.enrol(connection, self._cache, record, who, self._wall())

    def withdraw(self, study: str, pseudonym: str) -> ParticipantRecord:
        """Withdraw ``pseudonym``: their data stay, their slot (and sequence, and victim
        layouts) goes to the next participant enrolled. Refused while their trial runs."""
        with self.transaction(f"withdrawing {pseudonym} from {study}") as connection:
            record = self._record(connection, study)
            return store_studies.withdraw(connection, record, pseudonym, self._wall())

    def participants(self, study: str) -> list[ParticipantRecord]:
        """The study's participants in enrolment order."""
        with self.transaction(f"listing the participants of {study}") as connection:
            return store_trials.participants(connection, self._record(connection, study))

    def participant(self, study: str, pseudonym: str) -> ParticipantRecord:
        """One participant; ``UnknownParticipantError`` lists the enrolled ones."""
        with self.transaction(f"reading participant {pseudonym}") as connection:
            return store_trials.participant(connection, self._record(connection, study), pseudonym)

    # -- trials ---------------------------------------------------------------------------
    def trials(self, study: str, participant: str | None = None) -> list[TrialRecord]:
        """Every attempt at every trial (of ``participant``, or of everyone), in enrolment
        and plan order."""
        with self.transaction(f"listing the trials of {study}") as connection:
            record = self._record(connection, study)
            if participant is not None:
                store_trials.participant(connection, record, participant)
            return store_trials.trials(connection, record, participant)

    def trial(self, study: str, trial_id: int) -> TrialRecord:
        """One trial of ``study``; ``TrialNotFoundError`` when it has none of that id."""
        with self.transaction(f"reading trial {trial_id}") as connection:
            return store_trials.trial(connection, self._record(connection, study), trial_id)

    def running_trial(self) -> TrialRecord | None:
        """The trial running on this console, of any study (at most one)."""
        with self.transaction("looking for a running trial") as connection:
            return store_trials.running(connection)

    def next_trial(self, study: str, participant: str) -> TrialRecord:
        """The trial to start next for ``participant``, if it may start now: they are
        enrolled and active, no trial runs, and a planned one is left (else the error)."""
        with self.transaction(f"finding the next trial of {participant}") as connection:
            record = self._record(connection, study)
            return store_trials.next_to_start(connection, record, participant)

    def trial_scene(self, study: str, trial: TrialRecord) -> sim.Scene:
        """The scene ``trial`` runs in: its victim layout, recomputed from the study and
        the participant's slot, and checked against the one planned at enrolment."""
        record = self.study(study)
        slot = self.participant(study, trial.participant).slot
        scene = self._cache.slot_scenes(record, slot)[trial.label]
        if scene.name != trial.scene:
            raise StudyError(
                f"{trial.title()} was planned in scene {trial.scene}, but the study's scenes "
                f"now give {scene.name}: a scene file of study {study!r} changed since; "
                "restore it to go on",
                code="scene_changed",
            )
        return scene

    def start_trial(
        self, study: str, participant: str, *, trial_id: int, session_id: int
    ) -> TrialRecord:
        """Mark ``trial_id`` (the participant's next) running in recorded session
        ``session_id``; checked again as ``next_trial`` checks."""
        with self.transaction(f"starting trial {trial_id}") as connection:
            record = self._record(connection, study)
            return store_trials.start(
                connection, record, participant, trial_id, session_id, self._wall()
            )

    def end_trial(
        self, study: str, trial_id: int, *, status: TrialStatus = "ended", note: str | None = None
    ) -> TrialRecord:
        """End the running trial ``trial_id`` as ``ended`` or ``aborted`` (kept, marked),
        with the experimenter's ``note``."""
        with self.transaction(f"ending trial {trial_id}") as connection:
            record = self._record(connection, study)
            return store_trials.end(connection, record, trial_id, status, note, self._wall())

    def repeat_trial(self, study: str, trial_id: int) -> TrialRecord:
        """Plan the next attempt at an interrupted or aborted trial (the same condition,
        scene and victims); it is the participant's next trial from now on."""
        with self.transaction(f"repeating trial {trial_id}") as connection:
            record = self._record(connection, study)
            return store_trials.repeat(connection, record, trial_id)

    # -- questionnaires -------------------------------------------------------------------
    def questionnaire_link(
        self, study: str, participant: str, trial_id: int | None = None
    ) -> QuestionnaireLink:
        """The link of the questionnaire after ``trial_id`` (``None``: the closing one),
        made at the first call; refused when the trial has none or is not over."""
        with self.transaction(f"handing out a questionnaire to {participant}") as connection:
            record = self._record(connection, study)
            store_trials.participant(connection, record, participant)
            return store_answers.link_for(connection, record, participant, trial_id, self._wall())

    def link(self, token: str) -> tuple[QuestionnaireLink, StudyRecord]:
        """The questionnaire behind a link and its study; ``TrialNotFoundError`` if none."""
        with self.transaction("opening a questionnaire") as connection:
            link, name = store_answers.link_of(connection, token)
            return link, self._record(connection, name)

    def answer(
        self, token: str, answers: Mapping[str, Mapping[str, object]]
    ) -> tuple[StoredAnswer, ...]:
        """Store the answers to the questionnaire behind ``token`` (instrument → item →
        value), item by item; ``AnswerError`` names every item at fault and stores none."""
        with self.transaction("storing questionnaire answers") as connection:
            link, name = store_answers.link_of(connection, token)
            record = self._record(connection, name)
            return store_answers.store(connection, record, link, answers, self._wall())

    def answers(self, study: str, participant: str | None = None) -> list[StoredAnswer]:
        """The stored answers (of ``participant``, or everyone's) in the order given."""
        with self.transaction(f"reading the answers of {study}") as connection:
            record = self._record(connection, study)
            if participant is not None:
                store_trials.participant(connection, record, participant)
            return store_answers.answers(connection, record, participant)

    def links(self, study: str) -> list[QuestionnaireLink]:
        """Every questionnaire link handed out in ``study``."""
        with self.transaction(f"listing the questionnaires of {study}") as connection:
            return store_answers.links(connection, self._record(connection, study))
