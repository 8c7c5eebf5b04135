"""Work functions for the executor tests, importable by worker processes (and sent by value
to Ray's workers: ``ray.cloudpickle.register_pickle_by_value``)."""

from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path
from typing import Any

SLEEP_S = 60.0
"""How long a unit that waits to be killed waits: far longer than the tests take."""


def square(state: Any, unit: int) -> int:
    """``unit``², after the state's delay (seconds) for unit 0 (so it finishes last)."""
    if unit == 0:
        time.sleep(state)
    return unit * unit


def refuse_three(state: Any, unit: int) -> int:
    if unit == 3:
        raise ValueError(f"unit {unit} is refused")
    return unit


def offset(state: Any, unit: int) -> int:
    return state + unit


def add_ten(context: Any) -> Any:
    return context + 10


def broken_setup(context: Any) -> Any:
    raise RuntimeError("no scenes here")


def waits_to_be_killed(directory: str, unit: str) -> str:
    """Units named ``ok-…`` return at once. ``once-…`` writes its process id to
    ``directory/<unit>.<attempt>.pid`` and waits to be killed on its first attempt,
    returns on the second; ``always-…`` waits to be killed on every attempt."""
    if unit.startswith("ok"):
        return f"{unit} done"
    folder = Path(directory)
    attempt = len(list(folder.glob(f"{unit}.*.pid"))) + 1
    if unit.startswith("once") and attempt > 1:
        return f"{unit} done on attempt {attempt}"
    pid_file = folder / f"{unit}.{attempt}.pid"
    pid_file.with_suffix(".tmp").write_text(str(os.getpid()))
    pid_file.with_suffix(".tmp").rename(pid_file)
    time.sleep(SLEEP_S)
    return f"{unit} was not killed"


class Killer:
    """Kills (SIGKILL) every process that writes a pid file into ``directory``, once each,
    from a thread of the test: a worker dying mid-unit as an out-of-memory kill would."""

    def __init__(self, directory: Path) -> None:
        import threading

        self.directory = directory
        self.killed: list[str] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True)

    def __enter__(self) -> Killer:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()

    def _watch(self) -> None:
        import signal

        while not self._stop.wait(0.02):
            for pid_file in sorted(self.directory.glob("*.pid")):
                if pid_file.name in self.killed:
                    continue
                self.killed.append(pid_file.name)
                with contextlib.suppress(ProcessLookupError):
                    os.kill(int(pid_file.read_text()), signal.SIGKILL)


def which_side() -> dict[str, str]:
    """Stands in for the versions probe: ``HRI_TEST_SIDE`` is set in the test process
    after Ray started, so Ray's workers do not have it."""
    return {"side": os.environ.get("HRI_TEST_SIDE", "a Ray worker")}
