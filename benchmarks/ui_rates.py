"""What a browser actually gets from the viser console while the robot explores.

``hri-console serve`` (simulator at ``--speed`` 4 by default, semi_auto, scene A, the
nearest-frontier brain; a scripted operator over ``/ws/operator`` answers every prompt and
starts the scene again when it is explored) and one headless Chromium tab on the viser
console (operator token).
Measured in the tab over ``--seconds`` (30 by default): camera, thermal and depth panel
frames per second (``src`` changes of their images, seen by a MutationObserver in the
page), map updates per second (WebSocket frames that change the 3-D map: grid tiles,
robot, trail, cloud, victims, direction; decoded from viser's wire format) and grid-tile
updates among them, and bytes per second received by the tab. Baseline, measured in the
same run: the robot's moves per second (``/api/status``), how much there was to show.
Targets: ≥ 10 camera frames/s, ≥ 5 map updates/s, ≤ 2 MB/s per client. Where the time
goes: the CPU the console's server process and each kind of Chromium process (browser,
renderer: the page's scripts and layout; gpu: software WebGL, the 3-D view's drawing) used
over the same window, as a share of one core, and how busy the whole machine was.

    python benchmarks/ui_rates.py [--seconds 30] [--speed 4|max] [--json PATH]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import secrets
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import msgspec
import websockets
import zstandard

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import report

ROOT = Path(__file__).resolve().parents[1]
TOKENS = {role: secrets.token_urlsafe(24) for role in ("operator", "observer", "experimenter")}
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"]
MAP_NODES = ("/grid", "/robot", "/trail", "/points", "/victims", "/direction", "/utility")
WATCH_IMAGES = r"""
window.__srcChanges = {};
new MutationObserver((records) => {
  for (const r of records) {
    if (r.target.tagName !== "IMG") continue;
    const label = r.target.closest("div").parentElement.innerText.split("\n")[0];
    window.__srcChanges[label] = (window.__srcChanges[label] || 0) + 1;
  }
}).observe(document.body, { attributes: true, attributeFilter: ["src"], subtree: true });
"""


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def map_messages(payload: bytes, unpack: zstandard.ZstdDecompressor) -> tuple[int, int]:
    """``(map messages, grid-tile messages)`` in one viser WebSocket frame."""
    size = int.from_bytes(payload[:8], "little")
    compressed = int.from_bytes(payload[8:16], "little")
    inner = msgspec.msgpack.decode(
        unpack.decompress(payload[16 : 16 + compressed], max_output_size=size)
    )
    found = tiles = 0
    for message in inner.get("messages", ()):
        name = str(message.get("name", ""))
        if name.startswith(MAP_NODES):
            found += 1
            tiles += name.startswith("/grid/tile_")
    return found, tiles


async def operator(port: int, stop: threading.Event) -> None:
    """Answer every prompt; start the scene again when the robot has explored it."""
    url = f"ws://127.0.0.1:{port}/ws/operator?token={TOKENS['experimenter']}"
    async with websockets.connect(url, max_queue=None) as ws:
        next_id = 0
        while not stop.is_set():
            try:
                message = json.loads(await asyncio.wait_for(ws.recv(), 0.5))
            except TimeoutError:
                continue
            next_id += 1
            if message["type"] == "prompt":
                answer = {"victim": "tag", "direction": "N", "takeover": "reject"}
                await ws.send(
                    json.dumps(
                        {
                            "type": "prompt_response",
                            "id": next_id,
                            "prompt_id": message["prompt_id"],
                            "response": answer[message["kind"]],
                        }
                    )
                )
            elif message["type"] == "state" and message["done"]:
                await asyncio.to_thread(
                    httpx.post,
                    f"http://127.0.0.1:{port}/api/scene/reset",
                    headers={"Authorization": f"Bearer {TOKENS['experimenter']}"},
                )
                await asyncio.sleep(0.5)


def measure(seconds: float, speed: str) -> dict[str, Any]:
    from playwright.sync_api import sync_playwright

    http_port, viser_port = free_port(), free_port()
    env = {**os.environ, **{f"HRI_{k.upper()}_TOKEN": v for k, v in TOKENS.items()}}
    server = subprocess.Popen(
        [
            *(sys.executable, "-m", "server.cli", "serve", "--http-port", str(http_port)),
            *("--viser-port", str(viser_port), "--robot", f"sim://A?speed={speed}"),
            *("--mode", "semi_auto", "--brain", "frontier", "--autostart"),
        ],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    assert server.stdout is not None
    said = []
    for line in server.stdout:
        said.append(line)
        if line.startswith("ready"):
            break
    else:
        raise SystemExit("hri-console serve stopped before it was ready:\n" + "".join(said))
    threading.Thread(target=server.stdout.read, daemon=True).start()
    stop = threading.Event()
    answering = threading.Thread(target=lambda: asyncio.run(operator(http_port, stop)))
    answering.start()
    counts = {"bytes": 0, "frames": 0, "map_frames": 0, "map_messages": 0, "tiles": 0}
    unpack = zstandard.ZstdDecompressor()
    counting = threading.Event()

    def received(payload: bytes | str) -> None:
        if not counting.is_set() or isinstance(payload, str):
            return
        counts["bytes"] += len(payload)
        counts["frames"] += 1
        found, tiles = map_messages(payload, unpack)
        counts["map_frames"] += found > 0
        counts["map_messages"] += found
        counts["tiles"] += tiles

    try:
        with sync_playwright() as driver:
            browser = driver.chromium.launch(
                executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS
            )
            page = browser.new_page(viewport={"width": 1440, "height": 900})
            page.on("websocket", lambda ws: ws.on("framereceived", received))
            console = (
                f"http://127.0.0.1:{viser_port}/?websocket=ws://127.0.0.1:{viser_port}/"
                f"?token={TOKENS['operator']}"
            )
            page.goto(console)
            page.get_by_role("button", name="E-STOP", exact=True).wait_for(timeout=30_000)
            page.wait_for_timeout(2000)
            page.evaluate(WATCH_IMAGES)
            status = httpx.get(
                f"http://127.0.0.1:{http_port}/api/status",
                headers={"Authorization": f"Bearer {TOKENS['experimenter']}"},
            ).json()
            moves_before = status["counts"]["moves"]
            split = CpuSplit(server.pid)
            split.start()
            counting.set()
            started = time.monotonic()
            page.wait_for_timeout(seconds * 1000)  # the page's events are handled meanwhile
            counting.clear()
            cpu = split.stop()
            elapsed = time.monotonic() - started
            changes = page.evaluate("window.__srcChanges")
            status = httpx.get(
                f"http://127.0.0.1:{http_port}/api/status",
                headers={"Authorization": f"Bearer {TOKENS['experimenter']}"},
            ).json()
            browser.close()
    finally:
        stop.set()
        answering.join(10)
        server.terminate()
        server.wait(20)
    moves = max(0, status["counts"]["moves"] - moves_before)
    return {
        "seconds": elapsed,
        "image_labels": changes,
        "front_camera_fps": _rate(changes, "Front camera", elapsed),
        "rear_camera_fps": _rate(changes, "Rear camera", elapsed),
        "thermal_fps": _rate(changes, "Thermal", elapsed),
        "depth_fps": _rate(changes, "Depth", elapsed),
        "map_updates_per_s": counts["map_frames"] / elapsed,
        "tile_updates_per_s": counts["tiles"] / elapsed,
        "bytes_per_s": counts["bytes"] / elapsed,
        "ws_frames_per_s": counts["frames"] / elapsed,
        "robot_moves_per_s": moves / elapsed,
        "cpu": cpu,
    }


def _ticks(pid: int) -> int:
    """User + system CPU ticks of process ``pid`` (all its threads) so far; 0 once gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0
    return int(fields[11]) + int(fields[12])


def _chromium_kinds() -> dict[int, str]:
    """Chromium's processes now, by pid: ``browser``, ``renderer`` (the page's scripts and
    layout), ``gpu`` (software WebGL: the 3-D view's drawing) or ``other``."""
    kinds = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            args = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if not args or b"chromium" not in args[0]:
            continue
        words = b" ".join(args).split()  # Chromium rewrites its argv into one string
        kind = next((w.split(b"=", 1)[1].decode() for w in words if w.startswith(b"--type=")), "")
        known = {"": "browser", "renderer": "renderer", "gpu-process": "gpu"}
        kinds[int(entry.name)] = known.get(kind, "other")
    return kinds


def _machine_busy() -> tuple[int, int]:
    """(busy, total) CPU ticks of the whole machine so far (``/proc/stat``)."""
    values = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    idle = values[3] + values[4]
    return sum(values) - idle, sum(values)


class CpuSplit:
    """Where the CPU goes between ``start`` and ``stop``: the console's server process and
    each kind of Chromium process, as a share of one core, and the machine's busy share."""

    def __init__(self, server_pid: int) -> None:
        self.server_pid = server_pid
        self.hz = os.sysconf("SC_CLK_TCK")

    def start(self) -> None:
        self.kinds = _chromium_kinds()
        self.before = {pid: _ticks(pid) for pid in [self.server_pid, *self.kinds]}
        self.machine = _machine_busy()
        self.started = time.monotonic()

    def stop(self) -> dict[str, float]:
        seconds = time.monotonic() - self.started
        used = {pid: _ticks(pid) - ticks for pid, ticks in self.before.items()}
        share = {"server": used.pop(self.server_pid) / self.hz / seconds}
        for pid, ticks in used.items():
            kind = f"chromium_{self.kinds[pid]}"
            share[kind] = share.get(kind, 0.0) + ticks / self.hz / seconds
        busy, total = _machine_busy()
        share["machine_busy"] = (busy - self.machine[0]) / max(1, total - self.machine[1])
        share["cores"] = float(os.cpu_count() or 1)
        return share


def _rate(changes: dict[str, int], label: str, seconds: float) -> float:
    return sum(n for name, n in changes.items() if name.startswith(label)) / seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--speed", default="4", help="simulator speed: a factor or max")
    parser.add_argument("--json", dest="json_path", default=None)
    args = parser.parse_args()
    figures = measure(args.seconds, args.speed)
    figures["speed"] = args.speed
    baseline = {"robot_moves_per_s": figures["robot_moves_per_s"]}
    mb = figures["bytes_per_s"] / 1e6
    rows = [
        ("front camera", figures["front_camera_fps"], "frames/s", "≥ 10"),
        ("rear camera", figures["rear_camera_fps"], "frames/s", "≥ 10"),
        ("thermal", figures["thermal_fps"], "frames/s", "≥ 10"),
        ("depth", figures["depth_fps"], "frames/s", ""),
        ("map updates", figures["map_updates_per_s"], "updates/s", "≥ 5"),
        ("grid tiles re-sent", figures["tile_updates_per_s"], "tiles/s", "changed tiles only"),
        ("received by the tab", mb, "MB/s", "≤ 2"),
        ("robot moves (baseline)", figures["robot_moves_per_s"], "moves/s", "what there was"),
    ]
    cpu = figures["cpu"]
    for name in sorted(k for k in cpu if k.startswith(("server", "chromium"))):
        rows.append((f"CPU: {name.replace('_', ' ')}", 100 * cpu[name], "% of a core", "where"))
    rows.append(
        ("CPU: whole machine busy", 100 * cpu["machine_busy"], "%", f"of {cpu['cores']:.0f} cores")
    )
    report("ui_rates", rows, figures, baseline, args.json_path)


if __name__ == "__main__":
    main()
