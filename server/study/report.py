"""The study report (``hri-console study report``): from a ``StudyResults``, an HTML page
with the per-participant table, one chart and one paired analysis per measure, and the tidy
files it was computed from (docs/studies.md, "The report").

Files written into the report's folder:

- ``index.html`` — the report (plain HTML and CSS; every text escaped);
- ``trials.csv``, ``events.csv``, ``codebook.csv`` — the tidy data (``server.study.tidy``);
- ``analysis.json`` — every figure of the analysis, strict JSON;
- ``charts/MEASURE.svg`` and ``.png`` — the paired dot plots.

The analysis is ``tidy.analyse_trials`` (``server.study.stats``: nothing is computed here
but the table's means): the participant is the unit of analysis, a participant's trials in
one condition are averaged first, the differences are second condition − first, and the
chosen tests' p-values are Holm-corrected across the analysed measures. Only trials that
ended are analysed; an aborted or interrupted trial stays in the CSV, and a participant
left without a trial in both conditions is named as excluded.
"""

from __future__ import annotations

import json
import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from server.study.report_charts import paired_dot_plot
from server.study.report_html import TABLE_MEASURES, TITLES, UNITS, render
from server.study.report_html_questionnaires import QUESTIONNAIRE_TITLES
from server.study.report_questionnaires import (
    QUESTIONNAIRE_COLUMNS,
    QuestionnaireReport,
    questionnaire_report,
    write_questionnaires_csv,
)
from server.study.results import ResultsError, StudyResults
from server.study.stats import MeasureAnalysis
from server.study.tidy import (
    TrialRow,
    analyse_trials,
    measure_data,
    write_codebook,
    write_events_csv,
    write_trials_csv,
)

__all__ = [
    "PRIMARY_MEASURES",
    "TABLE_MEASURES",
    "ParticipantRow",
    "Report",
    "build_report",
    "write_report",
]

PRIMARY_MEASURES = ("victims_found", "explored_percent", "collisions", "total_time_s")
"""The paper's four measures (Sec. VII-B): analysed, and the family Holm corrects over."""


@dataclass(frozen=True)
class ParticipantRow:
    """One row of the per-participant table: the participant, their sequence (letters),
    and per condition each table measure's value (the mean of their trials in it; ``None``
    without a trial or a value)."""

    participant: str
    sequence: str
    values: dict[str, dict[str, float | None]]


@dataclass(frozen=True)
class Report:
    """Everything the report shows: the results, the pair of conditions compared, the
    analysed measures and their analyses, the table, and who was excluded and why."""

    results: StudyResults
    conditions: tuple[str, str]
    measures: tuple[str, ...]
    analyses: tuple[MeasureAnalysis, ...]
    table: tuple[ParticipantRow, ...]
    paired: dict[str, tuple[tuple[str, ...], tuple[float, ...], tuple[float, ...]]]
    """Per measure: the participants and their first- and second-condition values."""
    excluded: tuple[str, ...]
    """Why trials or participants are not in the analysis, one line each."""
    trials: tuple[TrialRow, ...]
    questionnaires: QuestionnaireReport
    """The questionnaires' scores, counts and tests (``server.study.report_questionnaires``)."""


def _mean(values: Sequence[float | None]) -> float | None:
    kept = [v for v in values if v is not None]
    return statistics.fmean(kept) if kept else None


def build_report(
    results: StudyResults,
    *,
    measures: Sequence[str] = PRIMARY_MEASURES,
    conditions: tuple[str, str] | None = None,
    resamples: int = 9999,
) -> Report:
    """Analyse ``results`` (module docstring). ``conditions``: the pair compared (the
    study's first two by default); ``resamples``: the rank-biserial bootstrap's."""
    pair = conditions or tuple(results.conditions[:2])
    if len(pair) != 2 or any(c not in results.conditions for c in pair):
        raise ResultsError(
            f"the report compares two of the study's conditions ({', '.join(results.conditions)}),"
            f" not {pair}"
        )
    first, second = pair
    rows = results.trial_rows()
    excluded = [
        f"participant {r.participant}, trial {r.trial} ({r.condition}): {r.status}, "
        "not analysed (kept in trials.csv)"
        for r in rows
        if r.status != "ended"
    ]
    ended = [r for r in rows if r.status == "ended"]
    complete = []
    for person in results.participants:
        have = {r.condition for r in ended if r.participant == person.participant}
        if {first, second} <= have:
            complete.append(person.participant)
        else:
            missing = ", ".join(c for c in pair if c not in have)
            excluded.append(
                f"participant {person.participant}: no ended trial in {missing}; excluded "
                "from the analysis (the participant is the unit of analysis)"
            )
    analysed = [r for r in ended if r.participant in complete and r.condition in pair]
    if len(complete) < 2:
        raise ResultsError(
            f"{len(complete)} participant(s) have an ended trial in both {first} and "
            f"{second}; a paired analysis needs at least 2"
        )
    analyses = analyse_trials(analysed, (first, second), list(measures), resamples=resamples)
    paired = {}
    for measure in measures:
        data = measure_data(analysed, measure, (first, second))
        paired[measure] = (data.participants, data.first, data.second)
    table = tuple(
        ParticipantRow(
            participant=person.participant,
            sequence=results.sequence_code(person),
            values={
                condition: {
                    m: _mean(
                        [
                            t.metrics.measures()[m]
                            for t in person.trials
                            if t.condition == condition and t.status == "ended"
                        ]
                    )
                    for m in TABLE_MEASURES
                }
                for condition in results.conditions
            },
        )
        for person in results.participants
    )
    answered = questionnaire_report(
        results, (first, second), [(r.participant, r.trial) for r in analysed], resamples=resamples
    )
    return Report(
        results=results,
        conditions=(first, second),
        measures=tuple(measures),
        analyses=analyses,
        table=table,
        paired=paired,
        excluded=tuple(excluded),
        trials=tuple(rows),
        questionnaires=answered,
    )


def write_report(
    results: StudyResults,
    out: Path,
    *,
    measures: Sequence[str] = PRIMARY_MEASURES,
    conditions: tuple[str, str] | None = None,
    resamples: int = 9999,
) -> Report:
    """Analyse ``results`` and write the report's files into ``out`` (module docstring)."""
    report = build_report(results, measures=measures, conditions=conditions, resamples=resamples)
    out.mkdir(parents=True, exist_ok=True)
    write_trials_csv(out / "trials.csv", report.trials)
    write_events_csv(out / "events.csv", report.trials)
    write_questionnaires_csv(out / "questionnaires.csv", results)
    write_codebook(out / "codebook.csv", [("questionnaires.csv", QUESTIONNAIRE_COLUMNS)])
    analysis = {
        "study": results.study,
        "simulated": results.simulated,
        "conditions": list(report.conditions),
        "differences": f"{report.conditions[1]} - {report.conditions[0]}",
        "excluded": list(report.excluded),
        "measures": [a.as_dict() for a in report.analyses],
        "questionnaires": report.questionnaires.as_dict(),
    }
    (out / "analysis.json").write_text(
        json.dumps(analysis, indent=2, allow_nan=False) + "\n", encoding="utf-8"
    )
    charts = [(m, TITLES.get(m, m), UNITS[m], report.paired[m]) for m in report.measures]
    charts += [
        (key, QUESTIONNAIRE_TITLES.get(key, key), "score", data)
        for key, data in report.questionnaires.paired.items()
    ]
    for measure, title, unit, (participants, first, second) in charts:
        paired_dot_plot(
            out / "charts" / measure,
            title=title,
            unit=unit,
            conditions=report.conditions,
            participants=participants,
            first=first,
            second=second,
        )
    (out / "index.html").write_text(render(report), encoding="utf-8")
    return report
