"""``CommandPort``: how a viser GUI callback reaches the runtime.

viser calls its callbacks on its own threads; the runtime lives on uvicorn's asyncio loop.
Every command is the runtime's own coroutine (``take_control``, ``teleop``, ``answer`` …),
run on that loop with ``run_coroutine_threadsafe``: the GUI passes through the same control
authority, e-stop latch and deadman as a WebSocket client, and gets the same refusals
(``ConsoleError``), which the port turns into a notification for the one client that asked.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import logging
from collections.abc import Callable, Coroutine
from typing import Any, TypeVar

from server.errors import ConsoleError
from server.runtime import Runtime

__all__ = ["CommandPort"]

log = logging.getLogger(__name__)
T = TypeVar("T")

COMMAND_TIMEOUT_S = 5.0
_TITLES = {"confirm_obstacle": "Blocked ahead", "obstacle_ahead": "Blocked ahead"}
"""Refusals shown under their own title rather than "<command> refused"."""


class CommandPort:
    """Runs runtime commands from viser threads; ``refused`` hears each refusal."""

    def __init__(self, runtime: Runtime, loop: asyncio.AbstractEventLoop) -> None:
        self.runtime = runtime
        self.loop = loop

    def call(self, make: Callable[[], Coroutine[Any, Any, T]]) -> T:
        """Run ``make()`` on the runtime's loop and wait for its result (raises its error)."""
        future = asyncio.run_coroutine_threadsafe(make(), self.loop)
        return future.result(COMMAND_TIMEOUT_S)

    def run(
        self,
        what: str,
        make: Callable[[], Coroutine[Any, Any, Any]],
        refused: Callable[[str, str], None],
    ) -> bool:
        """Run a command; on a refusal call ``refused(title, detail)``. Returns success."""
        try:
            self.call(make)
        except ConsoleError as error:
            refused(_TITLES.get(error.code, f"{what} refused"), str(error))
            return False
        except ValueError as error:
            refused(f"{what} refused", str(error))
            return False
        except (concurrent.futures.TimeoutError, RuntimeError) as error:
            log.warning("console command %s failed: %r", what, error)
            refused(f"{what} failed", f"the console did not answer: {error!r}")
            return False
        return True

    def submit(self, make: Callable[[], Coroutine[Any, Any, Any]]) -> None:
        """Run ``make()`` on the loop without waiting (disconnects, from any thread)."""
        if self.loop.is_closed():
            return
        asyncio.run_coroutine_threadsafe(make(), self.loop)
