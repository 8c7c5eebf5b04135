"""Where a batch of work units runs (issue 17): ``LocalExecutor``, worker processes on this
machine (the default, nothing to install), or ``RayExecutor``, the tasks of a Ray cluster
(``pip install 'usar-hri-console[cluster]'``).

A batch is a ``work(state, unit)`` function, a ``context`` shipped once to every worker
(``setup(context)`` turns it into the worker's ``state``, once per worker) and the units,
small picklable values: a run of the evaluation protocol, a seed of training. Every unit's
outcome is handed to ``on_outcome`` as soon as it is known, in finishing order, so that a
caller can show progress and keep a partial result; ``run`` returns the outcomes in the
units' order. A unit's result depends on the unit and the context only (the seeds derive
from the unit), so the same batch gives the same results on either executor.

Failures: an exception raised by ``work`` is the unit's result, reported at once (the unit
is deterministic: running it again would raise again). A worker that dies while it holds
a unit (killed, out of memory, its node lost) costs the unit an attempt: it runs again, up
to ``retries`` more times (1), and is then reported failed with what happened to the
worker. The batch always finishes. An exception raised by ``on_outcome`` (or Ctrl-C) ends
the batch: the workers are stopped, queued units dropped.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import signal
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from typing import Any, Generic, Protocol, TypeVar

from server.lab.errors import LabError

__all__ = [
    "EXECUTORS",
    "Executor",
    "ExecutorError",
    "LocalExecutor",
    "Outcome",
    "make_executor",
]

U = TypeVar("U")
R = TypeVar("R")

EXECUTORS = ("local", "ray")
"""The executors by name (``--executor``)."""


class ExecutorError(LabError):
    """An executor could not run the batch at all (Ray missing, no cluster at the address,
    workers that cannot import the console)."""


@dataclass(frozen=True, slots=True)
class Outcome(Generic[U, R]):
    """What became of one unit: its ``result``, or the ``error`` of its last attempt (and the
    exception, where it came back); ``attempts`` counts the workers it took, ``seconds`` and
    ``cpu_seconds`` the wall-clock and CPU time its last attempt spent inside the worker."""

    index: int
    unit: U
    result: R | None = None
    error: str | None = None
    attempts: int = 1
    seconds: float = 0.0
    cpu_seconds: float = 0.0
    exception: BaseException | None = field(default=None, compare=False, repr=False)

    @property
    def ok(self) -> bool:
        """Whether the unit gave a result."""
        return self.error is None


Work = Callable[[Any, Any], Any]
Setup = Callable[[Any], Any]
OnOutcome = Callable[[Outcome[Any, Any]], None]


class Executor(Protocol):
    """Runs a batch of units; see the module's docstring."""

    name: str
    retries: int

    def run(
        self,
        work: Work,
        units: Sequence[Any],
        *,
        context: Any = None,
        setup: Setup | None = None,
        on_outcome: OnOutcome | None = None,
    ) -> list[Outcome[Any, Any]]: ...

    def describe(self) -> str:
        """Where the units run, in a few words (``"4 local processes"``)."""
        ...


def _identity(context: Any) -> Any:
    return context


def _error_text(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def _died(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return f"its worker process died ({name})"
    return f"its worker process died (exit code {exitcode})"


class _Books:
    """The outcomes so far, the units' attempts, and what to do after a death."""

    def __init__(self, units: Sequence[Any], retries: int, on_outcome: OnOutcome | None):
        self.units = units
        self.retries = retries
        self.on_outcome = on_outcome
        self.outcomes: dict[int, Outcome[Any, Any]] = {}
        self.attempts = [0] * len(units)

    def finish(self, outcome: Outcome[Any, Any]) -> None:
        self.outcomes[outcome.index] = outcome
        if self.on_outcome is not None:
            self.on_outcome(outcome)

    def done(self, index: int, ok: bool, value: Any, times: tuple[float, float]) -> None:
        unit, attempts = self.units[index], self.attempts[index]
        if ok:
            self.finish(Outcome(index, unit, value, None, attempts, *times))
        else:
            text, exc = value
            self.finish(Outcome(index, unit, None, text, attempts, *times, exc))

    def lost(self, index: int, why: str) -> bool:
        """The unit's worker died: ``True`` when it should run again."""
        if self.attempts[index] <= self.retries:
            return True
        text = f"{why}, on each of its {self.attempts[index]} attempts"
        self.finish(Outcome(index, self.units[index], None, text, self.attempts[index]))
        return False

    def ordered(self) -> list[Outcome[Any, Any]]:
        return [self.outcomes[i] for i in range(len(self.units))]


def _clocks() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def _since(clocks: tuple[float, float]) -> tuple[float, float]:
    """Wall-clock and CPU seconds since ``clocks``."""
    wall, cpu = _clocks()
    return wall - clocks[0], cpu - clocks[1]


def _portable(exc: BaseException) -> tuple[str, BaseException | None]:
    """The exception's text, and the exception itself when it survives pickling."""
    import pickle

    text = _error_text(exc)
    try:
        pickle.loads(pickle.dumps(exc))
    except Exception:
        return text, None
    return text, exc


def _local_worker(conn: Connection, work: Work, setup: Setup, context: Any) -> None:
    """A worker process: ``setup`` once, then one unit at a time until told to stop."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    failed: BaseException | None = None
    try:
        state = setup(context)
    except Exception as exc:
        failed = exc  # every unit reports it
    while (message := conn.recv()) is not None:
        index, unit = message
        clocks = _clocks()
        try:
            if failed is not None:
                raise failed
            result = work(state, unit)
            conn.send((index, True, result, _since(clocks)))
        except Exception as exc:
            conn.send((index, False, _portable(exc), _since(clocks)))


@dataclass
class _Slot:
    process: Any
    conn: Connection
    unit: int | None = None


class LocalExecutor:
    """``workers`` processes on this machine (spawned, not forked: the caller may hold
    threads), each given the context once and one unit at a time, so that the unit a dead
    worker held is known."""

    name = "local"

    def __init__(self, workers: int = 1, *, retries: int = 1) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers = {workers!r}: must be a whole number, at least 1")
        if retries < 0:
            raise ValueError(f"retries = {retries!r}: must be at least 0")
        self.workers = workers
        self.retries = retries

    def describe(self) -> str:
        return f"{self.workers} local process" + ("es" if self.workers > 1 else "")

    def run(
        self,
        work: Work,
        units: Sequence[Any],
        *,
        context: Any = None,
        setup: Setup | None = None,
        on_outcome: OnOutcome | None = None,
    ) -> list[Outcome[Any, Any]]:
        books = _Books(units, self.retries, on_outcome)
        queue = deque(range(len(units)))
        slots: list[_Slot] = []
        mp = multiprocessing.get_context("spawn")
        try:
            while queue or any(s.unit is not None for s in slots):
                while queue and len(slots) < min(self.workers, len(queue) + _busy(slots)):
                    parent, child = mp.Pipe()
                    process = mp.Process(
                        target=_local_worker,
                        args=(child, work, setup or _identity, context),
                        daemon=True,
                    )
                    process.start()
                    child.close()
                    slots.append(_Slot(process, parent))
                for slot in slots:
                    if slot.unit is None and queue:
                        slot.unit = queue.popleft()
                        books.attempts[slot.unit] += 1
                        with contextlib.suppress(OSError):  # dead: its sentinel says so below
                            slot.conn.send((slot.unit, units[slot.unit]))
                ready = set(wait([s.conn for s in slots] + [s.process.sentinel for s in slots]))
                for slot in list(slots):
                    if slot.conn not in ready and slot.process.sentinel not in ready:
                        continue
                    if self._receive(slot, books):
                        continue
                    slots.remove(slot)  # dead: its unit runs again or has failed
                    slot.process.join()
                    held, slot.unit = slot.unit, None
                    if held is not None and books.lost(held, _died(slot.process.exitcode)):
                        queue.appendleft(held)
        finally:
            _stop(slots)
        return books.ordered()

    @staticmethod
    def _receive(slot: _Slot, books: _Books) -> bool:
        """Read the slot's reply, if any; ``False`` when its worker is dead."""
        try:
            if not slot.conn.poll():
                return slot.process.is_alive()
            index, ok, value, times = slot.conn.recv()
        except (EOFError, OSError):
            return False
        slot.unit = None
        books.done(index, ok, value, times)
        return True


def _busy(slots: list[_Slot]) -> int:
    return sum(1 for s in slots if s.unit is not None)


def _stop(slots: list[_Slot]) -> None:
    for slot in slots:
        with contextlib.suppress(OSError):
            slot.conn.send(None)
    deadline = time.monotonic() + 2.0
    for slot in slots:
        if slot.unit is not None:
            slot.process.terminate()  # mid-unit: do not wait for it
        slot.process.join(max(0.0, deadline - time.monotonic()))
        if slot.process.is_alive():
            slot.process.kill()
            slot.process.join()
        slot.conn.close()


def make_executor(
    name: str, *, workers: int | None = None, address: str | None = None, retries: int = 1
) -> Executor:
    """The executor called ``name`` (``EXECUTORS``). ``workers``: processes of ``local``
    (default 1), the most units in flight at once on ``ray`` (default: the cluster's
    CPUs). ``address``: the Ray cluster (``auto``, ``ray://host:10001``; default: a
    cluster already joined, else a new local one). ``ValueError`` names a bad choice."""
    if name == "local":
        if address is not None:
            raise ValueError("--ray-address is for --executor ray; the local executor has none")
        return LocalExecutor(1 if workers is None else workers, retries=retries)
    if name == "ray":
        from server.lab.executor_ray import RayExecutor

        return RayExecutor(address=address, workers=workers, retries=retries)
    raise ValueError(f"--executor {name!r}: expected one of {', '.join(EXECUTORS)}")
