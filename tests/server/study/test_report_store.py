"""The report of a study people ran: trials started by the runner on the console's real
runtime (``server.app.build`` on the simulator, recording into a real SQLite file),
questionnaires answered through the store's links, then ``hri-console study report
--database``: every trial's measures recomputed from its session, the questionnaires
scored, compared and counted, and nothing of a free-text answer in the page."""

from __future__ import annotations

import asyncio
import csv
import json
import re
from pathlib import Path
from typing import Any

import pytest
from scipy import stats as sps
from typer.testing import CliRunner

from server.cli import app as cli
from server.study.records import StoredAnswer, TrialRecord
from server.study.results import ResultsError
from server.study.results_store import chosen_attempts, results_from_store, scores_of
from tests.server.console_helpers import run
from tests.server.study.test_runner import live, until

STUDY = """\
format = 1
name = "asked"
seed = 3
participants = 2
scenes = ["A"]

[relocation]
enabled = true

[conditions.teleop]
time_limit_s = 0.4

[conditions.semi_auto]
time_limit_s = 0.4

[questionnaires]
per_trial = ["nasa_tlx_raw", "paper_trial"]
per_participant = ["paper_final"]
"""

TLX = ("mental", "physical", "temporal", "performance", "effort", "frustration")
SECRET = "<script>alert('my name is Jo Bloggs')</script>"


def tlx(level: int) -> dict[str, int]:
    return {name: level for name in TLX}


# participant → condition → (TLX level, stressed?)
ANSWERS = {
    "P01": {"teleop": (70, "yes"), "semi_auto": (40, "no")},
    "P02": {"teleop": (55, "yes"), "semi_auto": (35, "yes")},
    "P03": {"teleop": (80, "no"), "semi_auto": (50, "no")},
}


def run_study(tmp_path: Path) -> Path:
    """Three participants, two trials each, ended by their time limit; every questionnaire
    answered. The database."""
    study_file = tmp_path / "asked.toml"
    study_file.write_text(STUDY)

    async def main() -> Path:
        async with live(tmp_path) as c:
            c.store.load_file(study_file)
            for who, per_condition in ANSWERS.items():
                c.store.enrol("asked", who)
                for _ in range(2):
                    trial = await c.runner.start_next(c.experimenter, "asked", who)
                    await c.press_start()

                    async def over(trial_id: int = trial.id) -> Any:
                        got = await asyncio.to_thread(c.store.trial, "asked", trial_id)
                        return got if got.status != "running" else None

                    await until("the time limit to end the trial", over)
                    level, stressed = per_condition[trial.condition]
                    link = c.store.questionnaire_link("asked", who, trial.id)
                    c.store.answer(
                        link.token,
                        {
                            "nasa_tlx_raw": tlx(level),
                            "paper_trial": {
                                "stressed": stressed,
                                "sensor_views_hard": "no",
                                "disoriented": "no",
                            },
                        },
                    )
                closing = c.store.questionnaire_link("asked", who)
                c.store.answer(
                    closing.token,
                    {"paper_final": {"better": "semi_auto", "why": SECRET}},
                )
            return c.database

    return run(main())


@pytest.fixture(scope="module")
def ran(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("asked")
    return folder / "asked.toml", run_study(folder)


def test_the_results_hold_every_trial_its_session_and_its_scored_questionnaires(
    ran: tuple[Path, Path],
) -> None:
    _, database = ran
    results = results_from_store(database, "asked")
    assert not results.simulated
    assert [p.participant for p in results.participants] == ["P01", "P02", "P03"]
    for person in results.participants:
        assert sorted(person.sequence) == ["semi_auto", "teleop"]
        assert person.questionnaires == {"paper_final": {"better": "semi_auto"}}
        for trial in person.trials:
            assert trial.status == "ended" and trial.session_id is not None
            assert trial.scene == "A" and trial.layout.startswith("A-r")
            level, stressed = ANSWERS[person.participant][trial.condition]
            assert trial.questionnaires["nasa_tlx_raw"]["raw_tlx"] == level
            assert trial.questionnaires["paper_trial"]["stressed"] == (stressed == "yes")
            assert trial.metrics.total_time_s == pytest.approx(0.4, abs=0.3)


def test_the_report_tests_the_tlx_on_participants_and_counts_the_yes_no_answers(
    ran: tuple[Path, Path], tmp_path: Path
) -> None:
    study_file, database = ran
    out = tmp_path / "report"
    result = CliRunner().invoke(
        cli, ["study", "report", str(study_file), "--database", str(database), "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    analysis = json.loads((out / "analysis.json").read_text())
    (tlx_analysis,) = analysis["questionnaires"]["scores"]
    assert tlx_analysis["measure"] == "nasa_tlx_raw.raw_tlx"
    assert tlx_analysis["n"] == 3  # participants, not trials
    teleop = [ANSWERS[p]["teleop"][0] for p in sorted(ANSWERS)]
    semi = [ANSWERS[p]["semi_auto"][0] for p in sorted(ANSWERS)]
    assert tlx_analysis["t_test"]["p_value"] == pytest.approx(sps.ttest_rel(semi, teleop).pvalue)
    stressed = next(
        y for y in analysis["questionnaires"]["yes_no"] if y["question"] == "paper_trial.stressed"
    )
    assert stressed["yes"] == {"teleop": 2, "semi_auto": 1}
    assert (stressed["yes_first_only"], stressed["yes_second_only"]) == (1, 0)
    assert stressed["mcnemar_exact_p"] == pytest.approx(1.0)
    assert analysis["questionnaires"]["closing"] == [
        {"question": "paper_final.better", "counts": {"semi_auto": 3}}
    ]
    page = (out / "index.html").read_text()
    assert "<h2>Questionnaires</h2>" in page and "NASA-TLX, raw" in page
    assert "Jo Bloggs" not in page  # free text stays in the database
    assert (out / "charts" / "nasa_tlx_raw.raw_tlx.png").is_file()
    with (out / "questionnaires.csv").open() as file:
        rows = list(csv.DictReader(file))
    raw = [r for r in rows if r["score"] == "raw_tlx"]
    assert len(raw) == 6 and {r["status"] for r in raw} == {"ended"}
    codebook = (out / "codebook.csv").read_text()
    assert "questionnaires.csv" in codebook
    held = re.search(r'data-stat="p_holm" data-value="([^"]*)"', page.split("Questionnaires")[1])
    assert held is not None and float(held.group(1)) == pytest.approx(tlx_analysis["p_holm"])


def test_a_changed_study_file_is_refused_naming_both_hashes(
    ran: tuple[Path, Path], tmp_path: Path
) -> None:
    study_file, database = ran
    changed = tmp_path / "asked.toml"
    changed.write_text(study_file.read_text().replace("seed = 3", "seed = 4"))
    result = CliRunner().invoke(
        cli, ["study", "report", str(changed), "--database", str(database), "--out", str(tmp_path)]
    )
    assert result.exit_code == 1
    assert "SHA-256" in result.output and "as it was loaded" in result.output


def trial_record(*, label: str, attempt: int, status: str, practice: bool = False) -> TrialRecord:
    return TrialRecord(
        id=attempt * 10 + len(label), study="asked", participant="P01", label=label,
        position=None if practice else int(label), practice=practice, condition="teleop",
        mode="teleop", scene="A", start=0, layout_seed=None, time_limit_s=1.0,
        attempt=attempt, status=status, session_id=1, started_at=None, ended_at=None,
        note=None,
    )  # type: ignore[arg-type]  # fmt: skip


def test_the_latest_ended_attempt_counts_and_a_planned_trial_is_named() -> None:
    attempts = [
        trial_record(label="1", attempt=1, status="interrupted"),
        trial_record(label="1", attempt=2, status="ended"),
        trial_record(label="2", attempt=1, status="aborted"),
        trial_record(label="3", attempt=1, status="planned"),
        trial_record(label="practice", attempt=1, status="ended", practice=True),
    ]
    chosen, notes = chosen_attempts(attempts)
    assert [(t.label, t.attempt, t.status) for t in chosen] == [
        ("1", 2, "ended"),
        ("2", 1, "aborted"),
    ]
    assert len(notes) == 1 and "planned" in notes[0]


def test_answers_of_another_instrument_version_are_refused_with_the_version() -> None:
    answers = [
        StoredAnswer("P01", 4, "nasa_tlx_raw", "NASA-TLX v0.9", name, 50, 0.0) for name in TLX
    ]
    with pytest.raises(ResultsError, match=r"version NASA-TLX v0\.9"):
        scores_of(answers, ("teleop", "semi_auto"))
