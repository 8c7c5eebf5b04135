"""A real ``hri-console serve`` in a subprocess of its own, for scripts that drive the
console from outside (``hri_web.tour``): free ports, fresh tokens, a scratch recording."""

from __future__ import annotations

import contextlib
import os
import secrets
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx

from hri_web.access import console_url

__all__ = ["ROLES", "ROOT", "Serving", "serving", "wait_until"]

ROOT = Path(__file__).resolve().parents[1]
ROLES = ("operator", "observer", "experimenter")


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@dataclass
class Serving:
    """A ``serve`` subprocess: its ports and the tokens it was given."""

    http_port: int
    viser_port: int
    tokens: dict[str, str]
    process: subprocess.Popen[str]

    def console(self, role: str = "operator") -> str:
        """The 3-D console's link for ``role``."""
        return console_url("127.0.0.1", self.viser_port, self.tokens[role])

    def page(self, path: str) -> str:
        """A page of the HTTP port."""
        return f"http://127.0.0.1:{self.http_port}{path}"

    def status(self) -> dict[str, Any]:
        """``GET /api/status`` as the experimenter."""
        reply = httpx.get(
            self.page("/api/status"),
            headers={"Authorization": f"Bearer {self.tokens['experimenter']}"},
            timeout=30,
        )
        reply.raise_for_status()
        data: dict[str, Any] = reply.json()
        return data


@contextlib.contextmanager
def serving(
    robot: str = "sim://A?speed=4", extra: Sequence[str] = (), *, ready_s: float = 120.0
) -> Iterator[Serving]:
    """``hri-console serve --robot ROBOT`` (semi_auto, waiting for Start) on free ports with
    fresh tokens and a scratch recording, until it printed ``ready``; stopped on leaving."""
    tokens = {role: secrets.token_urlsafe(24) for role in ROLES}
    env = {**os.environ, **{f"HRI_{role.upper()}_TOKEN": t for role, t in tokens.items()}}
    http_port, viser_port = _free_port(), _free_port()
    with tempfile.TemporaryDirectory(prefix="hri-tour-") as scratch:
        args = [
            *(sys.executable, "-m", "server.cli", "serve", "--robot", robot),
            *("--http-port", str(http_port), "--viser-port", str(viser_port)),
            *("--database", str(Path(scratch) / "tour.sqlite")),
            *extra,
        ]
        log = open(Path(scratch) / "serve.log", "w+", encoding="utf-8")  # noqa: SIM115
        process = subprocess.Popen(
            args, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT, text=True
        )
        try:
            deadline = time.monotonic() + ready_s
            while "ready" not in Path(log.name).read_text(encoding="utf-8"):
                if process.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(
                        "hri-console serve did not get ready:\n"
                        + Path(log.name).read_text(encoding="utf-8")[-2000:]
                    )
                time.sleep(0.1)
            yield Serving(http_port, viser_port, tokens, process)
        finally:
            process.terminate()
            try:
                process.wait(20)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
            log.close()


def wait_until(what: str, check: Callable[[], Any], timeout_s: float) -> Any:
    """Poll ``check()`` until it is true; fail naming ``what`` (and the last answer)."""
    deadline = time.monotonic() + timeout_s
    last = None
    while time.monotonic() < deadline:
        last = check()
        if last:
            return last
        time.sleep(0.1)
    raise AssertionError(f"{what}: not within {timeout_s} s (last: {last!r})")
