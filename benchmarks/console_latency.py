"""How fast the console answers its operator while ten observers watch.

One operator sends a teleop step at 10 Hz to ``hri-console serve`` (simulator at full speed,
scene A); ten observers read everything. Figures: command → ``state`` round trip (the first
``state`` whose ``last_command_id`` is the command's) p50/p99, ``state`` updates per second
at every observer and their lag (the state's server time to its arrival; one machine, one
monotonic clock), and the server's CPU. Baseline measured in the same run: a bare
``websockets`` echo server, one client sending at 10 Hz, round trip p50/p99. Targets:
p99 ≤ 3 × the echo's p99 + 5 ms; every observer ≥ 20 states/s with no growing lag.

    python benchmarks/console_latency.py [--seconds 30] [--observers 10] [--json PATH]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import statistics
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import websockets

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import report

ROOT = Path(__file__).resolve().parents[1]
TOKENS = {"operator": "bench-op", "observer": "bench-obs", "experimenter": "bench-exp"}
ECHO_SERVER = textwrap.dedent(
    """
    import asyncio, sys, websockets
    async def echo(ws):
        async for message in ws:
            await ws.send(message)
    async def main():
        async with websockets.serve(echo, "127.0.0.1", int(sys.argv[1])):
            print("ready", flush=True)
            await asyncio.Future()
    asyncio.run(main())
    """
)


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def cpu_seconds(pid: int) -> float:
    """User + system CPU of a process so far (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def start(command: list[str], env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    process = subprocess.Popen(
        command, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    assert process.stdout is not None
    for line in process.stdout:
        if line.startswith("ready"):
            return process
    raise RuntimeError(f"{command[0]} did not start: {process.stdout.read()}")


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))] if ordered else float("nan")


async def echo_round_trips(port: int, seconds: float) -> list[float]:
    trips: list[float] = []
    async with websockets.connect(f"ws://127.0.0.1:{port}") as ws:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            sent = time.monotonic()
            await ws.send(json.dumps({"type": "teleop", "action": "rotate_left", "id": 1}))
            await ws.recv()
            trips.append(time.monotonic() - sent)
            await asyncio.sleep(max(0.0, 0.1 - (time.monotonic() - sent)))
    return trips


async def observe(port: int, seconds: float, results: list[dict[str, Any]]) -> None:
    url = f"ws://127.0.0.1:{port}/ws/observer?token={TOKENS['observer']}"
    lags: list[tuple[float, float]] = []
    async with websockets.connect(url, max_queue=None) as ws:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            try:
                text = await asyncio.wait_for(ws.recv(), left)
            except TimeoutError:
                break
            if '"type":"state"' in text[:20]:
                now = time.monotonic()
                lags.append((now, now - json.loads(text)["time"]))
    third = max(1, len(lags) // 3)
    results.append(
        {
            "states_per_s": len(lags) / seconds,
            "lag_first_ms": 1000 * statistics.mean(lag for _, lag in lags[:third]),
            "lag_last_ms": 1000 * statistics.mean(lag for _, lag in lags[-third:]),
        }
    )


async def operate(port: int, seconds: float) -> list[float]:
    url = f"ws://127.0.0.1:{port}/ws/operator?token={TOKENS['operator']}"
    trips: list[float] = []
    async with websockets.connect(url, max_queue=None) as ws:
        await ws.send(json.dumps({"type": "take_control", "id": 0}))
        sent: dict[int, float] = {}
        next_id = 1

        async def reader() -> None:
            async for text in ws:
                if '"type":"state"' in text[:20]:
                    command = json.loads(text)["last_command_id"]
                    if command in sent:
                        trips.append(time.monotonic() - sent.pop(command))

        task = asyncio.create_task(reader())
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            action = "rotate_left" if next_id % 2 else "rotate_right"
            sent[next_id] = time.monotonic()
            await ws.send(json.dumps({"type": "teleop", "action": action, "id": next_id}))
            next_id += 1
            await asyncio.sleep(0.1)
        await asyncio.sleep(0.3)
        await ws.send(json.dumps({"type": "teleop", "action": "stop", "id": next_id}))
        task.cancel()
    return trips


async def measure_console(port: int, seconds: float, observers: int) -> dict[str, Any]:
    results: list[dict[str, Any]] = []
    watching = [asyncio.create_task(observe(port, seconds, results)) for _ in range(observers)]
    await asyncio.sleep(0.2)
    trips = await operate(port, seconds - 0.5)
    await asyncio.gather(*watching)
    return {"trips": trips, "observers": results}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--seconds",
        type=float,
        default=30.0,
        help="time per measurement (30 s: ~290 commands, so p99 is not one outlier)",
    )
    parser.add_argument("--observers", type=int, default=10, help="observer connections")
    parser.add_argument("--json", metavar="PATH", help="write the results as JSON")
    args = parser.parse_args()

    echo_port = free_port()
    echo = start([sys.executable, "-c", ECHO_SERVER, str(echo_port)])
    try:
        echo_trips = asyncio.run(echo_round_trips(echo_port, args.seconds))
    finally:
        echo.terminate()
        echo.wait(10)

    port = free_port()
    env = {**os.environ, **{f"HRI_{role.upper()}_TOKEN": t for role, t in TOKENS.items()}}
    serve = [sys.executable, "-m", "server.cli", "serve", "--http-port", str(port)]
    serve += ["--viser-port", str(free_port()), "--speed", "max", "--mode", "teleop"]
    console = start(serve, env)
    try:
        cpu_before, wall_before = cpu_seconds(console.pid), time.monotonic()
        measured = asyncio.run(measure_console(port, args.seconds, args.observers))
        cpu = (cpu_seconds(console.pid) - cpu_before) / (time.monotonic() - wall_before)
    finally:
        console.send_signal(2)
        console.wait(20)

    trips = [1000 * t for t in measured["trips"]]
    echo_ms = [1000 * t for t in echo_trips]
    p50, p99 = percentile(trips, 0.5), percentile(trips, 0.99)
    echo_p50, echo_p99 = percentile(echo_ms, 0.5), percentile(echo_ms, 0.99)
    target_p99 = 3 * echo_p99 + 5
    rates = [o["states_per_s"] for o in measured["observers"]]
    growth = [o["lag_last_ms"] - o["lag_first_ms"] for o in measured["observers"]]
    rows = [
        ("command → state p50", p50, "ms", f"echo p50 {echo_p50:.2f} ms"),
        ("command → state p99", p99, "ms", f"≤ {target_p99:.1f} (3 × echo p99 + 5)"),
        ("commands measured", len(trips), "", "10 Hz"),
        ("slowest observer", min(rates), "states/s", "≥ 20"),
        ("observers", len(rates), "", f"{args.observers} connected"),
        ("worst lag growth", max(growth), "ms", "first → last third, ≈ 0"),
        ("server CPU", 100 * cpu, "% of a core", ""),
    ]
    figures = {
        "round_trip_p50_ms": p50,
        "round_trip_p99_ms": p99,
        "commands": len(trips),
        "observer_states_per_s": rates,
        "observer_lag_growth_ms": growth,
        "server_cpu_fraction": cpu,
        "targets": {"p99_ms": target_p99, "states_per_s": 20},
    }
    baseline = {"echo_p50_ms": echo_p50, "echo_p99_ms": echo_p99, "echo_trips": len(echo_ms)}
    report("console_latency", rows, figures, baseline, args.json)
    ok = p99 <= target_p99 and min(rates) >= 20 and max(growth) < 20
    print("targets met" if ok else "targets NOT met")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
