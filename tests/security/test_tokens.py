"""Tokens given in the environment: a weak one is refused at start (``--insecure-tokens``
lets it run, with a warning), and none of them is printed; generated ones still are."""

from __future__ import annotations

import re
import subprocess

import httpx
import pytest

from server.errors import TokenError
from server.settings import MIN_TOKEN_BITS, Settings, resolve_tokens, token_bits
from tests.security.token_helpers import ROOT, serve_command, serve_env, served

STRONG = {
    "HRI_OPERATOR_TOKEN": "Wd9v3kXq7LmZ2pRt8sYb4nHc",
    "HRI_OBSERVER_TOKEN": "e0b41c7a9f2d6e8a3c5b1d7f9a0e2c4b",
}


@pytest.mark.parametrize(
    ("token", "strong"),
    [
        ("abc", False),
        ("operator-secret", False),
        ("a" * 64, False),
        ("0123456789" * 3, False),  # 30 digits: 100 bits
        ("e0b41c7a9f2d6e8a3c5b1d7f9a0e2c4b", True),  # openssl rand -hex 16
        ("Wd9v3kXq7LmZ2pRt8sYb4nHc", True),  # secrets.token_urlsafe(18)
    ],
)
def test_token_strength_is_judged_by_length_and_alphabet(token: str, strong: bool) -> None:
    assert (token_bits(token) >= MIN_TOKEN_BITS) is strong


def test_a_short_token_is_refused_naming_the_variable_and_what_to_do() -> None:
    with pytest.raises(TokenError) as caught:
        resolve_tokens(Settings(operator_token="abc"))
    message = str(caught.value)
    assert "HRI_OPERATOR_TOKEN" in message and "128 bits" in message
    assert "secrets.token_urlsafe" in message and "--insecure-tokens" in message
    weak = resolve_tokens(Settings(operator_token="abc", insecure_tokens=True))
    assert weak.operator == "abc" and weak.weak == ("operator",)


def test_serve_refuses_a_short_token_before_it_binds() -> None:
    done = subprocess.run(
        serve_command("--host", "0.0.0.0"),
        cwd=ROOT,
        env=serve_env(HRI_OPERATOR_TOKEN="abc"),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2, done.stdout + done.stderr
    assert "HRI_OPERATOR_TOKEN" in done.stderr and "--insecure-tokens" in done.stderr
    assert "ready" not in done.stdout


def test_insecure_tokens_lets_a_short_token_run_with_a_warning() -> None:
    env = serve_env(HRI_OPERATOR_TOKEN="abc")
    with served(serve_command("--insecure-tokens"), env) as (text, port):
        assert "warning:" in text and "--insecure-tokens" in text and "operator" in text
        status = httpx.get(
            f"http://127.0.0.1:{port}/api/status", headers={"Authorization": "Bearer abc"}
        )
        assert status.status_code == 200


def test_serve_prints_generated_tokens_but_never_one_from_the_environment() -> None:
    with served(serve_command(), serve_env(**STRONG)) as (text, port):
        for token in STRONG.values():
            assert token not in text
        assert "/ws/operator?token=$HRI_OPERATOR_TOKEN" in text
        # The experimenter's token was generated: it is printed, and it works.
        found = re.search(r"experimenter\s+ws://\S+\?token=(\S+)", text)
        assert found, text
        status = httpx.get(
            f"http://127.0.0.1:{port}/api/status",
            headers={"Authorization": f"Bearer {found.group(1)}"},
        )
        assert status.status_code == 200
        assert "generated for: experimenter" in text
