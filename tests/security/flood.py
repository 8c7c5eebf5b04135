"""A crowd of flooding observers, run as its own process (the attacker is not the server):

    python -m tests.security.flood PORT TOKEN COUNT RATE [MESSAGE]

opens COUNT connections to ``ws://127.0.0.1:PORT/ws/observer?token=TOKEN``, prints
``flooding N`` once N of them are open, then sends RATE messages a second on each (``ping``
unless MESSAGE, a JSON text, says otherwise) and reads whatever comes back. A connection the
console closes comes back 50 ms later, as an attacker's would. On SIGTERM it prints
``sent S refused R closed C``; it ends by itself when the process that started it ends.
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
import sys
import time

import websockets


class Crowd:
    def __init__(self, url: str, rate: float, message: str) -> None:
        self.url = url
        self.rate = rate
        self.message = message
        self.opened = 0
        self.sent = 0
        self.refused = 0
        self.closed = 0

    async def one(self) -> None:
        while True:
            try:
                async with websockets.connect(self.url, max_size=None, max_queue=None) as ws:
                    self.opened += 1
                    await self._flood(ws)
            except (websockets.ConnectionClosed, websockets.InvalidStatus, OSError):
                self.closed += 1
            await asyncio.sleep(0.05)

    async def _flood(self, ws: websockets.ClientConnection) -> None:
        async def read() -> None:
            async for frame in ws:
                if isinstance(frame, str) and '"rate_limited"' in frame:
                    self.refused += 1

        reader = asyncio.create_task(read())
        period = 1.0 / self.rate
        next_at = time.monotonic()
        try:
            while True:
                await ws.send(self.message)
                self.sent += 1
                next_at = max(next_at + period, time.monotonic() - 1.0)
                await asyncio.sleep(max(0.0, next_at - time.monotonic()))
        finally:
            reader.cancel()


async def _orphaned(stop: asyncio.Event) -> None:
    """End with the test that started it, even if it was killed."""
    parent = os.getppid()
    while os.getppid() == parent:
        await asyncio.sleep(0.5)
    stop.set()


async def main(port: int, token: str, count: int, rate: float, message: str) -> None:
    crowd = Crowd(f"ws://127.0.0.1:{port}/ws/observer?token={token}", rate, message)
    stop = asyncio.Event()
    asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, stop.set)
    tasks = [asyncio.create_task(crowd.one()) for _ in range(count)]
    tasks.append(asyncio.create_task(_orphaned(stop)))
    while crowd.opened < count:
        await asyncio.sleep(0.01)
    print(f"flooding {crowd.opened}", flush=True)
    await stop.wait()
    for task in tasks:
        task.cancel()
    await asyncio.gather(*tasks, return_exceptions=True)
    print(f"sent {crowd.sent} refused {crowd.refused} closed {crowd.closed}", flush=True)


if __name__ == "__main__":
    port, token, count, rate = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4]
    text = sys.argv[5] if len(sys.argv) > 5 else json.dumps({"type": "ping"})
    asyncio.run(main(int(port), token, int(count), float(rate), text))
