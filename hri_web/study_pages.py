"""The experimenter's study pages: ``/study`` (load a study file), ``/study/NAME`` (register
participants, progress across them, the trial running now) and ``/study/NAME/p/WHO`` (a
participant's sequence and trials: start the next, end or abort it, repeat an interrupted
one, hand over the questionnaire link). ``hri_web.questionnaire_pages`` has the
participant's questionnaire.

Plain HTML from FastAPI for the experimenter's token only (the landing page's cookie, or
``?token=`` once); every action is a form posted to this origin, answered by a redirect to
the page it came from, or by the page of the refusal, which names every problem (a study
file's lines, the trial that runs) and says nothing was changed. The actions are
``/api/studies``'s and go through the same store and runner
(``server.api.routes.studies.desk_of``). The one script, ``study.js``, keeps the running
trial's line live and fills the study text from a chosen file; it writes with
``textContent`` and ``value`` only.
"""

from __future__ import annotations

import asyncio
from importlib import resources
from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import RedirectResponse, Response

from hri_web import questionnaire_pages
from hri_web.access import console_url
from hri_web.study_html import (
    button,
    e,
    form_fields,
    link_cell,
    page,
    participant_url,
    problem_box,
    progress_table,
    running_box,
    study_summary,
    study_url,
    trial_table,
)
from server.api.gate import login_redirect, page_visitor
from server.api.routes.studies import StudyDesk, desk_of
from server.control import Client, Role
from server.errors import ConsoleError
from server.study.errors import AnswerError, StudyFileError
from server.study.records import TrialRecord

__all__ = ["router"]

router = APIRouter(include_in_schema=False)
router.include_router(questionnaire_pages.router)

_NOT_THERE = ("unknown_study", "unknown_participant", "unknown_trial")


class _PageInsteadError(Exception):
    """A page that is the answer instead (no token, not the experimenter's, no database)."""

    def __init__(self, response: Response) -> None:
        self.response = response


def _desk(request: Request, *, get: bool) -> StudyDesk:
    """The study desk, for the experimenter only; else ``_PageInsteadError`` with the page
    to show."""
    visitor = page_visitor(request)
    if get and visitor.token and visitor.from_query:
        raise _PageInsteadError(login_redirect(request, visitor.token))
    if visitor.role is not Role.EXPERIMENTER:
        whose = f"the {visitor.role.value}'s" if visitor.role else "not one of this console's"
        raise _PageInsteadError(
            page(
                "Study",
                "<p class='problem' id='role'>The study pages are the experimenter's; the "
                f"token presented is {e(whose)}. Open this page with the experimenter's link "
                "(<code>?token=…</code>, printed by <code>hri-console serve</code>).</p>",
                403 if visitor.role else 401,
            )
        )
    try:
        return desk_of(request)
    except ConsoleError as error:
        raise _PageInsteadError(page("Study", problem_box(str(error)), 409)) from None


def _refusal(error: ConsoleError, back: str) -> Response:
    """The page of a refused action: what, every problem, and the way back."""
    problems: list[str] = []
    message = str(error)
    status = 404 if error.code in _NOT_THERE else 409
    if isinstance(error, StudyFileError):
        problems = [p.describe(error.source) for p in error.problems]
        count = len(problems)
        message = f"{error.source}: {count} problem{'s' if count != 1 else ''} in the study file"
        status = 400
    elif isinstance(error, AnswerError):
        problems, message, status = [str(p) for p in error.problems], "answers refused", 400
    return page(
        "Refused",
        f"{problem_box(message, problems)}<p>Nothing was changed. "
        f"<a id='back' href='{e(back)}'>Back</a></p>",
        status,
    )


def _client() -> Client:
    return Client(name="study page", role=Role.EXPERIMENTER, keepalive=False)


def _back(url: str) -> Response:
    return RedirectResponse(url, status_code=303)


async def _off(work: Any, *args: Any, **kwargs: Any) -> Any:
    """``work`` (the store's SQLite) off the event loop."""
    return await asyncio.to_thread(work, *args, **kwargs)


def _running(request: Request, running: TrialRecord | None) -> str:
    runtime = getattr(request.app.state, "runtime", None)
    port = getattr(runtime, "viser_port", None)
    host, tls = request.url.hostname or "127.0.0.1", request.app.state.settings.tls
    watch = console_url(host, port, tls=tls) if port else None
    observer = console_url(host, port, request.app.state.tokens.observer, tls=tls) if port else None
    return running_box(running, watch=watch, observer=observer)


# -- the studies ---------------------------------------------------------------------------------
@router.get("/study")
async def studies_page(request: Request) -> Response:
    """The loaded studies, and the forms that load one."""
    try:
        desk = _desk(request, get=True)
        records = await _off(desk.store.studies)
    except _PageInsteadError as refused:
        return refused.response
    except ConsoleError as error:
        return _refusal(error, "/")
    listed = "".join(
        f"<li><a id='study-{e(r.name)}' href='{e(study_url(r.name))}'>{e(r.name)}</a>: "
        f"{e(r.study.spec.description or r.source)}</li>"
        for r in records
    )
    body = (
        (f"<ul id='studies'>{listed}</ul>" if listed else "<p id='none'>No study loaded yet.</p>")
        + "<h2>Load a study</h2><p>A study file (TOML; <code>hri-console study check</code> "
        "checks one) from a path on this machine, or pasted or chosen below. A study is "
        "frozen once loaded; loading the same file again opens it.</p>"
        "<form method='post' action='/study/load'><label>Path <input name='path' id='path' "
        "size='60' placeholder='server/data/studies/paper.toml'></label> "
        "<button type='submit' id='load-path'>Load</button></form>"
        "<form method='post' action='/study/load'><p><label>Or a file: <input type='file' "
        "id='study-file' accept='.toml'></label></p><input type='hidden' name='filename' "
        "id='filename' value='study.toml'><textarea name='text' id='study-text' rows='12' "
        "cols='90' placeholder='format = 1 …'></textarea><br>"
        "<button type='submit' id='load-text'>Load this text</button></form>"
        "<p><a href='/'>Back to the landing page</a></p>"
    )
    return page("Studies", body, script=True)


@router.post("/study/load")
async def load_study_form(request: Request) -> Response:
    """Load a study from a path or its text; to its page, or the faults by line."""
    try:
        desk = _desk(request, get=False)
        fields = await form_fields(request)
        path, text = fields.get("path", "").strip(), fields.get("text", "")
        if path:
            record, _ = await _off(desk.store.load_file, path)
        elif text.strip():
            name = fields.get("filename", "").strip()[:200] or "study.toml"
            record, _ = await _off(desk.store.load_upload, text.encode("utf-8"), filename=name)
        else:
            return page("Refused", problem_box("give a study file's path or its text"), 400)
    except _PageInsteadError as refused:
        return refused.response
    except ValueError as error:
        return page("Refused", problem_box(str(error)), 400)
    except ConsoleError as error:
        return _refusal(error, "/study")
    return _back(study_url(record.name))


# -- one study -----------------------------------------------------------------------------------
@router.get("/study/{name}")
async def study_page(request: Request, name: str) -> Response:
    """A study: register a participant, progress across participants, the running trial."""
    try:
        desk = _desk(request, get=True)
        record = await _off(desk.store.study, name)
        people = await _off(desk.store.participants, name)
        trials = await _off(desk.store.trials, name)
        running = await _off(desk.store.running_trial)
    except _PageInsteadError as refused:
        return refused.response
    except ConsoleError as error:
        return _refusal(error, "/study")
    url = study_url(name)
    body = (
        f"{study_summary(record)}<h2>Now</h2>{_running(request, running)}"
        f"<h2>Register a participant</h2><form method='post' action='{e(url)}/participants'>"
        "<label>Pseudonym <input name='pseudonym' id='pseudonym' size='10' "
        "placeholder='P01'></label> <button type='submit' id='register'>Register</button> "
        "<span class='hint'>1–4 capital letters and 1–6 digits; empty: the next P-number. "
        "Never a name.</span></form><h2>Progress</h2>"
        f"{progress_table(name, [(p.pseudonym, p.status) for p in people], trials)}"
        f"<p><a href='/api/studies/{e(name)}/manifest' id='manifest'>The manifest (JSON)</a>"
        " · <a href='/study'>All studies</a></p>"
    )
    return page(f"Study {record.name}", body, script=running is not None)


@router.post("/study/{name}/participants")
async def register(request: Request, name: str) -> Response:
    """Register a participant; to their page."""
    try:
        desk = _desk(request, get=False)
        fields = await form_fields(request)
        who = await _off(desk.store.enrol, name, fields.get("pseudonym", "").strip() or None)
    except _PageInsteadError as refused:
        return refused.response
    except ValueError as error:
        return page("Refused", problem_box(str(error)), 400)
    except ConsoleError as error:
        return _refusal(error, study_url(name))
    return _back(participant_url(name, who.pseudonym))


# -- one participant -----------------------------------------------------------------------------
@router.get("/study/{name}/p/{who}")
async def participant_page(request: Request, name: str, who: str) -> Response:
    """A participant: their sequence, every attempt at their trials, the next one."""
    try:
        desk = _desk(request, get=True)
        person = await _off(desk.store.participant, name, who)
        trials = await _off(desk.store.trials, name, who)
        running = await _off(desk.store.running_trial)
        links = {link.trial_id: link for link in await _off(desk.store.links, name)}
        record = await _off(desk.store.study, name)
    except _PageInsteadError as refused:
        return refused.response
    except ConsoleError as error:
        return _refusal(error, study_url(name))
    links = {k: v for k, v in links.items() if v.participant == who}
    url = participant_url(name, who)
    replaces = f", replacing {e(person.replaces)}" if person.replaces else ""
    head = (
        f"<p id='who'>{e(who)}: slot {person.slot + 1}, sequence <b id='sequence'>"
        f"{e(person.sequence_label)}</b>{replaces}, {e(person.status)}.</p>"
    )
    latest = {t.label: t for t in trials}
    upcoming = next((t for t in latest.values() if t.status == "planned"), None)
    if person.status == "withdrawn":
        nxt = "<p id='next'>Withdrawn: no trial is run.</p>"
    elif running is not None:
        nxt = _running(request, running)
    elif upcoming is not None:
        what = "the practice" if upcoming.practice else f"trial {upcoming.label}"
        again = f", attempt {upcoming.attempt}" if upcoming.attempt > 1 else ""
        nxt = (
            f"<p id='next'>Next: {e(what)}{e(again)}, {e(upcoming.condition)} in scene "
            f"{e(upcoming.scene)}, {upcoming.time_limit_s:g} s. Starting it switches the "
            "console to this scene and mode (a new recorded session).</p>"
            + button(f"{url}/next", f"Start {what}", id_="start-next")
        )
    else:
        nxt = "<p id='next'>Every trial of the sequence has been run.</p>"
    closing = ""
    final = record.study.spec.questionnaires.per_participant
    measured = [t for t in latest.values() if not t.practice]
    if final and None in links:
        closing = f"<p>Closing questionnaire: {link_cell(links[None], str(request.base_url))}</p>"
    elif final and measured and all(t.status == "ended" for t in measured):
        closing = button(
            f"{url}/questionnaire", "Closing questionnaire link", id_="questionnaire-final"
        )
    withdraw = ""
    if person.status == "active":
        withdraw = (
            "<h2>Withdraw</h2><p>Their data stay; their slot (sequence and victims) goes to "
            "the next participant registered.</p>"
            + button(f"{url}/withdraw", "Withdraw", id_="withdraw")
        )
    body = (
        f"{head}<h2>Now</h2>{nxt}<h2>Trials</h2>"
        f"{trial_table(trials, links, str(request.base_url))}{closing}{withdraw}"
        f"<p><a href='{e(study_url(name))}' id='to-study'>Back to study {e(name)}</a></p>"
    )
    return page(f"Participant {who}", body, script=running is not None)


@router.post("/study/{name}/p/{who}/next")
async def start_next(request: Request, name: str, who: str) -> Response:
    """Start the participant's next trial; back to their page."""
    back = participant_url(name, who)
    try:
        desk = _desk(request, get=False)
        await desk.runner.start_next(_client(), name, who)
    except _PageInsteadError as refused:
        return refused.response
    except ConsoleError as error:
        return _refusal(error, back)
    return _back(back)


@router.post("/study/{name}/p/{who}/withdraw")
async def withdraw(request: Request, name: str, who: str) -> Response:
    """Withdraw the participant; back to the study."""
    try:
        desk = _desk(request, get=False)
        await _off(desk.store.withdraw, name, who)
    except _PageInsteadError as refused:
        return refused.response
    except ConsoleError as error:
        return _refusal(error, participant_url(name, who))
    return _back(study_url(name))


@router.post("/study/{name}/p/{who}/questionnaire")
async def hand_over(request: Request, name: str, who: str) -> Response:
    """Make the link of a questionnaire (after a trial, or the closing one); back to the
    participant's page, which shows it."""
    back = participant_url(name, who)
    try:
        desk = _desk(request, get=False)
        fields = await form_fields(request)
        given = fields.get("trial_id", "").strip()
        trial_id = int(given) if given.isdigit() else None
        await _off(desk.store.questionnaire_link, name, who, trial_id)
    except _PageInsteadError as refused:
        return refused.response
    except ValueError as error:
        return page("Refused", problem_box(str(error)), 400)
    except ConsoleError as error:
        return _refusal(error, back)
    return _back(back)


@router.post("/study/{name}/trials/{trial_id}/{action}")
async def trial_action(request: Request, name: str, trial_id: int, action: str) -> Response:
    """Start the robot in, end, abort or repeat a trial; back to its participant's page."""
    try:
        desk = _desk(request, get=False)
        fields = await form_fields(request)
        note = fields.get("note") or None
        trial = await _off(desk.store.trial, name, trial_id)
        back = participant_url(name, trial.participant)
        if action == "start":
            await desk.runner.press_start(_client(), name, trial_id)
        elif action == "end":
            await desk.runner.end(_client(), name, trial_id, note=note)
        elif action == "abort":
            await desk.runner.abort(_client(), name, trial_id, note=note)
        elif action == "repeat":
            await _off(desk.store.repeat_trial, name, trial_id)
        else:
            return page("Refused", problem_box(f"no trial action {action!r}"), 404)
    except _PageInsteadError as refused:
        return refused.response
    except ValueError as error:
        return page("Refused", problem_box(str(error)), 400)
    except ConsoleError as error:
        return _refusal(error, study_url(name))
    return _back(back)


@router.get("/study/static/{name}")
async def study_static(name: str) -> Response:
    """The study pages' style sheet and script."""
    kinds = {"study.css": "text/css", "study.js": "application/javascript"}
    if name not in kinds:
        return Response("no such file", status_code=404, media_type="text/plain")
    text = (resources.files("hri_web") / "static" / name).read_text(encoding="utf-8")
    return Response(text, media_type=kinds[name], headers={"Cache-Control": "no-cache"})
