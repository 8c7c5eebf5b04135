"""The HTML of the study pages (``hri_web.study_pages``, ``hri_web.questionnaire_pages``):
the page shell, a form's body, the tables of trials and progress.

Every value that reaches a page goes through ``html.escape`` here (``e``), the pages carry
their own Content-Security-Policy (their own style sheet and script only, no inline code,
forms posted to this origin only) and are never cached: they show a study as it is now.
"""

from __future__ import annotations

import datetime
import html
import urllib.parse
from collections.abc import Iterable, Sequence

from fastapi import Request
from fastapi.responses import HTMLResponse

from server.api.headers import page_policy
from server.study.records import QuestionnaireLink, StudyRecord, TrialRecord

__all__ = [
    "FORM_LIMIT",
    "button",
    "e",
    "form_fields",
    "page",
    "participant_url",
    "problem_box",
    "progress_table",
    "q",
    "running_box",
    "study_summary",
    "study_url",
    "trial_cells",
    "trial_table",
    "when",
]

POLICY = page_policy(framed_by=())
"""Own style sheet and script, nothing inline, framed by nobody, forms to this origin."""

FORM_LIMIT = 2_000_000
"""Bytes of a posted form (a study file pasted in is a few kB)."""


def q(part: str) -> str:
    """``part`` as one segment of a URL path."""
    return urllib.parse.quote(part, safe="")


def study_url(name: str) -> str:
    """The page of study ``name``."""
    return f"/study/{q(name)}"


def participant_url(name: str, who: str) -> str:
    """The page of participant ``who`` of study ``name``."""
    return f"/study/{q(name)}/p/{q(who)}"


def e(value: object) -> str:
    """``value`` as text safe in HTML (element content and quoted attributes)."""
    return html.escape(str(value), quote=True)


def page(title: str, body: str, status: int = 200, *, script: bool = False) -> HTMLResponse:
    """A study page: ``title``, the ``body`` (already escaped HTML), the study style sheet
    and (``script``) the page script that keeps a running trial's line live."""
    scripts = "<script src='/study/static/study.js' defer></script>" if script else ""
    return HTMLResponse(
        "<!doctype html><html><head><meta charset='utf-8'>"
        f"<title>{e(title)}</title><link rel='stylesheet' href='/study/static/study.css'>"
        f"{scripts}</head><body><h1>{e(title)}</h1>{body}</body></html>",
        status_code=status,
        headers={"Content-Security-Policy": POLICY, "Cache-Control": "no-store"},
    )


def problem_box(message: str, problems: Iterable[str] = ()) -> str:
    """A refusal, and each of its problems on a line of its own."""
    items = "".join(f"<li class='problem-line'>{e(p)}</li>" for p in problems)
    listed = f"<ul id='problems'>{items}</ul>" if items else ""
    return f"<div class='problem' id='problem'><p>{e(message)}</p>{listed}</div>"


def button(action: str, label: str, *, id_: str, fields: dict[str, str] | None = None) -> str:
    """A form of one button posting ``fields`` to ``action``."""
    hidden = "".join(
        f"<input type='hidden' name='{e(k)}' value='{e(v)}'>" for k, v in (fields or {}).items()
    )
    return (
        f"<form method='post' action='{e(action)}' class='inline'>{hidden}"
        f"<button type='submit' id='{e(id_)}'>{e(label)}</button></form>"
    )


async def form_fields(request: Request) -> dict[str, str]:
    """The fields of a posted ``application/x-www-form-urlencoded`` form (the last of a
    repeated name); read here, as the console installs no multipart parser."""
    body = b""
    async for chunk in request.stream():
        body += chunk
        if len(body) > FORM_LIMIT:
            raise ValueError(f"the form is over {FORM_LIMIT // 1_000_000} MB")
    pairs = urllib.parse.parse_qsl(
        body.decode("utf-8", errors="replace"), keep_blank_values=True, max_num_fields=1000
    )
    return dict(pairs)


def when(wall: float | None) -> str:
    """A wall-clock time as ``YYYY-MM-DD HH:MM:SS UTC`` (``—`` for none)."""
    if wall is None:
        return "—"
    moment = datetime.datetime.fromtimestamp(wall, tz=datetime.UTC)
    return moment.strftime("%Y-%m-%d %H:%M:%S UTC")


def trial_cells(trial: TrialRecord) -> str:
    """A trial's cells in the participant's table: what, where, how it went."""
    what = "practice" if trial.practice else f"trial {trial.label}"
    session = "—" if trial.session_id is None else f"session {trial.session_id}"
    return (
        f"<td>{trial.id}</td><td>{e(what)}</td><td>{trial.attempt}</td>"
        f"<td>{e(trial.condition)} ({e(trial.mode)})</td><td>{e(trial.scene)} "
        f"(start {trial.start})</td><td>{trial.time_limit_s:g} s</td>"
        f"<td class='status {e(trial.status)}' id='status-{trial.id}'>{e(trial.status)}</td>"
        f"<td>{e(session)}</td><td>{e(when(trial.started_at))}</td>"
        f"<td>{e(when(trial.ended_at))}</td><td>{e(trial.note or '')}</td>"
    )


def progress_table(
    study: str, people: Sequence[tuple[str, str]], trials: Sequence[TrialRecord]
) -> str:
    """Participants × trials: the latest attempt's status of each (``people``: pseudonym
    and status, in enrolment order)."""
    labels: list[str] = []
    for trial in trials:
        if trial.label not in labels:
            labels.append(trial.label)
    head = "".join(f"<th>{'practice' if x == 'practice' else 'trial ' + e(x)}</th>" for x in labels)
    rows = []
    for who, status in people:
        latest = {t.label: t for t in trials if t.participant == who}
        cells = []
        for label in labels:
            attempt = latest.get(label)
            if attempt is None:
                cells.append("<td>—</td>")
                continue
            again = f" (attempt {attempt.attempt})" if attempt.attempt > 1 else ""
            cells.append(
                f"<td class='status {e(attempt.status)}' id='progress-{e(who)}-{e(label)}'>"
                f"{e(attempt.status)}{e(again)}</td>"
            )
        link = participant_url(study, who)
        gone = " (withdrawn)" if status == "withdrawn" else ""
        rows.append(
            f"<tr><td><a href='{e(link)}' id='participant-{e(who)}'>{e(who)}</a>{e(gone)}</td>"
            f"{''.join(cells)}</tr>"
        )
    if not rows:
        return "<p id='progress-none'>Nobody is registered yet.</p>"
    return f"<table id='progress'><tr><th>participant</th>{head}</tr>{''.join(rows)}</table>"


def study_summary(record: StudyRecord) -> str:
    """A study's conditions, sequences, questionnaires and warnings."""
    study = record.study
    conditions = "".join(
        f"<li>{e(c.name)}: {e(c.mode.value)}, {c.time_limit_s:g} s, weights w_l "
        f"{c.weights.w_l:g} w_p {c.weights.w_p:g} w_q {c.weights.w_q:g}</li>"
        for c in study.conditions
    )
    sequences = "".join(f"<li>{e(s.label())}</li>" for s in study.design.sequences)
    warnings = "".join(f"<li class='warning'>{e(w)}</li>" for w in study.warnings)
    asked = study.spec.questionnaires
    return (
        f"<p>{e(study.spec.description)} — from {e(record.source)}, SHA-256 "
        f"<code>{e(record.sha256[:16])}…</code>, seed {record.seed}, "
        f"{study.participants} participants planned.</p><ul id='conditions'>{conditions}</ul>"
        f"<p>Sequences:</p><ol id='sequences'>{sequences}</ol><p>Questionnaires: after each "
        f"trial {e(', '.join(asked.per_trial) or 'none')}; at the end "
        f"{e(', '.join(asked.per_participant) or 'none')}.</p>"
        + (f"<ul id='warnings'>{warnings}</ul>" if warnings else "")
    )


def running_box(running: TrialRecord | None, *, watch: str | None, observer: str | None) -> str:
    """The trial running now, with End, Abort and where to watch it (``watch``: the 3-D
    console's address; ``observer``: the same with the observer's token, for another
    browser: opening it here would log this one in as the observer)."""
    if running is None:
        return "<p id='running-none'>No trial is running.</p>"
    links = ""
    if watch is not None:
        links = (
            f"<a class='big' id='watch-live' href='{e(watch)}' target='_blank' "
            "rel='noopener'>Watch live in the 3-D console</a>"
        )
    if observer is not None:
        links += (
            " <span class='hint'>For a second screen in another browser, the observer's "
            f"console: <code id='observer-link'>{e(observer)}</code></span>"
        )
    api = f"/api/studies/{q(running.study)}/trials/{running.id}"
    base = f"/study/{q(running.study)}/trials/{running.id}"
    return (
        f"<div class='running' id='running' data-trial-url='{e(api)}' "
        f"data-started='{running.started_at or 0}' data-limit='{running.time_limit_s}'>"
        f"<p><b id='running-title'>{e(running.title())}</b> of study {e(running.study)} is "
        f"running in scene {e(running.scene)} (session {running.session_id}, since "
        f"{e(when(running.started_at))}, limit {running.time_limit_s:g} s): "
        f"<span id='live-status'>running</span></p><p>{links}</p>"
        f"<form method='post' action='{e(base)}/start' class='inline' id='start-form'>"
        "<button type='submit' id='start-robot' class='big'>Start the robot</button> "
        "<span class='hint'>The robot waits for Start (here, or the operator's Start in the "
        "console); the trial's clock and time limit run from it.</span></form> "
        f"<form method='post' action='{e(base)}/end' class='inline'><input name='note' "
        "id='end-note' size='40' placeholder='note (optional)' maxlength='2000'> "
        "<button type='submit' id='end-trial'>End trial</button></form> "
        f"<form method='post' action='{e(base)}/abort' class='inline'><input name='note' "
        "id='abort-note' size='40' placeholder='why it is aborted' maxlength='2000'> "
        "<button type='submit' id='abort-trial' class='danger'>Abort trial</button></form>"
        "</div>"
    )


def trial_table(
    trials: list[TrialRecord], links: dict[int | None, QuestionnaireLink], base_url: str
) -> str:
    """A participant's trials, every attempt, each with what may be done with it now:
    repeat the latest attempt of an interrupted or aborted trial, hand over the
    questionnaire of an ended one (``links``: those handed over, by trial id;
    ``base_url``: this console's address, for the links to hand over)."""
    latest = {t.label: t.id for t in trials}
    rows = []
    for trial in trials:
        actions = ""
        study, who = trial.study, trial.participant
        if trial.status in ("interrupted", "aborted") and latest[trial.label] == trial.id:
            actions = button(
                f"/study/{q(study)}/trials/{trial.id}/repeat",
                "Repeat trial",
                id_=f"repeat-{trial.id}",
            )
        link = links.get(trial.id)
        if link is not None:
            actions += link_cell(link, base_url)
        elif trial.status == "ended" and not trial.practice:
            actions += button(
                f"{participant_url(study, who)}/questionnaire",
                "Questionnaire link",
                id_=f"questionnaire-{trial.id}",
                fields={"trial_id": str(trial.id)},
            )
        rows.append(f"<tr id='trial-{trial.id}'>{trial_cells(trial)}<td>{actions}</td></tr>")
    return (
        "<table id='trials'><tr><th>id</th><th>trial</th><th>attempt</th><th>condition</th>"
        "<th>scene</th><th>limit</th><th>status</th><th>recorded</th><th>started</th>"
        f"<th>ended</th><th>note</th><th></th></tr>{''.join(rows)}</table>"
    )


def link_cell(link: QuestionnaireLink, base_url: str) -> str:
    """A questionnaire link to hand over, and whether it has been answered."""
    where = f"{base_url.rstrip('/')}/questionnaire/{q(link.token)}"
    state = f"answered {when(link.answered_at)}" if link.answered_at else "not answered yet"
    ident = link.trial_id if link.trial_id is not None else "final"
    return (
        f"<a id='link-{ident}' class='questionnaire' href='{e(where)}' target='_blank' "
        f"rel='noopener'>{e(', '.join(link.instruments))}</a> <code>{e(where)}</code> "
        f"<span id='link-state-{ident}'>({e(state)})</span>"
    )
