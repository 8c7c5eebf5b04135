"""``GeneratorConfig(heat="mixed")``: generated scenes with victims that can be mistaken —
warm objects in the human band, cooled and partly buried victims, the mlx90640 sensor —
written as heat options; ``"plain"`` (the default) is the shipped make-up."""

from __future__ import annotations

import numpy as np
import pytest

import sim
from server.deliberation.victims import estimate_victim
from sim import CellKind, Heading, Pose
from sim.generator_heat import WARM_KINDS
from sim.sensors import Sensors

MIXED = sim.GeneratorConfig(heat="mixed")


def test_plain_is_the_default_and_has_no_options():
    assert sim.GeneratorConfig().heat == "plain"
    for seed in range(5):
        assert sim.generate_scene(seed=seed).thermal.is_default


def test_mixed_scenes_mix_every_kind_and_round_trip():
    kinds: set[str] = set()
    cooled = buried = partly = 0
    for seed in range(12):
        scene = sim.generate_scene(seed=seed, config=MIXED)
        assert scene == sim.generate_scene(seed=seed, config=MIXED), "deterministic"
        assert sim.parse_scene(sim.format_scene(scene)) == scene
        assert scene.thermal.sensor == "mlx90640"
        hot_cells = scene.counts()[CellKind.HOT]
        assert len(scene.thermal.sources) == hot_cells - 1  # one stays a hot object
        kinds |= {s.kind for s in scene.thermal.sources}
        for s in scene.thermal.sources:
            assert s.temp_k is not None and 303.0 < s.temp_k < 313.0
        for v in scene.thermal.victims:
            cooled += v.skin_k is not None
            if scene.kind(v.x, v.y) is CellKind.BURIED_VICTIM:
                buried += 1
                assert v.exposed is not None and 0.05 <= v.exposed <= 0.30
            elif v.exposed is not None:
                partly += 1
                assert 0.30 <= v.exposed <= 0.80
    assert kinds == set(WARM_KINDS)
    assert cooled > 5 and buried > 5 and partly > 5


def test_a_warm_object_in_a_mixed_scene_can_pass_for_a_victim():
    """Facing a generated radiator from the cell next to it, p says victim."""
    for seed in range(30):
        scene = sim.generate_scene(seed=seed, config=MIXED)
        for source in scene.thermal.sources:
            if source.kind != "radiator":
                continue
            for heading in Heading:
                x, y = source.x - heading.dx, source.y - heading.dy
                if scene.in_bounds(x, y) and scene.reachable[y, x]:
                    sensors = Sensors(scene, seed=1)
                    frame = sensors.read(Pose(x, y, heading)).thermal_k
                    assert estimate_victim(frame).p > 0.5
                    return
    pytest.fail("no reachable radiator in 30 mixed scenes")


def test_bad_heat_knobs_are_refused():
    with pytest.raises(ValueError, match="heat 'hot' is out of range; allowed: plain or mixed"):
        sim.GeneratorConfig(heat="hot")
    with pytest.raises(ValueError, match="cooled_share"):
        sim.GeneratorConfig(cooled_share=1.5)
    with pytest.raises(ValueError, match="warm_objects"):
        sim.GeneratorConfig(warm_objects=-1)


def test_generate_scenes_writes_mixed_files(tmp_path):
    paths = sim.generate_scenes(tmp_path, count=2, width=12, height=12, seed=4, config=MIXED)
    for path in paths:
        scene = sim.load_scene(path)
        assert scene.thermal.sensor == "mlx90640"
        assert np.any(scene.grid == CellKind.HOT)


def test_the_scene_generate_command_takes_the_heat_mix(tmp_path):
    from typer.testing import CliRunner

    from server.cli import app

    result = CliRunner().invoke(
        app, ["scene", "generate", "--out", str(tmp_path), "--count", "1", "--heat", "mixed"]
    )
    assert result.exit_code == 0, result.output
    assert sim.load_scene(tmp_path / "scene-0.txt").thermal.sensor == "mlx90640"
    bad = CliRunner().invoke(app, ["scene", "generate", "--out", str(tmp_path), "--heat", "x"])
    assert bad.exit_code == 2 and "heat 'x' is out of range; allowed: plain or mixed" in bad.output
