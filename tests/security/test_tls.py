"""TLS: ``--tls-cert/--tls-key`` serve HTTPS and WSS on the FastAPI port and the viser
console's (a self-signed certificate made here with the openssl CLI), the printed URLs say
so, and the pages' cookie is ``Secure``. The files are checked at start: both or neither,
and each must exist."""

from __future__ import annotations

import asyncio
import re
import shutil
import ssl
import subprocess
from pathlib import Path

import httpx
import pydantic
import pytest
import viser
import websockets
from websockets.typing import Subprotocol

from server.settings import Settings
from tests.security.test_tokens import STRONG
from tests.security.token_helpers import serve_command, serve_env, served

OPERATOR = STRONG["HRI_OPERATOR_TOKEN"]


@pytest.fixture(scope="module")
def certificate(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A self-signed certificate for 127.0.0.1 and its key."""
    if shutil.which("openssl") is None:
        pytest.skip("the openssl command is needed to make a test certificate")
    folder = tmp_path_factory.mktemp("tls")
    cert, key = folder / "cert.pem", folder / "key.pem"
    subprocess.run(
        [
            *("openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1"),
            *("-keyout", str(key), "-out", str(cert), "-subj", "/CN=127.0.0.1"),
            *("-addext", "subjectAltName=IP:127.0.0.1"),
        ],
        check=True,
        capture_output=True,
    )
    return cert, key


def test_tls_needs_both_files_and_real_ones(certificate: tuple[Path, Path]) -> None:
    cert, key = certificate
    assert Settings(tls_cert=cert, tls_key=key).tls
    with pytest.raises(pydantic.ValidationError, match="--tls-key"):
        Settings(tls_cert=cert)
    with pytest.raises(pydantic.ValidationError, match=r"missing\.pem"):
        Settings(tls_cert=cert, tls_key=cert.parent / "missing.pem")


def test_serve_speaks_https_and_wss_with_a_certificate(certificate: tuple[Path, Path]) -> None:
    cert, key = certificate
    trust = ssl.create_default_context(cafile=str(cert))
    command = serve_command("--tls-cert", str(cert), "--tls-key", str(key))
    with served(command, serve_env(**STRONG)) as (text, port):
        assert f"https://127.0.0.1:{port}/docs" in text
        assert f"wss://127.0.0.1:{port}/ws/operator?token=" in text
        assert f"https://127.0.0.1:{port}/teleop?token=" in text
        base = f"https://127.0.0.1:{port}"
        with httpx.Client(base_url=base, verify=trust, timeout=10) as client:
            status = client.get("/api/status", headers={"Authorization": f"Bearer {OPERATOR}"})
            assert status.status_code == 200
            login = client.get(f"/?token={OPERATOR}", follow_redirects=False)
            assert login.status_code == 303 and "Secure" in login.headers["set-cookie"]
        with pytest.raises(httpx.HTTPError):  # no plain HTTP on that port
            httpx.get(f"http://127.0.0.1:{port}/api/status", timeout=5)

        async def handshake() -> str:
            url = f"wss://127.0.0.1:{port}/ws/operator?token={OPERATOR}"
            async with websockets.connect(url, ssl=trust) as connection:
                return str(await connection.recv())

        assert '"welcome"' in asyncio.run(handshake())

        # The viser console's port speaks TLS too, and its login sets a Secure cookie.
        found = re.search(r"console\s+https://127\.0\.0\.1:(\d+)/\?token=", text)
        assert found, text
        viser_port = int(found.group(1))
        with httpx.Client(verify=trust, timeout=10) as client:
            login = client.get(f"https://127.0.0.1:{viser_port}/?token={OPERATOR}")
            assert login.status_code == 303 and "Secure" in login.headers["set-cookie"]
        with pytest.raises(httpx.HTTPError):
            httpx.get(f"http://127.0.0.1:{viser_port}/", timeout=5)

        async def viser_handshake() -> bytes:
            url = f"wss://127.0.0.1:{viser_port}/?token={OPERATOR}"
            protocol = Subprotocol(f"viser-v{viser.__version__}")
            async with websockets.connect(url, ssl=trust, subprotocols=[protocol]) as viser_ws:
                return bytes(await viser_ws.recv())

        assert asyncio.run(viser_handshake())  # viser's first message, through TLS
