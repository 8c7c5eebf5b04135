"""Heat options in the rendered thermal image (issue 16, point 4): each warm object, cooled and
partly buried victim and the mlx90640 sensor shows as ``docs/scenes.md`` specifies, and a
scene without options renders exactly as before."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest

import sim
from server.deliberation.victims import estimate_victim
from sim import Heading, Pose
from sim.heat import HEAT_KINDS, SENSORS, SKIN_EMISSIVITY, apparent_k
from sim.sensors import Sensors, ThermalSensor

AMBIENT = 293.0


def corridor(char: str, *options: str, distance: int = 1) -> tuple[sim.Scene, Pose]:
    """``char`` at the north end of a 3-wide corridor, the robot ``distance`` cells south
    of it facing it."""
    rows = [f".{char}."] + ["..."] * (distance + 1)
    head = "".join(f"# {o}\n" for o in options)
    text = f"# scene: c\n# start: 1 {distance} N\n# seed: 3\n{head}" + "\n".join(rows) + "\n"
    return sim.parse_scene(text), Pose(1, distance, Heading.N)


def covered(sensor: ThermalSensor, pose: Pose, width: float, bottom: float, top: float):
    """Pixels wholly inside a source's angular rectangle (the ones that read its kelvin)."""
    d = max(pose.y * sensor.scene.cell_m - 0.2, 0.2)  # the front face, as rendered
    half = math.atan(width / 2 / d)
    cam = sensor.params.camera_height_m
    up, down = -math.atan((top - cam) / d), -math.atan((bottom - cam) / d)
    cols = (sensor._col_edges[:-1] >= -half) & (sensor._col_edges[1:] <= half)
    rows = (sensor._row_edges[:-1] >= up) & (sensor._row_edges[1:] <= down)
    return np.outer(rows, cols)


def test_a_scene_without_options_renders_bit_for_bit_as_before():
    """A's frames (clean and noisy) hash as they did before heat options existed."""
    scene = sim.resolve_scene("A")
    assert scene.thermal.is_default
    sensors = Sensors(scene, seed=7)
    digest = hashlib.sha256()
    for y in range(scene.height):
        for x in range(scene.width):
            if scene.kind(x, y).passable:
                digest.update(sensors.thermal.clean(Pose(x, y, Heading.N)).tobytes())
                digest.update(sensors.read(Pose(x, y, Heading.E)).thermal_k.tobytes())
    assert digest.hexdigest() == (
        "7d4e96c1e351f8bed325b8a4c21af5ba2b6fa6f89c5e7ba72b3a1d5c46ffdc0b"
    )


@pytest.mark.parametrize("kind", ["pipe", "radiator", "embers"])
@pytest.mark.parametrize("sensor", ["ideal", "mlx90640"])
def test_a_warm_object_reads_its_temperature_over_its_extent(kind: str, sensor: str):
    spec = HEAT_KINDS[kind]
    scene, pose = corridor("H", f"heat: 1 0 {kind}", f"thermal_sensor: {sensor}", distance=2)
    thermal = Sensors(scene, noise=False).thermal
    frame = thermal.clean(pose)
    emissivity = spec.emissivity if sensor == "mlx90640" else 1.0
    expected = apparent_k(spec.temp_k, emissivity, AMBIENT)
    inside = covered(thermal, pose, spec.width_m, spec.bottom_m, spec.bottom_m + spec.height_m)
    assert inside.sum() >= 4
    np.testing.assert_allclose(frame[inside], expected, atol=1e-3)
    assert 303.0 <= expected <= 313.0, "in the human band"
    # Nothing in the image is warmer than the object, and it is far from the hot default.
    assert float(frame.max()) == pytest.approx(expected, abs=1e-3)
    # Its heat is the whole story: a human-band region large enough for h.
    assert estimate_victim(frame).human


def test_a_pipe_hangs_above_the_floor():
    scene, pose = corridor("H", "heat: 1 0 pipe", distance=1)
    frame = Sensors(scene, noise=False).thermal.clean(pose)
    warm_rows = np.nonzero((frame > 300.0).any(axis=1))[0]
    spec = HEAT_KINDS["pipe"]
    floor = covered(Sensors(scene).thermal, pose, 0.9, 0.0, spec.bottom_m - 0.02)
    assert floor.any() and float(frame[floor].max()) < AMBIENT + 1.0, "the floor below it"
    assert warm_rows.size and warm_rows.max() < frame.shape[0] - 1


def test_hot_default_and_a_bare_hot_pipe_through_its_emissivity():
    scene, pose = corridor("H")
    assert float(Sensors(scene, noise=False).thermal.clean(pose).max()) == 360.0
    scene, pose = corridor("H", "heat: 1 0 hot temp_k=340 emissivity=0.2")
    frame = Sensors(scene, noise=False).thermal.clean(pose)
    assert float(frame.max()) == pytest.approx(apparent_k(340.0, 0.2, AMBIENT), abs=1e-3)
    assert 303.0 < float(frame.max()) < 313.0  # a hot bare pipe reads like a person


def test_a_cooled_victim_reads_its_skin_and_falls_below_the_band():
    scene, pose = corridor("V", "victim: 1 0 skin_k=301")
    sensors = Sensors(scene, seed=1)
    assert float(sensors.thermal.clean(pose).max()) == pytest.approx(301.0, abs=1e-3)
    estimates = [estimate_victim(sensors.read(pose).thermal_k) for _ in range(20)]
    assert not any(e.human for e in estimates), "no human-band signature: it can be missed"


def test_a_partly_buried_victim_shows_its_exposed_share():
    full, pose = corridor("V", distance=2)
    part, _ = corridor("V", "victim: 1 0 exposed=0.25", distance=2)
    hot_full = int((Sensors(full, noise=False).thermal.clean(pose) > 306.9).sum())
    hot_part = int((Sensors(part, noise=False).thermal.clean(pose) > 306.9).sum())
    # Both sides scale by √0.25 = 0.5: a quarter of the area, give or take the rim pixels.
    assert 0.15 < hot_part / hot_full < 0.35
    buried, _ = corridor("v", "victim: 1 0 exposed=0.5", distance=2)
    default_v, _ = corridor("v", distance=2)
    more = int((Sensors(buried, noise=False).thermal.clean(pose) > 306.9).sum())
    less = int((Sensors(default_v, noise=False).thermal.clean(pose) > 306.9).sum())
    assert more > less


def test_the_mlx90640_sensor_skin_emissivity_noise_and_fixed_offsets():
    scene, pose = corridor("V", "thermal_sensor: mlx90640", distance=1)
    sensors = Sensors(scene, seed=11)
    clean = sensors.thermal.clean(pose)
    assert float(clean.max()) == pytest.approx(apparent_k(307.0, SKIN_EMISSIVITY, AMBIENT))
    assert float(clean.max()) < 307.0
    frames = np.stack([sensors.read(pose).thermal_k for _ in range(400)])
    offsets = frames.mean(axis=0) - clean
    assert sensors.thermal.offsets is not None
    np.testing.assert_allclose(offsets, sensors.thermal.offsets, atol=0.05)
    assert float(offsets.std()) == pytest.approx(SENSORS["mlx90640"].offset_k, rel=0.1)
    noise = frames - frames.mean(axis=0)
    assert float(noise.std()) == pytest.approx(SENSORS["mlx90640"].noise_k, rel=0.05)


def test_thermal_noise_k_overrides_the_sensors_netd():
    scene, pose = corridor("V", "thermal_sensor: mlx90640", "thermal_noise_k: 0.1")
    sensors = Sensors(scene, seed=2)
    frames = np.stack([sensors.read(pose).thermal_k for _ in range(300)])
    assert float((frames - frames.mean(axis=0)).std()) == pytest.approx(0.1, rel=0.05)
    quiet, _ = corridor("V", "thermal_noise_k: 0")
    a, b = (Sensors(quiet, seed=s).read(pose).thermal_k for s in (1, 2))
    np.testing.assert_array_equal(a, b)
