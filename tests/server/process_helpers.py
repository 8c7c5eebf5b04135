"""``hri-console serve`` in a process of its own, started and waited for by one helper."""

from __future__ import annotations

import contextlib
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
"""The project's root: where ``hri-console serve`` subprocesses run."""


def free_port() -> int:
    """A TCP port nobody listens on now."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@dataclass
class ServeProcess:
    """``hri-console serve`` running in a process of its own."""

    process: subprocess.Popen[str]
    printed: str
    """What it printed up to its ``ready`` line."""
    http_port: int


@contextlib.contextmanager
def serve_process(
    args: Sequence[str],
    env: Mapping[str, str],
    *,
    timeout: float = 60.0,
    drain: bool = False,
    autostart: bool = True,
) -> Iterator[ServeProcess]:
    """``hri-console serve ARGS`` (which name ``--http-port``) until it prints ``ready``;
    with ``drain`` its later output is read away so it never blocks on a full pipe. With
    ``autostart`` (the default) the first trial starts at once (``--autostart``): a test
    that is not about trials sees the robot go, as it did before trials waited for Start. On
    leaving, it is terminated (killed if it does not end) unless it has ended already.
    Without ``--database`` it records into a file of its own, removed afterwards (two
    consoles may not record into one file; the project's ``data/`` is the user's)."""
    scratch = None
    if autostart and "--autostart" not in args:
        args = [*args, "--autostart"]
    if "--database" not in args:
        scratch = tempfile.TemporaryDirectory(prefix="hri-serve-")
        args = [*args, "--database", str(Path(scratch.name) / "console.sqlite")]
    process = subprocess.Popen(
        [sys.executable, "-m", "server.cli", "serve", *args],
        cwd=ROOT,
        env=dict(env),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    assert process.stdout is not None
    try:
        printed = read_until_ready(process, timeout)
        if drain:
            threading.Thread(target=process.stdout.read, daemon=True).start()
        port = int(args[list(args).index("--http-port") + 1])
        yield ServeProcess(process, printed, port)
    finally:
        if process.poll() is None:
            process.terminate()
            try:
                process.wait(20)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(10)
        process.stdout.close()
        if scratch is not None:
            scratch.cleanup()


def read_until_ready(process: subprocess.Popen[str], timeout: float = 30.0) -> str:
    """What ``hri-console serve`` printed up to its ``ready`` line (failing, with it all,
    if the process ended or took longer than ``timeout`` seconds)."""
    assert process.stdout is not None
    lines: list[str] = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        if not line:
            break
        lines.append(line)
        if line.startswith("ready"):
            break
    assert lines and lines[-1].startswith("ready"), "".join(lines)
    return "".join(lines)


@contextlib.contextmanager
def app_in_thread(app: Any) -> Iterator[str]:
    """An ASGI ``app`` served by uvicorn in a thread of this process; yields its base URL
    once uvicorn has started (within 10 s), and stops it afterwards."""
    import uvicorn

    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 10
    while not server.started:
        assert time.monotonic() < deadline, "uvicorn did not start"
        time.sleep(0.01)
    port = server.servers[0].sockets[0].getsockname()[1]
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(10)
