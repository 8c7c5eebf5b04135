"""The report's questionnaire section as HTML (``server.study.report_questionnaires`` computes
it): the tested scores as the measures are shown, the described numbers, the yes/no counts
with their McNemar p, the closing choices. Every text escaped; every figure in a cell that
carries it in full (``data-measure``, ``data-stat``, ``data-value``)."""

from __future__ import annotations

from server.study.report_html import (
    _cell,
    e,
    measure_section,
    number,
    p_text,
    summary_table,
)
from server.study.report_questionnaires import QuestionnaireReport

__all__ = ["QUESTIONNAIRE_TITLES", "questionnaires_section"]

QUESTIONNAIRE_TITLES = {
    "nasa_tlx_raw.raw_tlx": "NASA-TLX, raw",
    "nasa_tlx_weighted.weighted_tlx": "NASA-TLX, weighted",
    "sus.sus": "System Usability Scale",
    "trust.trust": "Trust (Jian et al.)",
    "paper_trial.stressed": "Felt stressed",
    "paper_trial.sensor_views_hard": "Hard to monitor the sensor views",
    "paper_trial.disoriented": "Felt disoriented",
    "paper_final.better": "Which mode was better",
}


def _title(key: str) -> str:
    return QUESTIONNAIRE_TITLES.get(key, key)


def questionnaires_section(q: QuestionnaireReport, *, simulated: bool) -> str:
    """The ``<h2>Questionnaires</h2>`` section (a sentence saying why when there is none)."""
    first, second = q.conditions
    if q.empty:
        why = (
            "Simulated participants answer no questionnaires: their answers would be made up."
            if simulated
            else "No questionnaire answers were stored for the analysed trials."
        )
        return f"<h2>Questionnaires</h2>\n<p id='no-questionnaires'>{e(why)}</p>"
    parts = ["<h2>Questionnaires</h2>"]
    if q.analyses:
        parts.append(
            "<p>Each instrument's headline score compared as the measures are (the "
            "participant the unit; Shapiro–Wilk, then the paired t-test or the exact Wilcoxon "
            f"test), Holm-corrected across these {len(q.analyses)} scores: a family of its "
            "own, apart from the measures above.</p>"
        )
        parts.append(summary_table(q.analyses, q.conditions, QUESTIONNAIRE_TITLES))
        parts.extend(
            measure_section(a, q.paired[a.measure], _title(a.measure), "score") for a in q.analyses
        )
    if q.described:
        rows = "".join(
            f'<tr><td class="text">{e(_title(key))} <span class="note">({e(key)})</span></td>'
            + "".join(
                _cell(key, f"mean.{c}", by.get(c, (0, None, None))[1],
                      number(by.get(c, (0, None, None))[1], 3))
                + f"<td>{by.get(c, (0, None, None))[0]}</td>"
                for c in (first, second)
            )
            + "</tr>"
            for key, by in q.described.items()
        )  # fmt: skip
        parts.append(
            "<h3>Every score, described</h3><p>The mean of the participants' values per "
            "condition (n: participants); only the headline scores above are tested.</p>"
            f"<table><tr><th class='text'>score</th><th>mean {e(first)}</th><th>n</th>"
            f"<th>mean {e(second)}</th><th>n</th></tr>{rows}</table>"
        )
    if q.yes_no:
        rows = "".join(
            f'<tr><td class="text">{e(_title(y.key))}</td>'
            + "".join(f"<td>{y.yes[c]} of {y.answered[c]}</td>" for c in (first, second))
            + f"<td>{y.yes_first}</td><td>{y.yes_second}</td>"
            + _cell(y.key, "mcnemar_exact_p", y.p_value,
                    p_text(y.p_value) if y.p_value is not None else "no discordant pair")
            + "</tr>"
            for y in q.yes_no
        )  # fmt: skip
        parts.append(
            "<h3>Yes / no questions after each trial</h3><p>How many said yes, per condition "
            "(a participant's first trial in it), as the paper reports them; the exact McNemar "
            "test on the participants who answered differently in the two conditions. Not "
            "Holm-corrected.</p>"
            f"<table><tr><th class='text'>question</th><th>yes, {e(first)}</th>"
            f"<th>yes, {e(second)}</th><th>yes in {e(first)} only</th>"
            f"<th>yes in {e(second)} only</th><th>McNemar p</th></tr>{rows}</table>"
        )
    if q.closing:
        rows = "".join(
            f'<tr><td class="text">{e(_title(c.key))}</td><td class="text">{e(option)}</td>'
            f"<td>{count}</td></tr>"
            for c in q.closing
            for option, count in c.counts.items()
        )
        parts.append(
            "<h3>The closing questionnaire</h3><p>Participants per answer. Free-text answers "
            "are not shown (they may identify someone); the database keeps them.</p>"
            "<table><tr><th class='text'>question</th><th class='text'>answer</th>"
            f"<th>participants</th></tr>{rows}</table>"
        )
    if q.notes:
        parts.append("<ul class='note'>" + "".join(f"<li>{e(n)}</li>" for n in q.notes) + "</ul>")
    return "\n".join(parts)
