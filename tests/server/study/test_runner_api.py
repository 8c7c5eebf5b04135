"""``/api/studies`` on a served console that records (the real app, runtime and recorder):
a script loads the paper's study, registers a participant, runs the practice and a trial,
hands out the questionnaire and answers it; bad input is a 400 that lists every problem
(the study file's lines, the answers' items), what is not there a 404, a second trial while
one runs a 409, and none of them changes the study's rows."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path

import httpx

from server.api.app import create_app
from server.app import build
from tests.server.console_helpers import EXPERIMENTER, OPERATOR, run, serving_app, settings
from tests.server.study.conftest import PAPER, study_rows

STUDY = "paper-2014"
TLX = {"mental": 55, "physical": 10, "temporal": 40, "performance": 25, "effort": 60,
       "frustration": 35}  # fmt: skip
AS_EXPERIMENTER = {"Authorization": f"Bearer {EXPERIMENTER}"}


@asynccontextmanager
async def served(database: Path) -> AsyncIterator[httpx.AsyncClient]:
    """The console on the simulator (teleop, scene A), recording into ``database``, served;
    an HTTP client with the experimenter's token."""
    config = settings(robot="sim://A?speed=20", database=database, mode="teleop", brain="frontier")
    made = build(config)
    app = create_app(config, made.runtime, recorder=made.recorder)
    async with (
        serving_app(app) as port,
        httpx.AsyncClient(
            base_url=f"http://127.0.0.1:{port}", headers=AS_EXPERIMENTER, timeout=20
        ) as http,
    ):
        yield http


def test_a_script_runs_a_trial_and_its_questionnaire_over_the_api(tmp_path: Path) -> None:
    database = tmp_path / "console.sqlite"

    async def main() -> None:
        async with served(database) as http:
            refused = await http.get(
                "/api/studies", headers={"Authorization": f"Bearer {OPERATOR}"}
            )
            assert refused.status_code == 403 and "experimenter" in refused.json()["detail"]

            bad = tmp_path / "bad.toml"
            bad.write_text(PAPER.read_text().replace("seed = 2014", 'seed = "x"'))
            reply = await http.post("/api/studies", json={"path": str(bad)})
            assert reply.status_code == 400, reply.text
            assert reply.json()["problems"] == [
                {
                    "message": "'x' is not a whole number (write numbers and true/false "
                    "without quotes)",
                    "line": 17,
                    "field": "seed",
                }
            ]
            notes = tmp_path / "notes.txt"
            notes.write_text("secret notes")
            reply = await http.post("/api/studies", json={"path": str(notes)})
            assert reply.status_code == 400 and ".toml" in reply.json()["detail"]
            assert "secret" not in reply.text

            loaded = await http.post("/api/studies", json={"path": str(PAPER)})
            assert loaded.status_code == 200 and loaded.json()["created"] is True
            assert loaded.json()["sequences"] == [
                "teleop@A → semi_auto@A",
                "semi_auto@A → teleop@A",
            ]
            upload = await http.post(
                "/api/studies", json={"text": PAPER.read_text(), "filename": "paper.toml"}
            )
            assert upload.status_code == 200 and upload.json()["created"] is False

            enrolled = await http.post(f"/api/studies/{STUDY}/participants", json={})
            assert enrolled.status_code == 200, enrolled.text
            p01 = enrolled.json()
            assert p01["pseudonym"] == "P01" and [t["label"] for t in p01["trials"]] == [
                "practice",
                "1",
                "2",
            ]
            before = study_rows(database)
            duplicate = await http.post(
                f"/api/studies/{STUDY}/participants", json={"pseudonym": "P01"}
            )
            assert duplicate.status_code == 409 and "already enrolled" in duplicate.json()["detail"]
            unknown = await http.post(f"/api/studies/{STUDY}/participants/P07/next")
            assert unknown.status_code == 404 and "P07" in unknown.json()["detail"]
            missing = await http.get("/api/studies/nope")
            assert missing.status_code == 404 and STUDY in missing.json()["detail"]
            assert study_rows(database) == before

            await http.post(f"/api/studies/{STUDY}/participants", json={"pseudonym": "P02"})
            practice = (await http.post(f"/api/studies/{STUDY}/participants/P01/next")).json()
            assert practice["trial"]["status"] == "running"
            before = study_rows(database)
            second = await http.post(f"/api/studies/{STUDY}/participants/P02/next")
            assert second.status_code == 409 and second.json()["code"] == "trial_running"
            assert study_rows(database) == before
            trial_id = practice["trial"]["id"]
            assert (await http.get("/api/trial")).json()["state"] == "waiting_for_start"
            wrong = await http.post(f"/api/studies/{STUDY}/trials/{trial_id + 99}/start")
            assert wrong.status_code == 409 and "not the trial running" in wrong.json()["detail"]
            started = await http.post(f"/api/studies/{STUDY}/trials/{trial_id}/start")
            assert started.status_code == 200, started.text
            assert (await http.get("/api/trial")).json()["state"] == "running"
            again = await http.post(f"/api/studies/{STUDY}/trials/{trial_id}/start")
            assert again.status_code == 409 and again.json()["code"] == "trial_running"
            ended = await http.post(f"/api/studies/{STUDY}/trials/{trial_id}/end", json={})
            assert ended.json()["trial"]["status"] == "ended"

            first = (await http.post(f"/api/studies/{STUDY}/participants/P01/next")).json()
            first_id = first["trial"]["id"]
            await http.post(f"/api/studies/{STUDY}/trials/{first_id}/end", json={"note": "ok"})
            link = await http.post(
                f"/api/studies/{STUDY}/participants/P01/questionnaire", json={"trial_id": first_id}
            )
            assert link.status_code == 200, link.text
            token = link.json()["token"]
            assert link.json()["path"] == f"/questionnaire/{token}"
            answers = {
                "nasa_tlx_raw": {**TLX, "temporal": 140},
                "paper_trial": {
                    "stressed": "no",
                    "sensor_views_hard": "maybe",
                    "disoriented": "no",
                },
            }
            before = study_rows(database)
            reply = await http.post(
                f"/api/studies/{STUDY}/questionnaires/{token}", json={"answers": answers}
            )
            assert reply.status_code == 400
            assert [(p["instrument"], p["item"]) for p in reply.json()["problems"]] == [
                ("nasa_tlx_raw", "temporal"),
                ("paper_trial", "sensor_views_hard"),
            ]
            assert study_rows(database) == before
            answers["nasa_tlx_raw"]["temporal"] = 40
            answers["paper_trial"]["sensor_views_hard"] = "yes"
            reply = await http.post(
                f"/api/studies/{STUDY}/questionnaires/{token}", json={"answers": answers}
            )
            assert reply.json() == {"stored": 9}
            stored = (await http.get(f"/api/studies/{STUDY}/answers")).json()["answers"]
            assert {(a["instrument"], a["item"]) for a in stored} >= {("nasa_tlx_raw", "mental")}
            manifest = (await http.get(f"/api/studies/{STUDY}/manifest")).json()
            assert [a["participant"] for a in manifest["history"]] == ["P01", "P02"]

    run(main())
