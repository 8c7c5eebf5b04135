"""The report as one HTML page: plain HTML and CSS, no script, every text escaped
(``html.escape``), the charts as image files beside it.

Each figure of the analysis sits in a cell that also carries it in full precision,
``data-measure``, ``data-stat`` and ``data-value`` (``repr`` of the float; ``inf``,
``-inf``, or empty when undefined), so that the page can be checked against a
recomputation from ``trials.csv`` (the tests do) and read by a program.
"""

from __future__ import annotations

import html
import math
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

from server.study.metrics import MEASURES

if TYPE_CHECKING:
    from server.study.report import Report
    from server.study.stats import MeasureAnalysis

__all__ = [
    "TABLE_MEASURES",
    "TITLES",
    "UNITS",
    "e",
    "measure_section",
    "number",
    "p_text",
    "render",
    "stat_cells",
    "summary_table",
]

TABLE_MEASURES = (
    "victims_found",
    "false_tags",
    "explored_percent",
    "collisions",
    "total_time_s",
    "handovers",
)
"""The columns of the per-participant table (like the paper's Table III, with more)."""
TITLES = {
    "victims_found": "Victims found",
    "false_tags": "False tags",
    "explored_percent": "Scene explored",
    "collisions": "Collisions",
    "total_time_s": "Total time",
    "handovers": "Handovers",
}
UNITS = {m.name: m.unit for m in MEASURES}
_TESTS = {
    "t_test": "paired t-test",
    "wilcoxon": "exact Wilcoxon signed-rank test",
    "welch_t": "Welch's t",
    "mann_whitney_exact": "exact Mann–Whitney U",
    "kruskal_wallis": "Kruskal–Wallis",
}

_CSS = """
body { font-family: system-ui, sans-serif; margin: 2rem auto; max-width: 68rem; color: #1d1d1d;
  line-height: 1.45; padding: 0 1rem; }
h1 { font-size: 1.7rem; margin-bottom: 0.2rem; } h2 { margin-top: 2.2rem; }
.simulated { background: #fff4d6; border: 2px solid #d99a00; padding: 0.8rem 1rem;
  font-weight: 600; margin: 1rem 0; }
table { border-collapse: collapse; margin: 0.6rem 0 1rem; font-size: 0.92rem; }
th, td { border: 1px solid #cfcfcf; padding: 0.25rem 0.55rem; text-align: right; }
th { background: #f2f4f7; } td.text, th.text { text-align: left; }
tfoot td { background: #fafafa; font-style: italic; }
.measure { border-top: 1px solid #ddd; margin-top: 2rem; padding-top: 0.5rem; }
.measure img { max-width: 30rem; float: right; margin: 0 0 1rem 1rem; }
.measure .stats { overflow: hidden; } .note { color: #555; font-size: 0.9rem; }
dl { display: grid; grid-template-columns: max-content auto; gap: 0.1rem 1rem; }
dt { font-weight: 600; } dd { margin: 0; } .wide { overflow-x: auto; }
"""


def e(value: object) -> str:
    """Any value as escaped HTML text (quotes too: safe inside attributes)."""
    return html.escape(str(value), quote=True)


def number(value: float | None, digits: int = 3) -> str:
    """A figure for reading: ``—`` when undefined, ∞, a whole number as one, else
    ``digits`` significant digits (at least the units)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—"
    if math.isinf(value):
        return "∞" if value > 0 else "−∞"
    if float(value).is_integer() and abs(value) < 1e9:
        return str(int(value))
    if abs(value) >= 10**digits:
        return f"{value:.0f}"
    return f"{value:.{digits}g}"


def p_text(value: float | None) -> str:
    """A p-value: four decimals, ``< 0.0001`` below."""
    if value is None or math.isnan(value):
        return "—"
    return "< 0.0001" if value < 0.0001 else f"{value:.4f}"


def _data(value: float | None) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    return repr(float(value))


def _cell(measure: str, stat: str, value: float | None, text: str) -> str:
    return (
        f'<td data-measure="{e(measure)}" data-stat="{e(stat)}" data-value="{e(_data(value))}">'
        f"{e(text)}</td>"
    )


def stat_cells(a: MeasureAnalysis) -> list[tuple[str, str, float | None, str]]:
    """The figures of one measure's analysis: (stat key, label, value, text) each; a row
    whose key is empty is the heading of the rows after it."""
    rows: list[tuple[str, str, float | None, str]] = []

    def add(key: str, label: str, value: float | None, *, p: bool = False) -> None:
        rows.append((key, label, value, p_text(value) if p else number(value, 4)))

    def heading(label: str) -> None:
        rows.append(("", label, None, ""))

    first, second = a.conditions
    heading("the paired differences")
    add("n", "participants (n)", a.n)
    add("mean_first", f"mean, {first}", a.mean_first)
    add("mean_second", f"mean, {second}", a.mean_second)
    add("mean_difference", f"mean difference ({second} − {first})", a.mean_difference)
    ci = a.mean_difference_ci
    add("mean_difference_ci.low", "its 95 % interval, low", ci.low)
    add("mean_difference_ci.high", "its 95 % interval, high", ci.high)
    add("sd_difference", "SD of the differences", a.sd_difference)
    add("median_difference", "median difference", a.median_difference)
    heading("normality of the differences")
    if a.shapiro is not None:
        add("shapiro.statistic", "Shapiro–Wilk W", a.shapiro.statistic)
        add("shapiro.p_value", "Shapiro–Wilk p", a.shapiro.p_value, p=True)
    else:
        rows.append(("shapiro.p_value", "Shapiro–Wilk", None, "not run (see the notes)"))
    heading("tests (both shown; the one reported is marked)")
    mark = {a.chosen: " ← reported"}
    add("t_test.statistic", "paired t", a.t_test.statistic)
    add("t_test.df", "its df", a.t_test.df)
    add("t_test.p_value", "paired t-test p" + mark.get("t_test", ""), a.t_test.p_value, p=True)
    used = a.wilcoxon.details.get("n_used", float(a.n))
    add("wilcoxon.zeros", "zero differences, dropped by the signed-rank test", a.n - used)
    if "r_plus" in a.wilcoxon.details:
        add("wilcoxon.r_plus", "R+ (ranks of positive differences)", a.wilcoxon.details["r_plus"])
        add("wilcoxon.r_minus", "R− (ranks of negative differences)", a.wilcoxon.details["r_minus"])
    add("wilcoxon.statistic", "Wilcoxon statistic min(R+, R−)", a.wilcoxon.statistic)
    add(
        "wilcoxon.p_value",
        "exact Wilcoxon p (ties at midranks)" + mark.get("wilcoxon", ""),
        a.wilcoxon.p_value,
        p=True,
    )
    add("p_value", f"p of the test reported ({_TESTS[a.chosen]})", a.p_value, p=True)
    add("p_holm", "Holm-corrected p (across the measures)", a.p_holm, p=True)
    heading("effect sizes")
    add("d_z", "d_z (mean / SD of the differences)", a.d_z)
    if a.d_z_ci is not None:
        add("d_z_ci.low", "d_z 95 % interval, low", a.d_z_ci.low)
        add("d_z_ci.high", "d_z 95 % interval, high", a.d_z_ci.high)
    add("g_z", "Hedges' g_z", a.g_z)
    add("rank_biserial", "matched-pairs rank-biserial r", a.rank_biserial)
    if a.rank_biserial_ci is not None:
        add("rank_biserial_ci.low", "r 95 % interval, low", a.rank_biserial_ci.low)
        add("rank_biserial_ci.high", "r 95 % interval, high", a.rank_biserial_ci.high)
    heading("power")
    add("mde_d_z", f"minimum detectable d_z with n = {a.n} (power 0.8, α 0.05)", a.mde_d_z)
    return rows


def _table(report: Report) -> str:
    results = report.results
    conditions = results.conditions
    head = ['<th class="text" rowspan="2">participant</th>', '<th rowspan="2">sequence</th>']
    for m in TABLE_MEASURES:
        unit = f" ({UNITS[m]})" if UNITS[m] != "count" else ""
        head.append(f'<th colspan="{len(conditions)}">{e(TITLES[m] + unit)}</th>')
    sub = [f"<th>{e(c)}</th>" for _ in TABLE_MEASURES for c in conditions]
    body = []
    for row in report.table:
        cells = [f'<td class="text">{e(row.participant)}</td>', f"<td>{e(row.sequence)}</td>"]
        cells += [
            f"<td>{e(number(row.values[c][m]))}</td>" for m in TABLE_MEASURES for c in conditions
        ]
        body.append("<tr>" + "".join(cells) + "</tr>")
    foot = []
    for label, stat in (("mean", _mean_of), ("SD", _sd_of)):
        cells = [f'<td class="text" colspan="2">{label}</td>']
        for m in TABLE_MEASURES:
            for c in conditions:
                cells.append(f"<td>{e(number(stat([r.values[c][m] for r in report.table])))}</td>")
        foot.append("<tr>" + "".join(cells) + "</tr>")
    return (
        '<div class="wide"><table><thead><tr>' + "".join(head) + "</tr><tr>" + "".join(sub)
        + "</tr></thead><tbody>" + "".join(body) + "</tbody><tfoot>" + "".join(foot)
        + "</tfoot></table></div>"
    )  # fmt: skip


def _present(values: Iterable[float | None]) -> list[float]:
    return [v for v in values if v is not None]


def _mean_of(values: list[float | None]) -> float | None:
    got = _present(values)
    return sum(got) / len(got) if got else None


def _sd_of(values: list[float | None]) -> float | None:
    got = _present(values)
    if len(got) < 2:
        return None
    mean = sum(got) / len(got)
    return math.sqrt(sum((v - mean) ** 2 for v in got) / (len(got) - 1))


def summary_table(
    analyses: Iterable[MeasureAnalysis], conditions: tuple[str, str], titles: dict[str, str]
) -> str:
    """One row per analysed measure (or score): n, means, the test reported, p, Holm p."""
    first, second = conditions
    head = (
        f"<tr><th class='text'>measure</th><th>n</th><th>mean {e(first)}</th>"
        f"<th>mean {e(second)}</th><th>mean difference</th><th>test reported</th><th>p</th>"
        "<th>Holm p</th><th>d_z</th><th>r</th></tr>"
    )
    rows = []
    for a in analyses:
        m = a.measure
        rows.append(
            "<tr>"
            + f'<td class="text"><a href="#{e(m)}">{e(titles.get(m, m))}</a></td>'
            + _cell(m, "n", a.n, str(a.n))
            + _cell(m, "mean_first", a.mean_first, number(a.mean_first, 4))
            + _cell(m, "mean_second", a.mean_second, number(a.mean_second, 4))
            + _cell(m, "mean_difference", a.mean_difference, number(a.mean_difference, 4))
            + f'<td class="text">{e(_TESTS[a.chosen])}</td>'
            + _cell(m, "p_value", a.p_value, p_text(a.p_value))
            + _cell(m, "p_holm", a.p_holm, p_text(a.p_holm))
            + _cell(m, "d_z", a.d_z, number(a.d_z, 3))
            + _cell(m, "rank_biserial", a.rank_biserial, number(a.rank_biserial, 3))
            + "</tr>"
        )
    return "<table>" + head + "".join(rows) + "</table>"


def measure_section(
    a: MeasureAnalysis,
    paired: tuple[tuple[str, ...], tuple[float, ...], tuple[float, ...]],
    title: str,
    unit: str,
) -> str:
    """One measure's (or score's) section: chart, paired values, every figure, order check."""
    m = a.measure
    first, second = a.conditions
    people, xs, ys = paired
    diffs = "".join(
        f'<tr><td class="text">{e(who)}</td><td>{e(number(x, 4))}</td><td>{e(number(y, 4))}</td>'
        + _cell(m, f"difference.{who}", d, number(d, 4))
        + "</tr>"
        for who, x, y, d in zip(people, xs, ys, a.differences, strict=True)
    )
    stats = "".join(
        f'<tr><td class="text">{e(label)}</td>{_cell(m, key, value, text)}</tr>'
        if key
        else f'<tr><th class="text" colspan="2">{e(label)}</th></tr>'
        for key, label, value, text in stat_cells(a)
    )
    order = _order(a)
    notes = "".join(f"<li>{e(n)}</li>" for n in a.notes)
    return f"""
<section class="measure" id="{e(m)}">
<h3>{e(title)} <span class="note">({e(unit)}; {e(m)})</span></h3>
<img src="charts/{e(m)}.png"
 alt="{e(title)}: each participant's {e(first)} and {e(second)} values, joined by a line">
<div class="stats">
<p>The test reported is the <strong>{e(_TESTS[a.chosen])}</strong>
(p = {e(p_text(a.p_value))}, Holm-corrected p = {e(p_text(a.p_holm))});
both tests are shown. Chart: <a href="charts/{e(m)}.svg">SVG</a>,
<a href="charts/{e(m)}.png">PNG</a>.</p>
<table><tr><th class="text">participant</th><th>{e(first)}</th><th>{e(second)}</th>
<th>difference</th></tr>{diffs}</table>
<table><tr><th class="text">figure</th><th>value</th></tr>{stats}</table>
{order}
{f"<ul class='note'>{notes}</ul>" if notes else ""}
</div>
</section>"""


def _order(a: MeasureAnalysis) -> str:
    check = a.order
    if check is None:
        return ""
    m = a.measure
    groups = "".join(
        f'<tr><td class="text">{e(g)}</td><td>{size}</td>'
        + _cell(m, f"order.{g}.mean_difference", mean, number(mean, 4))
        + "</tr>"
        for g, size, mean in zip(check.groups, check.sizes, check.mean_differences, strict=True)
    )
    tests = "".join(
        f"<li>{e(_TESTS.get(t.name, t.name))}: statistic {e(number(t.statistic, 4))}, "
        f'p = <span data-measure="{e(m)}" data-stat="order.{e(t.name)}.p_value" '
        f'data-value="{e(_data(t.p_value))}">{e(p_text(t.p_value))}</span></li>'
        for t in check.tests
    )
    note = f"<p class='note'>{e(check.note)}</p>" if check.note else ""
    return (
        "<p>Order effect: the differences by sequence group (a period effect shows as groups "
        "that differ).</p><table><tr><th class='text'>sequence</th><th>n</th>"
        f"<th>mean difference</th></tr>{groups}</table><ul>{tests}</ul>{note}"
    )


def render(report: Report) -> str:
    """The whole page."""
    from server.study.report_html_questionnaires import questionnaires_section

    results = report.results
    first, second = report.conditions
    letters = ", ".join(f"{letter} = {c}" for c, letter in results.letters.items())
    banner = (
        '<p class="simulated">The participants of this report are SIMULATED operators '
        "(hri-console study simulate), not people. Their numbers show what the console, the "
        "controller and the operator model do; they are no evidence about human "
        "operators.</p>"
        if results.simulated
        else ""
    )
    notes = "".join(f"<li>{e(n)}</li>" for n in (*results.notes, *report.excluded))
    identity: list[tuple[str, Any]] = [
        ("study", results.study),
        ("study file SHA-256", results.study_sha256),
        ("study seed", results.seed),
        ("software version", results.software_version),
        ("conditions", letters),
        ("participants", len(results.participants)),
        ("compared", f"{second} − {first} (each difference: a participant's {second} value "
                     f"minus their {first} value)"),
    ]  # fmt: skip
    facts = "".join(f"<dt>{e(k)}</dt><dd>{e(v)}</dd>" for k, v in identity)
    measures = "".join(
        measure_section(a, report.paired[a.measure], TITLES.get(a.measure, a.measure),
                        UNITS.get(a.measure, ""))
        for a in report.analyses
    )  # fmt: skip
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>Study report: {e(results.study)}</title>
<style>{_CSS}</style></head>
<body>
<h1>Study report: {e(results.study)}</h1>
{banner}
<dl>{facts}</dl>
{f"<ul class='note'>{notes}</ul>" if notes else ""}
<h2>Per participant</h2>
<p>Each participant's value in each condition (the mean of their trials in it), as the
paper's Table III gives each trial's time. Sequence: the conditions in the order run.</p>
{_table(report)}
<h2>The measures compared</h2>
<p>The unit of analysis is the participant: each participant gives one value per condition,
and the tests work on their paired differences. Per measure: Shapiro–Wilk on the differences;
the paired t-test when it does not reject normality at 0.05, else the exact Wilcoxon
signed-rank test (zero differences dropped, ties at midranks); both are always shown. The
p-values of the tests reported are Holm-corrected across the {len(report.analyses)} measures
below. Effect sizes: d_z = mean / SD of the differences (noncentral-t interval) and the
matched-pairs rank-biserial r (bootstrap BCa interval). docs/study-metrics.md gives every
formula.</p>
{summary_table(report.analyses, report.conditions, TITLES)}
{measures}
{questionnaires_section(report.questionnaires, simulated=results.simulated)}
<h2>Files</h2>
<ul>
<li><a href="trials.csv">trials.csv</a>: one row per participant, trial and measure</li>
<li><a href="events.csv">events.csv</a>: tags, prompts, handovers and control changes</li>
<li><a href="questionnaires.csv">questionnaires.csv</a>: every questionnaire score</li>
<li><a href="codebook.csv">codebook.csv</a>: every column and measure</li>
<li><a href="analysis.json">analysis.json</a>: every figure of the analysis</li>
</ul>
</body></html>
"""
