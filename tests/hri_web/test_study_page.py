"""The experimenter's study pages in headless Chromium, on the real console (the simulator,
the real recorder into a real SQLite file): a study file with a fault shown by its line,
the example study loaded, a participant registered, their sequence shown, the practice
started (the page says it runs and keeps its line live), ended, the first trial run, its
questionnaire link handed over and a NASA-TLX answer off the scale refused with the item
named and nothing stored, then accepted; and the pages refused without the experimenter's
token."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest
import uvicorn
from playwright.sync_api import Page, expect

from hri_web import pages
from server.api.app import create_app
from server.app import build
from server.study.store import StudyStore
from tests.hri_web.conftest import shot, wait_for
from tests.server.console_helpers import EXPERIMENTER, OPERATOR, settings
from tests.server.process_helpers import ROOT, free_port

PAPER = ROOT / "server" / "data" / "studies" / "paper.toml"
STUDY = "paper-2014"


@dataclass
class Served:
    base: str
    database: Path


@pytest.fixture
def served(tmp_path: Path) -> Iterator[Served]:
    """The console (teleop, scene A at 20× speed) served in a thread with the pages."""
    http_port = free_port()
    database = tmp_path / "console.sqlite"
    config = settings(
        robot="sim://A?speed=20",
        database=database,
        mode="teleop",
        brain="frontier",
        viser_port=free_port(),
    )
    made = build(config)
    app = create_app(config, made.runtime, routers=[pages.router], recorder=made.recorder)
    server = uvicorn.Server(
        uvicorn.Config(app, host="127.0.0.1", port=http_port, log_level="warning", lifespan="on")
    )
    thread = threading.Thread(target=lambda: asyncio.run(server.serve()), daemon=True)
    thread.start()
    wait_for("the console to start", lambda: server.started, timeout=20)
    try:
        yield Served(f"http://127.0.0.1:{http_port}", database)
    finally:
        server.should_exit = True
        thread.join(20)


def test_the_experimenter_runs_a_trial_and_the_questionnaire_refuses_a_bad_answer(
    page: Page, served: Served, tmp_path: Path
) -> None:
    page.goto(f"{served.base}/?token={EXPERIMENTER}")  # the landing page sets the cookie
    page.locator("#study-link").click()
    expect(page.locator("#none")).to_be_visible()

    bad = tmp_path / "bad.toml"
    bad.write_text(PAPER.read_text().replace("seed = 2014", 'seed = "x"'))
    page.locator("#path").fill(str(bad))
    page.locator("#load-path").click()
    expect(page.locator("#problem")).to_contain_text("1 problem in the study file")
    expect(page.locator(".problem-line")).to_have_text(
        f"{bad}:17: seed: 'x' is not a whole number (write numbers and true/false without quotes)"
    )
    shot(page, "study-bad-file")
    page.locator("#back").click()

    page.locator("#path").fill(str(PAPER))
    page.locator("#load-path").click()
    expect(page.locator("h1")).to_have_text(f"Study {STUDY}")
    expect(page.locator("#sequences li")).to_have_count(2)
    page.locator("#pseudonym").fill("P01")
    page.locator("#register").click()
    expect(page.locator("h1")).to_have_text("Participant P01")
    expect(page.locator("#sequence")).to_have_text("semi_auto@A → teleop@A")
    expect(page.locator("#trials tr")).to_have_count(4)  # a header, the practice, two trials

    page.locator("#start-next").click()
    expect(page.locator("#running-title")).to_have_text("P01 practice (teleop)")
    expect(page.locator("#live-status")).to_have_text(
        "waiting for Start: the robot does not move yet"
    )  # the script's line, from the console's own trial
    page.locator("#start-robot").click()
    expect(page.locator("#running-title")).to_have_text("P01 practice (teleop)")
    expect(page.locator("#live-status")).to_contain_text("running for")
    expect(page.locator("#start-robot")).to_be_hidden()
    expect(page.locator("#watch-live")).to_be_visible()
    shot(page, "study-trial-running")
    page.locator("#to-study").click()
    expect(page.locator("#progress-P01-practice")).to_have_text("running")
    page.locator("#participant-P01").click()
    page.locator("#end-note").fill("practice went well")
    page.locator("#end-trial").click()
    practice, first = (t.id for t in StudyStore(served.database).trials(STUDY, "P01")[:2])
    expect(page.locator(f"#status-{practice}")).to_have_text("ended")
    expect(page.locator("#trial-" + str(practice))).to_contain_text("practice went well")

    page.locator("#start-next").click()
    expect(page.locator("#running-title")).to_have_text("P01 trial 1 (semi_auto)")
    page.locator("#end-trial").click()
    expect(page.locator(f"#status-{first}")).to_have_text("ended")
    page.locator(f"#questionnaire-{first}").click()
    link = page.locator(f"#link-{first}")
    expect(link).to_contain_text("nasa_tlx_raw, paper_trial")
    address = link.get_attribute("href")
    assert address is not None and address.startswith(f"{served.base}/questionnaire/")
    assert EXPERIMENTER not in address
    shot(page, "study-questionnaire-link")

    # The participant's browser has none of the console's tokens.
    participant = page.context.browser.new_context()  # type: ignore[union-attr]
    form = participant.new_page()
    form.goto(address)
    expect(form.locator("fieldset#nasa_tlx_raw legend")).to_have_text("NASA Task Load Index (raw)")
    ratings = {"mental": "37", "physical": "10", "temporal": "40", "performance": "25",
               "effort": "60", "frustration": "35"}  # fmt: skip
    for item, value in ratings.items():
        form.locator(f"#nasa_tlx_raw-{item}").fill(value)
    for item, value in (("stressed", "no"), ("sensor_views_hard", "yes"), ("disoriented", "no")):
        form.locator(f"#paper_trial-{item}-{value}").check()
    form.locator("#submit-answers").click()
    expect(form.locator("#problem-nasa_tlx_raw-mental")).to_have_text(
        "37 is not on the scale's steps: give a whole number from 0 to 100 in steps of 5"
    )
    expect(form.locator(".problem-line")).to_have_text(
        ["nasa_tlx_raw.mental: 37 is not on the scale's steps: give a whole number from 0 to 100 "
         "in steps of 5"]
    )  # fmt: skip
    expect(form.locator("#nasa_tlx_raw-effort")).to_have_value("60")  # what was given stays
    expect(form.locator("#paper_trial-sensor_views_hard-yes")).to_be_checked()
    assert StudyStore(served.database).answers(STUDY) == []
    shot(form, "study-questionnaire-refused")
    form.locator("#nasa_tlx_raw-mental").fill("35")
    form.locator("#submit-answers").click()
    expect(form.locator("#thanks")).to_be_visible()
    stored = StudyStore(served.database).answers(STUDY, "P01")
    assert [(a.item, a.value) for a in stored][:2] == [("mental", 35), ("physical", 10)]
    assert len(stored) == 9 and {a.trial_id for a in stored} == {first}
    participant.close()

    page.reload()
    expect(page.locator(f"#link-state-{first}")).to_contain_text("answered")


def test_the_study_pages_are_the_experimenters_only(served: Served) -> None:
    for token in (None, OPERATOR):
        cookies = {"hri_token": token} if token else {}
        for path in ("/study", f"/study/{STUDY}", f"/study/{STUDY}/p/P01"):
            reply = httpx.get(f"{served.base}{path}", cookies=cookies, timeout=10)
            assert reply.status_code in (401, 403) and "experimenter" in reply.text, path
        posted = httpx.post(
            f"{served.base}/study/load", data={"path": str(PAPER)}, cookies=cookies, timeout=10
        )
        assert posted.status_code in (401, 403)
    assert StudyStore(served.database).studies() == []
    missing = httpx.get(f"{served.base}/questionnaire/not-a-link", timeout=10)
    assert missing.status_code == 404 and "no questionnaire behind this link" in missing.text
