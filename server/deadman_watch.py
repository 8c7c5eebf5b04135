"""The deadman's watch: a thread of its own, so that no traffic on the event loop delays a STOP.

Every ``tick`` seconds it asks the ``Deadman`` whether the driving client has been silent for
its timeout (or gone). If so it trips the deadman (disarms it) and calls ``halt`` at once,
from this thread: the driver's ``halt()`` puts a STOP on the wire (serial) or ends the move
(simulator) without waiting for the loop. Only then does it hand the news to the loop
(``on_trip``), which sends the acknowledged stop, counts and publishes; that may be late
under load, the robot is already standing.

The loop can be as busy as forty flooding clients make it: Python hands the interpreter to a
waiting thread every ``sys.getswitchinterval()`` (5 ms), so the watch runs within a tick and a
switch interval of the deadline.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
from collections.abc import Callable

from server.control import Client, Deadman

__all__ = ["DeadmanWatch"]

log = logging.getLogger(__name__)


class DeadmanWatch:
    """Watches ``deadman`` on its own thread; ``start()`` on the loop that ``on_trip`` needs."""

    def __init__(
        self,
        deadman: Deadman,
        *,
        halt: Callable[[], None],
        on_trip: Callable[[Client, float], None],
        tick: float = 0.01,
    ) -> None:
        self.deadman = deadman
        self.halt = halt
        self.on_trip = on_trip
        self.tick = tick
        self.trips = 0
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> None:
        """Start watching; ``on_trip`` will run on the calling thread's running loop."""
        self._loop = asyncio.get_running_loop()
        self._stopping.clear()
        self._thread = threading.Thread(target=self._run, name="deadman-watch", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop watching (returns within a tick)."""
        self._stopping.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=1.0)
        self._thread = None

    def check(self) -> bool:
        """One look: trip, halt and report if overdue; whether it tripped."""
        tripped = self.deadman.trip()
        if tripped is None:
            return False
        client, silence = tripped
        self.trips += 1
        try:
            self.halt()
        except Exception:  # the loop's acknowledged stop follows; never let the watch die
            log.exception("the deadman's halt failed; the loop's stop follows")
        loop = self._loop
        if loop is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):  # the loop closed since the check
                loop.call_soon_threadsafe(self.on_trip, client, silence)
        return True

    def _run(self) -> None:
        while not self._stopping.wait(self.tick):
            try:
                self.check()
            except Exception:
                log.exception("the deadman's watch failed a check; it goes on")
