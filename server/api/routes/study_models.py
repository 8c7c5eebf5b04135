"""The bodies and replies of ``/api/studies`` (``server.api.routes.studies``), and how a
study's refusal becomes a reply."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict, Field

from server.api.routes._errors import ErrorOut, responses
from server.errors import ConsoleError
from server.study.errors import AnswerError, StudyFileError, UnknownParticipantError
from server.study.records import (
    ParticipantRecord,
    QuestionnaireLink,
    StudyNotFoundError,
    StudyRecord,
    TrialNotFoundError,
    TrialRecord,
)

__all__ = [
    "ERRORS",
    "AnswersIn",
    "EnrolIn",
    "LinkIn",
    "LinkOut",
    "NoteIn",
    "ParticipantOut",
    "ProblemOut",
    "ProblemsOut",
    "StudyIn",
    "StudyOut",
    "TrialOut",
    "link_out",
    "link_path",
    "participant_out",
    "refusal",
    "study_out",
]


class StudyIn(BaseModel):
    """A study file: a ``path`` on the server (``.toml``), or its ``text`` (an upload, named
    ``filename`` in errors; scene paths in it are relative to the console's folder)."""

    model_config = ConfigDict(extra="forbid")

    path: str | None = Field(None, max_length=4096)
    text: str | None = Field(None, max_length=1_000_000)
    filename: str = Field("study.toml", max_length=200)


class EnrolIn(BaseModel):
    """A pseudonym (1–4 capital letters, 1–6 digits); none: the next ``P``-number."""

    model_config = ConfigDict(extra="forbid")

    pseudonym: str | None = Field(None, max_length=20)


class NoteIn(BaseModel):
    """The experimenter's note on a trial (what happened; never a name)."""

    model_config = ConfigDict(extra="forbid")

    note: str | None = Field(None, max_length=2000)


class LinkIn(BaseModel):
    """Which questionnaire: after trial ``trial_id``, or (``null``) the closing one."""

    model_config = ConfigDict(extra="forbid")

    trial_id: int | None = Field(None, ge=1, le=2**63 - 1)


class AnswersIn(BaseModel):
    """Answers by instrument, then item: ``{"nasa_tlx_raw": {"mental": 55, …}, …}``."""

    model_config = ConfigDict(extra="forbid")

    answers: dict[str, dict[str, int | str]]


class ProblemOut(BaseModel):
    """One problem: a study file's (``line``, ``field``) or an answer's (``instrument``,
    ``item``), and what to do."""

    message: str
    line: int | None = None
    field: str | None = None
    instrument: str | None = None
    item: str | None = None


class ProblemsOut(ErrorOut):
    """A refused study file or questionnaire, with every problem found."""

    problems: list[ProblemOut] = Field(default_factory=list)


class StudyOut(BaseModel):
    """A loaded study."""

    name: str
    source: str
    sha256: str
    seed: int
    software_version: str
    created_at: float
    planned_participants: int
    conditions: list[dict[str, Any]]
    sequences: list[str]
    practice: dict[str, Any] | None
    questionnaires: dict[str, list[str]]
    warnings: list[str]
    created: bool = False


class ParticipantOut(BaseModel):
    """A participant and their trials (every attempt, in plan order)."""

    pseudonym: str
    slot: int
    sequence: int
    sequence_label: str
    status: str
    replaces: str | None
    enrolled_at: float
    withdrawn_at: float | None
    trials: list[dict[str, Any]] = Field(default_factory=list)


class TrialOut(BaseModel):
    """One attempt at a trial (``status``: planned, running, ended, aborted, interrupted)."""

    trial: dict[str, Any]


class LinkOut(BaseModel):
    """A questionnaire link: ``path`` on this console, for the participant (no token of the
    console's needed; it answers this questionnaire once)."""

    token: str
    path: str
    participant: str
    trial_id: int | None
    instruments: list[str]
    answered_at: float | None


ERRORS: dict[int | str, dict[str, Any]] = {
    **responses(401, 403),
    400: {"model": ProblemsOut, "description": "A study file or answers refused: every fault"},
    404: {"model": ErrorOut, "description": "No such study, participant, trial or link"},
    409: {
        "model": ErrorOut,
        "description": "Refused in the study's state (a trial runs, none left, the e-stop), "
        "or the console records into no database",
    },
}


def study_out(record: StudyRecord, created: bool = False) -> StudyOut:
    study = record.study
    practice = study.practice
    return StudyOut(
        name=record.name,
        source=record.source,
        sha256=record.sha256,
        seed=record.seed,
        software_version=record.software_version,
        created_at=record.created_at,
        planned_participants=study.participants,
        conditions=[
            {
                "name": c.name,
                "mode": c.mode.value,
                "time_limit_s": c.time_limit_s,
                "weights": {"w_l": c.weights.w_l, "w_p": c.weights.w_p, "w_q": c.weights.w_q},
            }
            for c in study.conditions
        ],
        sequences=[s.label() for s in study.design.sequences],
        practice=None
        if practice is None
        else {
            "condition": practice.condition.name,
            "scene": practice.scene.name,
            "time_limit_s": practice.time_limit_s,
        },
        questionnaires={
            "per_trial": list(study.spec.questionnaires.per_trial),
            "per_participant": list(study.spec.questionnaires.per_participant),
        },
        warnings=list(study.warnings),
        created=created,
    )


def participant_out(
    record: ParticipantRecord, trials: Sequence[TrialRecord] = ()
) -> ParticipantOut:
    return ParticipantOut(
        pseudonym=record.pseudonym,
        slot=record.slot,
        sequence=record.sequence,
        sequence_label=record.sequence_label,
        status=record.status,
        replaces=record.replaces,
        enrolled_at=record.enrolled_at,
        withdrawn_at=record.withdrawn_at,
        trials=[t.as_dict() for t in trials],
    )


def link_path(token: str) -> str:
    """Where a participant opens the questionnaire of ``token`` (``hri_web.study_pages``)."""
    return f"/questionnaire/{token}"


def link_out(link: QuestionnaireLink) -> LinkOut:
    return LinkOut(
        token=link.token,
        path=link_path(link.token),
        participant=link.participant,
        trial_id=link.trial_id,
        instruments=list(link.instruments),
        answered_at=link.answered_at,
    )


def refusal(error: ConsoleError) -> JSONResponse | None:
    """The reply to a study's refusal that is not a 409: 400 with every problem of a study
    file or an answer, 404 for what is not there; ``None`` for the rest (the app's 409)."""
    body: dict[str, Any] = {"code": error.code, "detail": str(error)}
    if isinstance(error, StudyFileError):
        body["problems"] = [
            {"message": p.message, "line": p.line, "field": p.field or None} for p in error.problems
        ]
        return JSONResponse(body, 400)
    if isinstance(error, AnswerError):
        body["problems"] = [
            {"message": p.message, "instrument": p.instrument or None, "item": p.item or None}
            for p in error.problems
        ]
        return JSONResponse(body, 400)
    if isinstance(error, StudyNotFoundError | UnknownParticipantError | TrialNotFoundError):
        return JSONResponse(body, 404)
    return None
