"""A whole simulated study through the real runtime: each participant's sequence and
relocated victims as the study assigns them, every trial a recorded session whose metrics
are recomputed from its log, times on the study clock, trials ended by their time limit,
and the same seed giving the same study."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest

import sim
from server.recording import SessionStore, open_for_reading
from server.study import Manifest, load_study
from server.study.operators import SimulatedOperator
from server.study.results import ResultsError, StudyResults
from server.study.simulate import SimulationPlan, simulate_study
from server.study.simulate_record import SimulationRecord, results_from_record
from server.study.simulate_trial import SimulationSettings, run_trial
from tests.server.study.test_operators_truth import EMPTY_POCKET, TELEOP

# A generated 10 × 10 scene (`hri-console scene generate --size 10x10 --seed 6`): 3 victims.
SCENE = """\
# scene: gen-10x10-s6
# cell_m: 0.9165
# start: 0 8 E
# start: 9 9 N
# start: 6 1 E
# seed: 6
..H##....V
..##V...##
.##..c....
..v.c##...
..#.cc#c..
..#####.D.
R...c.#...
.........#
....###...
.....#....
"""

STUDY = """\
format = 1
name = "small"
seed = 7
participants = 2
scenes = ["small.txt"]

[relocation]
enabled = true

[conditions.teleop]
time_limit_s = 60

[conditions.semi_auto]
time_limit_s = 900
"""


def small_study(folder: Path, study: str = STUDY) -> Path:
    """The study file (and its scene) in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "small.txt").write_text(SCENE, encoding="utf-8")
    path = folder / "small.toml"
    path.write_text(study, encoding="utf-8")
    return path


def simulate(folder: Path, *, seed: int = 0) -> tuple[SimulationRecord, StudyResults]:
    study = load_study(small_study(folder / "study"))
    out = folder / "out"
    plan = SimulationPlan(participants=2, seed=seed, database=out / "sim.sqlite", out=out)
    record = asyncio.run(simulate_study(study, plan))
    return record, results_from_record(study, record, out / "run.json")


Simulated = tuple[Path, SimulationRecord, StudyResults]
"""The folder of a simulated study, its record and its results."""


@pytest.fixture(scope="module")
def simulated(
    tmp_path_factory: pytest.TempPathFactory,
) -> tuple[Path, SimulationRecord, StudyResults]:
    """One simulated study for the tests that only read it."""
    folder = tmp_path_factory.mktemp("simulated")
    record, results = simulate(folder)
    return folder, record, results


def test_a_simulated_study_records_every_trial_as_its_plan_says(
    simulated: Simulated,
) -> None:
    folder, record, results = simulated
    out = folder / "out"
    # Assignment as for people: P01 and P02 in slots 0 and 1, the two sequences of AB/BA.
    assert [(p.participant, p.slot) for p in record.participants] == [("P01", 0), ("P02", 1)]
    assert {p.sequence for p in record.participants} == {
        ("teleop", "semi_auto"),
        ("semi_auto", "teleop"),
    }
    manifest = Manifest.load(out / "manifest.json")
    assert [e.participant for e in manifest.active()] == ["P01", "P02"]
    assert SimulationRecord.load(out / "run.json") == record
    # Every trial is a recorded session in the relocated scene the robot drove in.
    trials = [t for p in record.participants for t in p.trials]
    layouts = {t.layout for t in trials}
    assert len(layouts) == 4 and all(name.startswith("gen-10x10-s6-r") for name in layouts)
    with open_for_reading(out / "sim.sqlite") as connection:
        store = SessionStore(out / "sim.sqlite", connection)
        rows = {row.id: row for row in store.sessions()}
        assert sorted(rows) == sorted(t.session_id for t in trials)
        for t in trials:
            row = rows[t.session_id]
            assert row.scene == t.layout and row.mode == t.condition and row.status == "ended"
            assert (out / "scenes" / f"{t.layout}.txt").is_file()
    for person in results.participants:
        assert [t.condition for t in person.trials] == list(person.sequence)
        for trial in person.trials:
            m = trial.metrics.measures()
            scene_file = (out / "scenes" / f"{trial.layout}.txt").read_text(encoding="utf-8")
            assert len(trial.metrics.victims) == 3 == scene_file.count("V") + scene_file.count("v")
            # The study clock: every move took a second, and the operator's waits on top.
            assert m["total_time_s"] >= trial.metrics.counts["moves"] * 1.0
            if trial.condition == "teleop":
                assert m["prompts"] == 0 and m["operator_moves"] > 10
                assert trial.metrics.end_reason == "the time limit of 60 s was reached"
                assert 60.0 <= m["total_time_s"] <= 61.0
                assert m["time_operator_driving_s"] == pytest.approx(m["total_time_s"])
            else:
                assert trial.metrics.end_reason == "robot_done"  # the trial_ended's reason
                assert m["explored_percent"] == 100.0 and m["prompts"] >= 1
                answered = [p for p in trial.metrics.prompts if p.outcome == "answered"]
                assert answered and all(p.response_time_s and p.response_time_s > 0.1
                                        for p in answered)  # fmt: skip
                assert m["time_robot_driving_s"] > 0.5 * m["total_time_s"]


def test_the_same_seed_gives_the_same_study_and_another_seed_another(
    tmp_path: Path, simulated: Simulated
) -> None:
    _, _, first = simulated
    _, again = simulate(tmp_path / "b", seed=0)
    _, other = simulate(tmp_path / "c", seed=1)

    def measures(results: StudyResults) -> list[dict[str, float | None]]:
        return [t.metrics.measures() for p in results.participants for t in p.trials]

    assert measures(first) == measures(again)
    assert measures(first) != measures(other)


def test_a_record_that_is_not_the_studys_is_refused(tmp_path: Path, simulated: Simulated) -> None:
    folder, record, _ = simulated
    other = load_study(small_study(tmp_path / "other", STUDY.replace("seed = 7", "seed = 8")))
    with pytest.raises(ResultsError, match="give the study file the simulation ran"):
        results_from_record(other, record, folder / "out" / "run.json")
    damaged = json.loads((folder / "out" / "run.json").read_text(encoding="utf-8"))
    damaged["participants"][1]["trials"][0]["session_id"] = "4"
    (tmp_path / "bad.json").write_text(json.dumps(damaged), encoding="utf-8")
    with pytest.raises(ResultsError, match=r"participants\[1\]\.trials\[0\]\.session_id"):
        SimulationRecord.load(tmp_path / "bad.json")


class Frozen(SimulatedOperator):
    """A participant who never does anything: in teleoperation nothing moves."""

    def next_action(self) -> None:
        return None


def test_a_trial_in_which_nothing_happens_is_ended_as_stalled(tmp_path: Path) -> None:
    scene_file = tmp_path / "room.txt"
    scene_file.write_text(EMPTY_POCKET, encoding="utf-8")
    run = asyncio.run(
        run_trial(
            database=tmp_path / "db.sqlite",
            scene=sim.parse_scene(EMPTY_POCKET),
            scene_file=scene_file,
            start=0,
            condition=TELEOP,
            time_limit_s=600.0,
            operator=Frozen(seed=0),
            participant="P01",
            seed=1,
            sim=SimulationSettings(stall_s=0.5),
        )
    )
    assert run.end_reason == "stalled: nothing happened for 0.5 s"
    assert run.clock_s == 0.0  # the study clock stood still: no move, no wait
    with open_for_reading(tmp_path / "db.sqlite") as connection:
        row = SessionStore(tmp_path / "db.sqlite", connection).session(run.session_id)
    assert row.end_reason == run.end_reason
