"""Settings from the environment (prefix HRI_), tokens given or generated."""

from __future__ import annotations

import pydantic
import pytest

from server.errors import TokenError
from server.settings import Settings, is_loopback, resolve_tokens


def test_settings_come_from_hri_variables_and_keywords_win(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("HRI_HTTP_PORT", "9001")
    monkeypatch.setenv("HRI_OPERATOR_TOKEN", "op")
    monkeypatch.setenv("HRI_SPEED", "max")
    settings = Settings(mode="teleop")
    assert settings.http_port == 9001 and settings.operator_token == "op"
    assert settings.mode == "teleop" and settings.move_seconds == 0.0
    assert Settings(http_port=1234).http_port == 1234
    assert Settings(speed="2").move_seconds == 0.5


@pytest.mark.parametrize("speed", ["fast", "0", "-1"])
def test_a_bad_speed_is_refused_with_its_value(speed: str) -> None:
    with pytest.raises(pydantic.ValidationError, match=repr(speed).replace("'", "")):
        Settings(speed=speed)


def test_missing_tokens_are_generated_and_given_ones_kept() -> None:
    given = "op-secret-4f8a2c6e0b3d5f7a9c1e"
    tokens = resolve_tokens(Settings(operator_token=given))
    assert tokens.operator == given
    assert tokens.generated == ("observer", "experimenter")
    assert len({tokens.operator, tokens.observer, tokens.experimenter}) == 3
    assert tokens.role_of(given) == "operator"
    assert tokens.role_of(tokens.experimenter) == "experimenter"
    assert tokens.role_of("nope") is None and tokens.role_of(None) is None
    assert resolve_tokens(Settings()).observer != resolve_tokens(Settings()).observer


def test_shared_tokens_are_refused() -> None:
    with pytest.raises(TokenError, match="must differ"):
        resolve_tokens(Settings(operator_token="x", observer_token="x", experimenter_token="y"))


def test_loopback_hosts() -> None:
    assert is_loopback("127.0.0.1") and is_loopback("localhost") and is_loopback("::1")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.4")
