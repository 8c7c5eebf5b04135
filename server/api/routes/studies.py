"""``/api/studies``: the operator studies of the console's database, for scripts — the same
actions as the experimenter's page (``hri_web.study_pages``): load a study file, register
and withdraw participants, start the next trial, end, abort or repeat one, hand out a
questionnaire link, store answers, read the manifest, the trials and the answers.

The experimenter's token only. A study file or answers that are refused answer 400 with
every problem listed (``problems``: the line and field of a study file's faults, the
instrument and item of an answer's); an unknown study, participant or trial 404; a request
the study's state refuses (a trial runs, none is left, the e-stop) or a console that records
into no database 409. Nothing is changed by a refused request.
"""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable
from dataclasses import dataclass
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Request
from fastapi import Path as PathParam
from fastapi.responses import JSONResponse

from server.api.deps import ExperimenterRole
from server.api.routes.study_models import (
    ERRORS,
    AnswersIn,
    EnrolIn,
    LinkIn,
    LinkOut,
    NoteIn,
    ParticipantOut,
    StudyIn,
    StudyOut,
    TrialOut,
    link_out,
    participant_out,
    refusal,
    study_out,
)
from server.errors import ConsoleError
from server.study.records import StudyDatabaseError, TrialNotFoundError, TrialRecord
from server.study.runner import StudyRunner
from server.study.store import StudyStore

__all__ = ["StudyDesk", "desk_of", "router"]

router = APIRouter(tags=["studies"])


@dataclass(frozen=True, slots=True)
class StudyDesk:
    """The studies of one console: its store and its runner (made at the first request)."""

    store: StudyStore
    runner: StudyRunner


def desk_of(request: Request) -> StudyDesk:
    """The study desk of the app; ``StudyDatabaseError`` when it records into no database."""
    app: Any = request.app
    desk: StudyDesk | None = getattr(app.state, "study_desk", None)
    if desk is None:
        recorder = getattr(app.state, "recorder", None)
        if recorder is None:
            raise StudyDatabaseError(
                "this console records into no database: studies are kept beside the "
                "sessions their trials record (hri-console serve --database PATH)"
            )
        store = StudyStore(recorder.path)
        desk = app.state.study_desk = StudyDesk(
            store, StudyRunner(store, app.state.runtime, recorder)
        )
    return desk


def _desk(request: Request, _caller: ExperimenterRole) -> StudyDesk:
    return desk_of(request)


DeskDep = Annotated[StudyDesk, Depends(_desk)]
StudyName = Annotated[str, PathParam(max_length=80, description="The study's name.")]
Pseudonym = Annotated[str, PathParam(max_length=20, description="A participant's pseudonym.")]
TrialId = Annotated[int, PathParam(ge=1, le=2**63 - 1, description="A trial's id.")]


async def _call(work: Any, *args: Any, **kwargs: Any) -> Any:
    """``work`` off the event loop (the store's SQLite), its refusals as replies."""
    try:
        return await asyncio.to_thread(work, *args, **kwargs)
    except ConsoleError as error:
        reply = refusal(error)
        if reply is None:
            raise
        return reply


# -- routes ----------------------------------------------------------------------------------
@router.get("/studies", responses=ERRORS)
async def get_studies(desk: DeskDep) -> dict[str, list[StudyOut]]:
    """The loaded studies, in the order they were loaded."""
    records = await asyncio.to_thread(desk.store.studies)
    return {"studies": [study_out(r) for r in records]}


@router.post("/studies", response_model=StudyOut, responses=ERRORS)
async def poststudy_out(body: StudyIn, desk: DeskDep) -> StudyOut | JSONResponse:
    """Load a study file (a path on the server, or its text); loading the same file again
    is the study already there (``created`` false)."""
    if (body.path is None) == (body.text is None):
        return JSONResponse(
            {"code": "bad_study_request", "detail": "give either path or text", "problems": []},
            400,
        )
    if body.path is not None:
        found = await _call(desk.store.load_file, body.path)
    else:
        assert body.text is not None
        data = body.text.encode("utf-8")
        found = await _call(desk.store.load_upload, data, filename=body.filename)
    if isinstance(found, JSONResponse):
        return found
    record, created = found
    return study_out(record, created)


@router.get("/studies/{name}", response_model=StudyOut, responses=ERRORS)
async def getstudy_out(name: StudyName, desk: DeskDep) -> StudyOut | JSONResponse:
    """A study: its conditions, sequences, practice, questionnaires and warnings."""
    found = await _call(desk.store.study, name)
    return found if isinstance(found, JSONResponse) else study_out(found)


@router.get("/studies/{name}/manifest", responses=ERRORS)
async def get_manifest(name: StudyName, desk: DeskDep) -> Any:
    """The study's manifest (``server.study.assignment``): seed, the study file's SHA-256,
    the software version and every enrolment and withdrawal in order."""
    found = await _call(desk.store.manifest, name)
    return found if isinstance(found, JSONResponse) else found.to_json()


@router.get("/studies/{name}/participants", responses=ERRORS)
async def get_participants(name: StudyName, desk: DeskDep) -> Any:
    """The study's participants in enrolment order, each with their trials."""

    def read() -> list[ParticipantOut]:
        trials = desk.store.trials(name)
        return [
            participant_out(p, [t for t in trials if t.participant == p.pseudonym])
            for p in desk.store.participants(name)
        ]

    found = await _call(read)
    return found if isinstance(found, JSONResponse) else {"participants": found}


@router.post("/studies/{name}/participants", response_model=ParticipantOut, responses=ERRORS)
async def postparticipant_out(
    name: StudyName, body: EnrolIn, desk: DeskDep
) -> ParticipantOut | JSONResponse:
    """Register a participant: the next open slot, its sequence, its trials planned."""
    found = await _call(desk.store.enrol, name, body.pseudonym)
    if isinstance(found, JSONResponse):
        return found
    return participant_out(found, await asyncio.to_thread(desk.store.trials, name, found.pseudonym))


@router.get("/studies/{name}/participants/{who}", response_model=ParticipantOut, responses=ERRORS)
async def getparticipant_out(
    name: StudyName, who: Pseudonym, desk: DeskDep
) -> ParticipantOut | JSONResponse:
    """A participant, their sequence and every attempt at their trials."""
    found = await _call(lambda: (desk.store.participant(name, who), desk.store.trials(name, who)))
    return found if isinstance(found, JSONResponse) else participant_out(*found)


@router.post(
    "/studies/{name}/participants/{who}/withdraw",
    response_model=ParticipantOut,
    responses=ERRORS,
)
async def post_withdraw(
    name: StudyName, who: Pseudonym, desk: DeskDep
) -> ParticipantOut | JSONResponse:
    """Withdraw a participant: their data stay; their slot goes to the next registered."""
    found = await _call(desk.store.withdraw, name, who)
    return found if isinstance(found, JSONResponse) else participant_out(found)


@router.post("/studies/{name}/participants/{who}/next", response_model=TrialOut, responses=ERRORS)
async def post_next_trial(
    name: StudyName, who: Pseudonym, desk: DeskDep, caller: ExperimenterRole
) -> TrialOut | JSONResponse:
    """Start the participant's next trial: the console switches to its scene (victims
    moved), mode and weights; a new recorded session."""
    return await _runner_call(desk.runner.start_next(caller, name, who))


@router.get("/studies/{name}/trials", responses=ERRORS)
async def get_trials(name: StudyName, desk: DeskDep) -> Any:
    """Every attempt at every trial of the study, in enrolment and plan order."""
    found = await _call(desk.store.trials, name)
    if isinstance(found, JSONResponse):
        return found
    return {"trials": [t.as_dict() for t in found]}


@router.get("/studies/{name}/trials/{trial_id}", response_model=TrialOut, responses=ERRORS)
async def get_trial(name: StudyName, trial_id: TrialId, desk: DeskDep) -> TrialOut | JSONResponse:
    """One attempt at a trial."""
    found = await _call(desk.store.trial, name, trial_id)
    return found if isinstance(found, JSONResponse) else TrialOut(trial=found.as_dict())


async def _finish(
    desk: StudyDesk, caller: Any, name: str, trial_id: int, note: str | None, abort: bool
) -> TrialOut | JSONResponse:
    act = desk.runner.abort if abort else desk.runner.end
    return await _runner_call(act(caller, name, trial_id, note=note))


async def _runner_call(work: Awaitable[TrialRecord]) -> TrialOut | JSONResponse:
    """The runner's answer as the trial, or its refusal as an error reply."""
    try:
        trial = await work
    except ConsoleError as error:
        reply = refusal(error)
        if reply is None:
            raise
        return reply
    return TrialOut(trial=trial.as_dict())


@router.post("/studies/{name}/trials/{trial_id}/start", response_model=TrialOut, responses=ERRORS)
async def post_start(
    name: StudyName, trial_id: TrialId, desk: DeskDep, caller: ExperimenterRole
) -> TrialOut | JSONResponse:
    """Press Start on the console for the running trial: the robot may move, the trial's
    clock and time limit run. 409 when it is not the trial running or has started."""
    return await _runner_call(desk.runner.press_start(caller, name, trial_id))


@router.post("/studies/{name}/trials/{trial_id}/end", response_model=TrialOut, responses=ERRORS)
async def post_end(
    name: StudyName, trial_id: TrialId, body: NoteIn, desk: DeskDep, caller: ExperimenterRole
) -> TrialOut | JSONResponse:
    """End the running trial (kept as ended); the robot stops, its session ends."""
    return await _finish(desk, caller, name, trial_id, body.note, abort=False)


@router.post("/studies/{name}/trials/{trial_id}/abort", response_model=TrialOut, responses=ERRORS)
async def post_abort(
    name: StudyName, trial_id: TrialId, body: NoteIn, desk: DeskDep, caller: ExperimenterRole
) -> TrialOut | JSONResponse:
    """Abort the running trial (kept, marked aborted); the robot stops, its session ends."""
    return await _finish(desk, caller, name, trial_id, body.note, abort=True)


@router.post("/studies/{name}/trials/{trial_id}/repeat", response_model=TrialOut, responses=ERRORS)
async def post_repeat(name: StudyName, trial_id: TrialId, desk: DeskDep) -> TrialOut | JSONResponse:
    """Plan the next attempt at an interrupted or aborted trial: the participant's next."""
    found = await _call(desk.store.repeat_trial, name, trial_id)
    return found if isinstance(found, JSONResponse) else TrialOut(trial=found.as_dict())


@router.post(
    "/studies/{name}/participants/{who}/questionnaire", response_model=LinkOut, responses=ERRORS
)
async def post_questionnaire(
    name: StudyName, who: Pseudonym, body: LinkIn, desk: DeskDep
) -> LinkOut | JSONResponse:
    """The link of a participant's questionnaire after a trial (or the closing one)."""
    found = await _call(desk.store.questionnaire_link, name, who, body.trial_id)
    return found if isinstance(found, JSONResponse) else link_out(found)


@router.post("/studies/{name}/questionnaires/{token}", responses=ERRORS)
async def post_answers(
    name: StudyName,
    token: Annotated[str, PathParam(max_length=100)],
    body: AnswersIn,
    desk: DeskDep,
) -> Any:
    """Store the answers to a questionnaire link, item by item (scripts; a participant
    answers on the link's page)."""

    def store() -> Any:
        _, record = desk.store.link(token)
        if record.name != name:
            raise TrialNotFoundError(f"the link is study {record.name!r}'s, not {name!r}'s")
        return desk.store.answer(token, body.answers)

    found = await _call(store)
    if isinstance(found, JSONResponse):
        return found
    return {"stored": len(found)}


@router.get("/studies/{name}/answers", responses=ERRORS)
async def get_answers(name: StudyName, desk: DeskDep) -> Any:
    """Every stored answer, item by item, with its instrument and version."""
    found = await _call(desk.store.answers, name)
    if isinstance(found, JSONResponse):
        return found
    return {
        "answers": [
            {
                "participant": a.participant,
                "trial_id": a.trial_id,
                "instrument": a.instrument,
                "version": a.version,
                "item": a.item,
                "value": a.value,
                "answered_at": a.answered_at,
            }
            for a in found
        ]
    }
