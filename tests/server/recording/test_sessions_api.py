"""``/api/sessions`` on a console that records: list, details, exports (streamed, with a
safe file name) and delete while the recorder writes; roles (the experimenter everything,
observers read, operators nothing); bad databases and unknown ids as 409/404 with the
message; and schemathesis over the routes on a real recording."""

from __future__ import annotations

import asyncio
import contextlib
import csv
import importlib.util
import io
import json
from collections.abc import AsyncIterator, Iterator
from pathlib import Path
from typing import Any

import httpx
import hypothesis
import pytest
import schemathesis

from server.api.app import create_app
from server.recording import SessionRow
from server.recording.export import download_name, open_log, session_details
from tests.server.console_helpers import (
    EXPERIMENTER,
    OBSERVER,
    OPERATOR,
    make_console,
    serving_app,
    settings,
)
from tests.server.process_helpers import app_in_thread
from tests.server.recording.recorded import (
    bearer,
    copy_database,
    live_console,
    newer_schema,
    not_sqlite,
    play_two_sessions,
    record_two_sessions,
    recorded_kind,
    streamed_seqs,
)

MCAP_EXPORT = importlib.util.find_spec("server.recording.export_mcap") is not None
"""Whether this build has the MCAP export (written beside this one, in export_mcap.py)."""


def jsonl(text: str) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    header, *items = (json.loads(line) for line in text.splitlines())
    return header, items


def test_the_api_lists_shows_exports_and_deletes_while_the_console_records(
    tmp_path: Path,
) -> None:
    database = tmp_path / "console.sqlite"

    async def main() -> None:
        async with live_console(database) as live:
            await play_two_sessions(live)  # the second session is running now
            http = live.http
            assert (await http.get("/api/sessions")).status_code == 401
            refused = await http.get("/api/sessions", headers=bearer(OPERATOR))
            assert refused.status_code == 403 and refused.json()["code"] == "not_permitted"
            assert "operator" in refused.json()["detail"]
            for path in ("/api/sessions/1", "/api/sessions/1/export"):
                assert (await http.get(path, headers=bearer(OPERATOR))).status_code == 403

            listed = (await http.get("/api/sessions", headers=bearer(OBSERVER))).json()
            assert [(s["id"], s["status"]) for s in listed["sessions"]] == [
                (1, "ended"),
                (2, "running"),
            ]
            assert listed["sessions"][1]["ended_at"] is None
            details = (await http.get("/api/sessions/1", headers=bearer(OBSERVER))).json()
            with open_log(database) as log:
                assert details == json.loads(json.dumps(session_details(log, 1)))
            assert details["counts"]["prompt_opened"] == 1

            exported = await http.get(
                "/api/sessions/1/export", params={"format": "jsonl"}, headers=bearer(OBSERVER)
            )
            assert exported.status_code == 200
            assert exported.headers["content-type"] == "application/x-ndjson"
            disposition = exported.headers["content-disposition"]
            assert disposition == 'attachment; filename="session-1-course.jsonl"'
            header, items = jsonl(exported.text)
            assert header["session"]["id"] == 1 and len(items) == details["items"]
            # The first session's messages the observer got carry the seqs of the file.
            by_seq = {i["seq"]: i for i in items}
            first = [m for m in streamed_seqs(live.observer.seen) if m["seq"] <= items[-1]["seq"]]
            assert first and all(by_seq[m["seq"]]["kind"] == recorded_kind(m) for m in first)

            table = await http.get(
                "/api/sessions/1/export", params={"format": "csv"}, headers=bearer(EXPERIMENTER)
            )
            assert table.headers["content-type"] == "text/csv; charset=utf-8"
            rows = list(csv.reader(io.StringIO(table.text)))
            assert rows[0][0] == "seq" and [int(r[0]) for r in rows[1:]] == list(by_seq)

            # The running session reads while the recorder writes into it.
            live_items = await http.get("/api/sessions/2/export", headers=bearer(OBSERVER))
            _, running = jsonl(live_items.text)
            assert running and running[0]["kind"] == "session_started"

            mcap = await http.get(
                "/api/sessions/1/export", params={"format": "mcap"}, headers=bearer(OBSERVER)
            )
            if MCAP_EXPORT:
                assert mcap.status_code == 200 and mcap.content.startswith(b"\x89MCAP0\r\n")
                assert 'filename="session-1-course.mcap"' in mcap.headers["content-disposition"]
            else:
                assert mcap.status_code == 409 and mcap.json()["code"] == "format_unavailable"

            # Deleting: the experimenter's only, and never the session being recorded.
            busy = await http.delete("/api/sessions/2", headers=bearer(EXPERIMENTER))
            assert busy.status_code == 409 and busy.json()["code"] == "session_running"
            assert "session 2 is being recorded" in busy.json()["detail"]
            for token in (OBSERVER, OPERATOR):
                no = await http.delete("/api/sessions/1", headers=bearer(token))
                assert no.status_code == 403, no.text
            gone = await http.delete("/api/sessions/1", headers=bearer(EXPERIMENTER))
            assert gone.status_code == 200
            assert gone.json() == {"id": 1, "items": details["items"]}
            listed = (await http.get("/api/sessions", headers=bearer(OBSERVER))).json()
            assert [s["id"] for s in listed["sessions"]] == [2]
            for path in ("/api/sessions/1", "/api/sessions/1/export"):
                missing = await http.get(path, headers=bearer(OBSERVER))
                assert missing.status_code == 404 and missing.json() == {
                    "code": "unknown_session",
                    "detail": f"{database}: no session 1; `hri-console sessions list "
                    f"--database {database}` lists the sessions it holds",
                }
            again = await http.delete("/api/sessions/1", headers=bearer(EXPERIMENTER))
            assert again.status_code == 404
            # The recorder went on recording session 2 meanwhile.
            assert live.recorder.status().error is None

    asyncio.run(main())


@contextlib.asynccontextmanager
async def api_on(database: Path) -> AsyncIterator[httpx.AsyncClient]:
    """A console (no recorder) whose ``--database`` is ``database``, and a client of it."""
    app = create_app(settings(database=database), lambda: make_console().runtime)
    async with (
        serving_app(app) as port,
        httpx.AsyncClient(base_url=f"http://127.0.0.1:{port}", timeout=10) as http,
    ):
        yield http


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two ended sessions (only read here: copy before deleting)."""
    database = tmp_path_factory.mktemp("recorded") / "console.sqlite"
    record_two_sessions(database)
    return database


@pytest.mark.parametrize("fault", ["not SQLite", "newer schema", "missing"])
def test_a_database_that_cannot_be_read_is_a_409_naming_it(
    recorded: Path, tmp_path: Path, fault: str
) -> None:
    bad, words, code = {
        "not SQLite": (not_sqlite(tmp_path), "not an SQLite database", "not_a_database"),
        "newer schema": (newer_schema(recorded, tmp_path), "schema version 99", "newer_schema"),
        "missing": (tmp_path / "absent.sqlite", "no such database", "no_database"),
    }[fault]

    async def main() -> None:
        async with api_on(bad) as http:
            for method, path in (
                ("GET", "/api/sessions"),
                ("GET", "/api/sessions/1"),
                ("GET", "/api/sessions/1/export?format=csv"),
                ("DELETE", "/api/sessions/1"),
            ):
                reply = await http.request(method, path, headers=bearer(EXPERIMENTER))
                assert reply.status_code == 409, (method, path, reply.text)
                assert reply.json()["code"] == code
                assert reply.json()["detail"].startswith(f"{bad}: ") and words in reply.text

    asyncio.run(main())


def test_an_unknown_id_is_404_and_a_bad_id_or_format_422(recorded: Path) -> None:
    async def main() -> None:
        async with api_on(recorded) as http:
            for path in ("/api/sessions/99", "/api/sessions/99/export"):
                reply = await http.get(path, headers=bearer(OBSERVER))
                assert reply.status_code == 404 and "no session 99" in reply.json()["detail"]
            assert (await http.get("/api/sessions/0", headers=bearer(OBSERVER))).status_code == (
                422
            )
            xml = await http.get("/api/sessions/1/export?format=xml", headers=bearer(OBSERVER))
            assert xml.status_code == 422

    asyncio.run(main())


def test_a_download_name_keeps_only_safe_characters() -> None:
    def row(scene: str | None) -> SessionRow:
        return SessionRow(
            3, "ended", 0.0, 1.0, None, scene, 0, "teleop", "sim", "0.1.0", None, {}, {},
            0, None, None,
        )  # fmt: skip

    assert download_name(row("A"), "jsonl") == "session-3-A.jsonl"
    assert download_name(row(None), "csv") == "session-3.csv"
    nasty = download_name(row('x"; filename=evil.sh\r\n../../é'), "csv")
    assert nasty == "session-3-x___filename_evil_sh.csv"
    assert download_name(row("/../"), "mcap") == "session-3.mcap"


# -- schemathesis over /api/sessions on a real recording ------------------------------------
_APP = create_app(settings(), lambda: make_console().runtime)
schema = schemathesis.openapi.from_dict(_APP.openapi()).include(path_regex="^/api/sessions")


@pytest.fixture(scope="module")
def live_url(recorded: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A console reading a copy of the recording (the generated calls may delete)."""
    copy = copy_database(recorded, tmp_path_factory.mktemp("fuzzed") / "console.sqlite")
    app = create_app(
        settings(database=copy, auth_max_failures=1_000_000), lambda: make_console().runtime
    )
    with app_in_thread(app) as url:
        yield url


@schema.parametrize()
@hypothesis.settings(
    max_examples=15, deadline=None, suppress_health_check=list(hypothesis.HealthCheck)
)
def test_the_sessions_api_never_fails_and_answers_to_its_schema(case: Any, live_url: str) -> None:
    token = EXPERIMENTER if case.method == "DELETE" else OBSERVER
    case.call_and_validate(base_url=live_url, headers=bearer(token))
