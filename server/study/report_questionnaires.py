"""The questionnaires in the study report: scores compared between the two conditions, the
yes/no questions counted, the closing choice counted, and a tidy file of every score.

What is analysed, on the trials the measures are analysed on (ended, of participants with
an ended trial in both conditions), the participant the unit of analysis as for the
measures (``server.study.stats``: a participant's trials in a condition are averaged first):

- the headline score of each rated instrument given after a trial (``HEADLINES``: raw TLX,
  weighted TLX, SUS, trust) gets the measures' paired analysis, its p-values Holm-corrected
  across these scores: a family of its own, apart from the paper's four measures;
- the other numbers (TLX subscales and weights, the two trust subscales) are shown as means
  per condition, not tested (testing each would only spend the family's α);
- a yes/no question after a trial (the paper's ``paper_trial``) is counted per condition,
  as the paper reports it, with the exact McNemar test on the participants whose answer
  differed between the conditions (one answer per participant per condition: the first
  trial's when there are several);
- a choice in the closing questionnaire (``paper_final``'s "which mode was better") is
  counted. Free-text answers are never put in the report (they may identify someone): the
  stored answers hold them.

``questionnaires.csv``: one row per participant × trial (empty: the closing questionnaire)
× instrument × score, with the codebook's rows for its columns.
"""

from __future__ import annotations

import statistics
from collections import Counter, defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from scipy import stats as sps

from server.study.results import StudyResults
from server.study.stats import MeasureAnalysis, analyse, paired_data
from server.study.tidy import Column, cell, write_rows

__all__ = [
    "HEADLINES",
    "QUESTIONNAIRE_COLUMNS",
    "Counted",
    "QuestionnaireReport",
    "YesNo",
    "questionnaire_report",
    "questionnaire_rows",
    "write_questionnaires_csv",
]

HEADLINES = {
    "nasa_tlx_raw": ("raw_tlx",),
    "nasa_tlx_weighted": ("weighted_tlx",),
    "sus": ("sus",),
    "trust": ("trust",),
}
"""The scores tested per instrument (``instrument.score``); the rest are described only."""
YES_NO = ("paper_trial",)
"""Instruments whose items are yes/no questions (scored 1 for yes, 0 for no)."""


@dataclass(frozen=True, slots=True)
class YesNo:
    """One yes/no question: how many said yes of how many answered, per condition; the
    participants whose answer differed (``yes_first``: yes in the first condition only) and
    the exact McNemar p (two-sided binomial test on those; ``None`` when none differed)."""

    key: str
    yes: dict[str, int]
    answered: dict[str, int]
    yes_first: int
    yes_second: int
    p_value: float | None


@dataclass(frozen=True, slots=True)
class Counted:
    """A closing choice: how many participants chose each option."""

    key: str
    counts: dict[str, int]


@dataclass(frozen=True)
class QuestionnaireReport:
    """Everything the report shows of the questionnaires (module docstring)."""

    conditions: tuple[str, str]
    analyses: tuple[MeasureAnalysis, ...] = ()
    paired: dict[str, tuple[tuple[str, ...], tuple[float, ...], tuple[float, ...]]] = field(
        default_factory=dict
    )
    described: dict[str, dict[str, tuple[int, float, float | None]]] = field(default_factory=dict)
    """Per score: per condition (n participants, mean, SD) of the participants' values."""
    yes_no: tuple[YesNo, ...] = ()
    closing: tuple[Counted, ...] = ()
    notes: tuple[str, ...] = ()

    @property
    def empty(self) -> bool:
        """No questionnaire answer reached the report."""
        return not (self.described or self.yes_no or self.closing)

    def as_dict(self) -> dict[str, Any]:
        """The figures for ``analysis.json``."""
        return {
            "scores": [a.as_dict() for a in self.analyses],
            "described": {
                k: {c: {"n": n, "mean": m, "sd": s} for c, (n, m, s) in v.items()}
                for k, v in self.described.items()
            },
            "yes_no": [
                {
                    "question": y.key,
                    "yes": y.yes,
                    "answered": y.answered,
                    "yes_first_only": y.yes_first,
                    "yes_second_only": y.yes_second,
                    "mcnemar_exact_p": y.p_value,
                }
                for y in self.yes_no
            ],
            "closing": [{"question": c.key, "counts": c.counts} for c in self.closing],
            "notes": list(self.notes),
        }


def _per_participant(
    results: StudyResults, analysed: set[tuple[str, int]]
) -> dict[str, list[tuple[str, str, float]]]:
    """Per numeric score: (participant, condition, value) of every analysed trial."""
    values: dict[str, list[tuple[str, str, float]]] = defaultdict(list)
    for person in results.participants:
        for trial in person.trials:
            if (person.participant, trial.position) not in analysed:
                continue
            for name, scores in trial.questionnaires.items():
                for score, value in scores.items():
                    if isinstance(value, int | float):
                        values[f"{name}.{score}"].append(
                            (person.participant, trial.condition, float(value))
                        )
    return values


def _describe(
    rows: list[tuple[str, str, float]], conditions: tuple[str, str]
) -> dict[str, tuple[int, float, float | None]]:
    out = {}
    for condition in conditions:
        by_person: dict[str, list[float]] = defaultdict(list)
        for who, c, value in rows:
            if c == condition:
                by_person[who].append(value)
        means = [statistics.fmean(v) for v in by_person.values()]
        if means:
            sd = statistics.stdev(means) if len(means) > 1 else None
            out[condition] = (len(means), statistics.fmean(means), sd)
    return out


def _yes_no(key: str, rows: list[tuple[str, str, float]], pair: tuple[str, str]) -> YesNo:
    first_answer: dict[tuple[str, str], float] = {}
    for who, condition, value in rows:
        first_answer.setdefault((who, condition), value)
    yes = {c: sum(1 for (_, k), v in first_answer.items() if k == c and v == 1.0) for c in pair}
    answered = {c: sum(1 for (_, k) in first_answer if k == c) for c in pair}
    people = {who for who, _ in first_answer}
    both = [w for w in sorted(people) if all((w, c) in first_answer for c in pair)]
    only_first = sum(1 for w in both if first_answer[(w, pair[0])] > first_answer[(w, pair[1])])
    only_second = sum(1 for w in both if first_answer[(w, pair[1])] > first_answer[(w, pair[0])])
    discordant = only_first + only_second
    p = float(sps.binomtest(only_first, discordant, 0.5).pvalue) if discordant else None
    return YesNo(key, yes, answered, only_first, only_second, p)


def questionnaire_report(
    results: StudyResults,
    pair: tuple[str, str],
    analysed: Sequence[tuple[str, int]],
    *,
    resamples: int = 9999,
) -> QuestionnaireReport:
    """The questionnaires of ``results`` compared between ``pair``, on the ``analysed``
    trials (participant, position) (module docstring)."""
    kept = set(analysed)
    people = {who for who, _ in kept}
    values = _per_participant(results, kept)
    codes = {p.participant: results.sequence_code(p) for p in results.participants}
    notes: list[str] = []
    datasets = []
    for name, headline in HEADLINES.items():
        for score in headline:
            key = f"{name}.{score}"
            if key not in values:
                continue
            data = paired_data(
                values[key], measure=key, conditions=pair, sequences=codes, incomplete="drop"
            )
            notes.extend(f"{key}: participant {who} answered in one condition only; left out"
                         for who in data.excluded)  # fmt: skip
            if len(data.participants) < 2:
                notes.append(f"{key}: fewer than 2 participants answered in both conditions")
                continue
            datasets.append(data)
    analyses = analyse(datasets, resamples=resamples) if datasets else ()
    paired = {d.measure: (d.participants, d.first, d.second) for d in datasets}
    yes_no = tuple(
        _yes_no(key, rows, pair) for key, rows in sorted(values.items())
        if key.split(".")[0] in YES_NO
    )  # fmt: skip
    described = {
        key: _describe(rows, pair)
        for key, rows in sorted(values.items())
        if key.split(".")[0] not in YES_NO
    }
    closing: dict[str, Counter[str]] = defaultdict(Counter)
    for person in results.participants:
        if person.participant not in people:
            continue
        for name, scores in person.questionnaires.items():
            for score, value in scores.items():
                if isinstance(value, str):
                    closing[f"{name}.{score}"][value] += 1
    counted = tuple(Counted(k, dict(sorted(c.items()))) for k, c in sorted(closing.items()))
    return QuestionnaireReport(
        conditions=pair,
        analyses=analyses,
        paired=paired,
        described=described,
        yes_no=yes_no,
        closing=counted,
        notes=tuple(notes),
    )


QUESTIONNAIRE_COLUMNS: tuple[Column, ...] = (
    Column("participant", "text", "", "pseudonymous participant id"),
    Column("sequence", "text", "", "the participant's order of conditions, e.g. AB"),
    Column("trial", "integer", "", "position of the trial the answers are about; empty: closing"),
    Column("condition", "text", "", "the trial's condition; empty: the closing questionnaire"),
    Column("status", "text", "", "ended, aborted or interrupted; empty: closing"),
    Column("instrument", "text", "", "nasa_tlx_raw, nasa_tlx_weighted, paper_trial, …"),
    Column("score", "text", "", "the instrument's score (docs/studies.md lists them)"),
    Column("value", "number or text", "", "the score; yes/no questions: 1 yes, 0 no"),
)


def questionnaire_rows(results: StudyResults) -> list[list[Any]]:
    """The rows of ``questionnaires.csv``, header first (raw values; the writer formats)."""
    rows: list[list[Any]] = [[c.name for c in QUESTIONNAIRE_COLUMNS]]
    for person in results.participants:
        code = results.sequence_code(person)
        for trial in person.trials:
            for name, scores in trial.questionnaires.items():
                rows.extend(
                    [person.participant, code, trial.position, trial.condition, trial.status,
                     name, score, value]
                    for score, value in scores.items()
                )  # fmt: skip
        for name, scores in person.questionnaires.items():
            rows.extend(
                [person.participant, code, None, None, None, name, score, value]
                for score, value in scores.items()
            )
    return rows


def write_questionnaires_csv(path: Path, results: StudyResults) -> Path:
    """Write ``questionnaires.csv`` (``questionnaire_rows``, cells as ``tidy`` writes them)."""
    return write_rows(path, [[cell(v) for v in row] for row in questionnaire_rows(results)])
