"""The study's data as tidy long CSV files with a codebook, and the paired analysis of the
same trials (so that the report's numbers and scipy run on the CSV agree).

``trials.csv``: one row per participant × trial × measure (``MEASURES``); ``events.csv``: one
row per tag, prompt, handover and control change of a trial; ``codebook.csv``: every column
of both and every measure, with its type, unit and meaning. A value a trial does not define
(the time to the first victim when none was found) is an empty cell. Numbers are written
with ``repr``, which reads back to the same float; a text cell that a spreadsheet would run
as a formula (starting ``=``, ``+``, ``-`` or ``@``) is written with a leading ``'``.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from server.study.metrics import MEASURES, TrialMetrics
from server.study.stats import AnalysisError, MeasureAnalysis, PairedData, analyse, paired_data

__all__ = [
    "CODEBOOK",
    "EVENT_COLUMNS",
    "TRIAL_COLUMNS",
    "Column",
    "TrialRow",
    "analyse_trials",
    "cell",
    "event_rows",
    "measure_data",
    "trial_rows",
    "write_codebook",
    "write_events_csv",
    "write_rows",
    "write_trials_csv",
]


@dataclass(frozen=True)
class TrialRow:
    """What the study knows of one trial: whose, where in their sequence, which condition
    and scene, its recorded session, and its metrics."""

    participant: str
    sequence: str
    trial: int
    """Position in the participant's sequence: 1, 2, …"""
    condition: str
    scene: str
    session_id: int | None
    status: str
    """``ended``, ``aborted`` or ``interrupted`` (the study's word for how the trial ended)."""
    metrics: TrialMetrics


@dataclass(frozen=True, slots=True)
class Column:
    """One column of a CSV file in the codebook."""

    name: str
    type: str
    unit: str
    description: str


_ID = (
    Column("participant", "text", "", "pseudonymous participant id"),
    Column("sequence", "text", "", "the participant's order of conditions, e.g. AB"),
    Column("trial", "integer", "", "position of the trial in the sequence, from 1"),
    Column("condition", "text", "", "teleop, semi_auto or autonomous"),
    Column("scene", "text", "", "the scene (with its victims) the trial ran in"),
    Column("session_id", "integer", "", "the recorded session (empty: none)"),
    Column("status", "text", "", "ended, aborted or interrupted"),
)
TRIAL_COLUMNS: tuple[Column, ...] = (
    *_ID,
    Column("measure", "text", "", "a measure's name (see the measure rows below)"),
    Column("value", "number", "see unit", "the measure's value; empty: not defined"),
    Column("unit", "text", "", "the measure's unit"),
)
EVENT_COLUMNS: tuple[Column, ...] = (
    *_ID[:5],
    Column("event", "text", "", "tag, prompt, handover or control_change"),
    Column("time_s", "number", "s", "since the trial's start (prompt: opened)"),
    Column("duration_s", "number", "s", "prompt: to its answer; handover: its length"),
    Column("cell_x", "integer", "cell", "tag: the tagged cell's column"),
    Column("cell_y", "integer", "cell", "tag: the tagged cell's row"),
    Column("kind", "text", "", "prompt: victim/direction/takeover; handover: takeover/mode"),
    Column("outcome", "text", "", "tag: victim/duplicate/false; prompt: answered/withdrawn/open"),
    Column("by", "text", "", "tag: operator or robot; prompt: who answered; control: holder"),
    Column("detail", "text", "", "prompt or handover reason; control change reason"),
)
CODEBOOK: tuple[Column, ...] = (
    Column("kind", "text", "", "column (of trials.csv or events.csv) or measure"),
    Column("file", "text", "", "the file the column belongs to"),
    Column("name", "text", "", "the column's or measure's name"),
    Column("type", "text", "", "text, integer or number"),
    Column("unit", "text", "", "the unit of its values"),
    Column("description", "text", "", "what it holds (docs/study-metrics.md defines each)"),
)


def cell(value: Any) -> str:
    """A CSV cell: ``repr`` of a float (reads back exactly), nothing for ``None``; text
    that a spreadsheet would run as a formula gets a leading ``'``."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return repr(value)
    text = str(value)
    return "'" + text if text[:1] in ("=", "+", "-", "@") and isinstance(value, str) else text


def _ids(row: TrialRow) -> list[Any]:
    return [row.participant, row.sequence, row.trial, row.condition, row.scene]


def trial_rows(trials: Iterable[TrialRow]) -> list[list[str]]:
    """The rows of ``trials.csv``, header first."""
    units = {m.name: m.unit for m in MEASURES}
    rows = [[c.name for c in TRIAL_COLUMNS]]
    for t in trials:
        for measure, value in t.metrics.measures().items():
            cells = [*_ids(t), t.session_id, t.status, measure, value, units[measure]]
            rows.append([cell(v) for v in cells])
    return rows


def event_rows(trials: Iterable[TrialRow]) -> list[list[str]]:
    """The rows of ``events.csv``, header first."""
    rows = [[c.name for c in EVENT_COLUMNS]]
    for t in trials:
        m = t.metrics
        out: list[list[Any]] = []
        for tag in m.tags:
            who = "operator" if tag.by_operator else "robot"
            out.append(["tag", tag.time_s, None, *tag.cell, None, tag.verdict, who, tag.via])
        for p in m.prompts:
            out.append(
                ["prompt", p.opened_s, p.response_time_s, None, None, p.kind, p.outcome, p.by,
                 p.reason]
            )  # fmt: skip
        for h in m.handovers:
            out.append(
                ["handover", h.start_s, h.duration_s, None, None, h.kind, h.ended_by, None,
                 h.reason]
            )  # fmt: skip
        for c in m.control_changes:
            out.append(["control_change", c.time_s, None, None, None, None, None, c.holder,
                        c.reason])  # fmt: skip
        rows.extend([cell(v) for v in [*_ids(t), *r]] for r in out)
    return rows


def write_rows(path: Path, rows: Sequence[Sequence[str]]) -> Path:
    """Write ``rows`` (cells already text: ``cell``) as a CSV file, its folder made."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="", encoding="utf-8") as file:
        csv.writer(file, lineterminator="\n").writerows(rows)
    return path


def write_trials_csv(path: Path, trials: Iterable[TrialRow]) -> Path:
    """Write ``trials.csv`` (one row per participant × trial × measure)."""
    return write_rows(path, trial_rows(trials))


def write_events_csv(path: Path, trials: Iterable[TrialRow]) -> Path:
    """Write ``events.csv`` (one row per tag, prompt, handover and control change)."""
    return write_rows(path, event_rows(trials))


def write_codebook(path: Path, extra: Sequence[tuple[str, Sequence[Column]]] = ()) -> Path:
    """Write ``codebook.csv``: every column of both files (and of the ``extra`` files:
    (file name, its columns)), then every measure."""
    rows = [[c.name for c in CODEBOOK]]
    files = (("trials.csv", TRIAL_COLUMNS), ("events.csv", EVENT_COLUMNS), *extra)
    for file, columns in files:
        rows += [["column", file, c.name, c.type, c.unit, c.description] for c in columns]
    rows += [["measure", "trials.csv", m.name, "number", m.unit, m.definition] for m in MEASURES]
    return write_rows(path, rows)


def measure_data(
    trials: Sequence[TrialRow], measure: str, conditions: tuple[str, str], **options: Any
) -> PairedData:
    """One measure's paired data: each participant's trials in each condition aggregated
    (``stats.paired_data``; ``options``: ``aggregate``, ``incomplete``)."""
    sequences = {t.participant: t.sequence for t in trials}
    values = [(t.participant, t.condition, t.metrics.measures()[measure]) for t in trials]
    return paired_data(
        values, measure=measure, conditions=conditions, sequences=sequences, **options
    )


def analyse_trials(
    trials: Sequence[TrialRow],
    conditions: tuple[str, str],
    measures: Sequence[str],
    **options: Any,
) -> tuple[MeasureAnalysis, ...]:
    """The paired analysis of ``measures`` (Holm across them) from the trials' metrics."""
    known = {m.name for m in MEASURES}
    unknown = [m for m in measures if m not in known]
    if unknown:
        raise AnalysisError(f"no measure {unknown[0]!r}; the measures are {sorted(known)}")
    return analyse([measure_data(trials, m, conditions) for m in measures], **options)
