"""The REST API under /api: status, config, mode, bridge switch, e-stop, scene; its auth;
and schemathesis over the whole OpenAPI document (no 5xx, responses match the schema)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

import httpx
import hypothesis
import pytest
import schemathesis

from server.api.app import create_app
from server.deliberation.decisions import Mode
from tests.server.console_helpers import (
    EXPERIMENTER,
    OBSERVER,
    OPERATOR,
    Console,
    make_console,
    settings,
)
from tests.server.process_helpers import app_in_thread


def _auth(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


@contextlib.contextmanager
def _serve_in_thread(console: Console, **overrides: Any) -> Iterator[str]:
    """The console served by uvicorn in a thread; yields its base URL."""
    with app_in_thread(create_app(settings(**overrides), lambda: console.runtime)) as url:
        yield url


@pytest.fixture
def console() -> Console:
    return make_console(mode=Mode.TELEOP)


@pytest.fixture
def api(console: Console) -> Iterator[httpx.Client]:
    with _serve_in_thread(console) as url, httpx.Client(base_url=url, timeout=10) as client:
        yield client


def test_status_config_and_schemas_need_a_token(api: httpx.Client) -> None:
    assert api.get("/api/status").status_code == 401
    assert api.get("/api/status", headers=_auth("wrong")).status_code == 401
    status = api.get("/api/status", headers=_auth(OBSERVER)).json()
    assert status["mode"] == "teleop" and status["scene"]["name"] == "course"
    assert status["driver"] == "sim" and status["estop"] is False
    config = api.get("/api/config", headers=_auth(OBSERVER)).json()
    assert config["weights"] == {"w_l": 1.0, "w_p": 1.0, "w_q": 1.0}
    assert config["deadman_ms"] == 500 and config["terrain"]
    schema = api.get("/api/ws-schema").json()
    assert {"client_to_server", "server_to_client"} <= schema.keys()
    assert api.get("/docs").status_code == 200
    assert "/api/mode" in api.get("/openapi.json").json()["paths"]


def test_mode_and_weights_are_the_experimenters(api: httpx.Client, console: Console) -> None:
    refused = api.put("/api/mode", json={"mode": "autonomous"}, headers=_auth(OPERATOR))
    assert refused.status_code == 403 and "experimenter" in refused.json()["detail"]
    done = api.put("/api/mode", json={"mode": "autonomous"}, headers=_auth(EXPERIMENTER))
    assert done.json() == {"mode": "autonomous"} and console.controller.mode is Mode.AUTONOMOUS
    assert api.get("/api/mode", headers=_auth(OBSERVER)).json() == {"mode": "autonomous"}
    bad = api.put("/api/mode", json={"mode": "flying"}, headers=_auth(EXPERIMENTER))
    assert bad.status_code == 422
    weights = {"w_l": 20, "w_p": 1, "w_q": 1}
    ok = api.put("/api/config/weights", json=weights, headers=_auth(EXPERIMENTER))
    assert ok.status_code == 200 and console.controller.weights.w_l == 20.0
    zero = api.put("/api/config/weights", json={**weights, "w_p": 0}, headers=_auth(EXPERIMENTER))
    assert zero.status_code == 422


def test_estop_from_anyone_reset_by_operators(api: httpx.Client) -> None:
    assert api.post("/api/estop", headers=_auth(OBSERVER)).json()["latched"] is True
    assert api.get("/api/status", headers=_auth(OBSERVER)).json()["estop"] is True
    assert api.post("/api/estop/reset", headers=_auth(OBSERVER)).status_code == 403
    assert api.post("/api/estop/reset", headers=_auth(OPERATOR)).json() == {
        "latched": False,
        "by": None,
    }


def test_scene_selection_and_reset_start_a_fresh_session(
    api: httpx.Client, console: Console
) -> None:
    scene = api.put("/api/scene", json={"scene": "B", "start": 1}, headers=_auth(EXPERIMENTER))
    assert scene.status_code == 200 and scene.json()["name"] == "B" and scene.json()["start"] == 1
    assert len(console.controllers) == 2 and console.controller.belief.width == 20
    bad_start = api.put("/api/scene", json={"scene": "A", "start": 99}, headers=_auth(EXPERIMENTER))
    assert bad_start.status_code == 404 and bad_start.json()["code"] == "bad_start"
    reset = api.post("/api/scene/reset", headers=_auth(EXPERIMENTER))
    assert reset.json()["name"] == "B" and len(console.controllers) == 3


def test_the_bridge_switch_names_an_unreachable_port_and_goes_back_to_sim(
    api: httpx.Client,
) -> None:
    missing = api.post(
        "/api/bridge",
        json={"robot": "/dev/no-such-robot?map=8x8&start=1,1,north"},
        headers=_auth(EXPERIMENTER),
    )
    assert missing.status_code == 404 and "/dev/no-such-robot" in missing.json()["detail"]
    no_map = api.post("/api/bridge", json={"robot": "/dev/ttyUSB0"}, headers=_auth(EXPERIMENTER))
    assert no_map.status_code == 404 and no_map.json()["code"] == "bad_robot_url"
    assert "map" in no_map.json()["detail"]
    back = api.post("/api/bridge", json={"robot": "sim://A"}, headers=_auth(EXPERIMENTER))
    assert back.json() == {"driver": "sim", "link": "connected"}
    observer = api.post("/api/bridge", json={"robot": "sim://A"}, headers=_auth(OBSERVER))
    assert observer.status_code == 403


# -- schemathesis ---------------------------------------------------------------------------
_SCHEMA_APP = create_app(settings(), lambda: make_console().runtime)
schema = schemathesis.openapi.from_dict(_SCHEMA_APP.openapi())


@pytest.fixture(scope="module")
def live_url() -> Iterator[str]:
    """One console for every generated call; schemathesis tries calls without the token on
    purpose, which must not hold its address back (tests/security has the limiter's tests)."""
    with _serve_in_thread(make_console(mode=Mode.TELEOP), auth_max_failures=1_000_000) as url:
        yield url


@schema.parametrize()
@hypothesis.settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=list(hypothesis.HealthCheck),
)
def test_the_rest_api_never_fails_and_answers_to_its_schema(case: Any, live_url: str) -> None:
    token = EXPERIMENTER if case.method != "GET" else OBSERVER
    case.call_and_validate(base_url=live_url, headers=_auth(token))
