"""The scripted demo and the scene commands, run as a user runs them."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
from typer.testing import CliRunner

import sim
from server.cli import app
from sim.imaging import write_png


def read_png(path: Path) -> np.ndarray:
    """Decode the PNGs ``write_png`` writes (8-bit RGB, filter 0) back to an array."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, size = 8, b"", None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + length]
        crc = struct.unpack(">I", data[pos + 8 + length : pos + 12 + length])[0]
        assert zlib.crc32(kind + body) == crc
        if kind == b"IHDR":
            size = struct.unpack(">II", body[:8])
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    assert size is not None
    width, height = size
    raw = np.frombuffer(zlib.decompress(idat), dtype=np.uint8).reshape(height, 1 + width * 3)
    return raw[:, 1:].reshape(height, width, 3)


def test_png_round_trip(tmp_path: Path):
    image = np.random.default_rng(0).integers(0, 256, (7, 5, 3), dtype=np.uint8)
    assert np.array_equal(read_png(write_png(tmp_path / "x.png", image)), image)


def test_demo_tours_scene_a_and_writes_every_view(tmp_path: Path):
    result = CliRunner().invoke(app, ["sim", "demo", "--scene", "A", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    names = sorted(p.name for p in tmp_path.glob("*.png"))
    for view in ("front", "rear", "thermal", "depth", "map", "dashboard"):
        assert any(n.endswith(f"-{view}.png") for n in names), view
    # The first stops face a visible and a buried victim: both show human heat.
    thermal = read_png(next(tmp_path.glob("00-victim-thermal.png")))
    assert thermal.shape == (24 * 8, 32 * 8, 3)
    assert thermal.max() > 200  # bright (hot) pixels in the colour map
    front = read_png(next(tmp_path.glob("00-victim-front.png")))
    assert front.shape == (120, 160, 3) and front.std() > 10


def test_scene_check_reports_file_line_and_column(tmp_path: Path):
    bad = tmp_path / "bad.txt"
    bad.write_text("# scene: b\n# start: 0 0 N\n..x\n", encoding="utf-8")
    good = tmp_path / "good.txt"
    sim.save_scene(sim.resolve_scene("C"), good)
    result = CliRunner().invoke(app, ["scene", "check", str(good), str(bad)])
    assert result.exit_code == 1
    assert f"{bad}:3:3: unknown cell character 'x'" in result.output
    assert "scene 'C', 20×20, 3 starts, 8 victims" in result.output


def test_scene_show_counts_what_benchmarks_measure():
    result = CliRunner().invoke(app, ["scene", "show", "A"])
    assert result.exit_code == 0, result.output
    assert "reachable cells" in result.output and "291" in result.output


def test_unknown_scene_is_a_clear_error():
    result = CliRunner().invoke(app, ["sim", "demo", "--scene", "nowhere.txt"])
    assert result.exit_code == 2
    assert "nowhere.txt: no such scene file" in result.output


def test_scene_generate_writes_loadable_scenes(tmp_path: Path):
    result = CliRunner().invoke(
        app, ["scene", "generate", "--out", str(tmp_path), "--count", "2", "--size", "24x16"]
    )
    assert result.exit_code == 0, result.output
    scenes = [sim.load_scene(p) for p in sorted(tmp_path.glob("*.txt"))]
    assert [(s.width, s.height, s.seed) for s in scenes] == [(24, 16, 0), (24, 16, 1)]
    bad = CliRunner().invoke(app, ["scene", "generate", "--out", str(tmp_path), "--size", "5x5"])
    assert bad.exit_code == 2 and "width 5 is out of range; allowed: 8..60" in bad.output
