"""Sensor physics: what a depth, IR or thermal reading must show in a given situation."""

from __future__ import annotations

import math

import numpy as np
import pytest

import sim
from sim import Heading, Pose
from sim.sensors import Sensors


def scene(rows: str, start: str = "1 1 N", seed: int = 5) -> sim.Scene:
    return sim.parse_scene(f"# scene: s\n# start: {start}\n# seed: {seed}\n{rows}")


def plane_fit(depth_mm: np.ndarray, cell_m: float) -> tuple[float, float]:
    """Least-squares plane through the valid pixels: (slope, rms residual in mm)."""
    rows, cols = depth_mm.shape
    yy, xx = np.mgrid[0:rows, 0:cols]
    valid = depth_mm > 0
    # Pixel pitch in mm; rows run from the far edge (top) to the near edge.
    x = xx[valid] * cell_m * 1000 / cols
    y = (rows - 1 - yy[valid]) * cell_m * 1000 / rows
    a = np.column_stack([x, y, np.ones_like(x)])
    coef, *_ = np.linalg.lstsq(a, depth_mm[valid], rcond=None)
    residual = depth_mm[valid] - a @ coef
    return float(math.hypot(coef[0], coef[1])), float(np.sqrt(np.mean(residual**2)))


def depth_ahead(char: str, seed: int, heading: str = "N") -> np.ndarray:
    s = scene(f"...\n.{char}.\n...\n...\n", "1 2 N", seed=seed)
    return Sensors(s, seed=seed).read(Pose(1, 2, Heading[heading])).depth_mm


@pytest.mark.parametrize("seed", range(12))
def test_depth_plane_slope_separates_open_climbable_and_non_climbable(seed: int):
    open_slope, open_rms = plane_fit(depth_ahead(".", seed), 0.9165)
    climb_slope, climb_rms = plane_fit(depth_ahead("c", seed), 0.9165)
    rubble_slope, _ = plane_fit(depth_ahead("#", seed), 0.9165)
    assert open_slope < 0.02 and open_rms < 8
    assert 0.02 < climb_slope < 0.3 and climb_rms > open_rms
    assert rubble_slope > 0.5


def test_non_climbable_face_is_steep_and_high_from_every_side():
    s = scene(".....\n.....\n..#..\n.....\n.....\n", "2 4 N")
    sensors = Sensors(s, seed=0, noise=False)
    for pose in (Pose(2, 3, Heading.N), Pose(1, 2, Heading.E), Pose(2, 1, Heading.S)):
        depth = sensors.read(pose).depth_mm
        near_row = depth[-1][depth[-1] > 0].mean()
        valid = depth[depth > 0]
        assert near_row > 900  # the near edge is floor level, 1 m below the sensor
        assert valid.min() < 500  # it rises more than half a metre within the cell
        assert plane_fit(depth, s.cell_m)[0] > 0.5


def test_drop_shows_an_abrupt_jump_to_far_values():
    depth = depth_ahead("D", seed=3)
    columns = depth[:, 16][::-1]  # near edge first
    jumps = np.diff(columns)
    assert columns[0] == pytest.approx(1000, abs=20)  # the lip: floor level
    assert jumps.max() > 1500  # one pixel to the next: the floor falls away
    assert depth.max() > 2800


def test_depth_range_is_one_cell():
    # A wall two cells ahead is invisible; only the open cell ahead is seen.
    s = scene(".#.\n...\n...\n", "1 2 N")
    depth = Sensors(s, noise=False).read(Pose(1, 2, Heading.N)).depth_mm
    assert np.allclose(depth, 1000, atol=10)


def test_depth_points_lie_over_the_cell_ahead_in_world_metres():
    s = scene("...\n.c.\n...\n", "1 2 N")
    reading = Sensors(s, seed=1).read(Pose(1, 2, Heading.N))
    pts = reading.points
    assert pts.shape[1] == 3 and len(pts) == int((reading.depth_mm > 0).sum())
    cell = s.cell_m
    # Cell (1, 1) of a 3-row grid spans X in [cell, 2 cell] and Y in [cell, 2 cell].
    assert pts[:, 0].min() >= cell and pts[:, 0].max() <= 2 * cell
    assert pts[:, 1].min() >= cell and pts[:, 1].max() <= 2 * cell
    assert 0.0 <= pts[:, 2].mean() <= 0.25


def test_ir_ranges_see_neighbouring_obstacles_only():
    s = scene("#.#\nc.V\n...\n...\n", "1 1 N")
    ir = Sensors(s, noise=False).read(Pose(1, 1, Heading.N)).ir_mm
    front_left, left, rear, right, front_right = ir
    assert 150 < front_left < 500 and 150 < front_right < 500  # the two '#' corners
    assert 150 < left < 300  # climbable rubble is an obstacle to IR
    assert math.isinf(rear)
    assert 150 < right < 300  # the victim beside the robot
    # Turned to face east, the victim is ahead: no side sensor sees it straight on.
    ir_e = Sensors(s, noise=False).read(Pose(1, 1, Heading.E)).ir_mm
    assert math.isinf(ir_e[3])


def test_ir_does_not_see_a_drop():
    s = scene("...\nD..\n...\n", "1 1 N")
    assert math.isinf(Sensors(s, noise=False).read(Pose(1, 1, Heading.N)).ir_mm[1])


def human_pixels(thermal_k: np.ndarray) -> int:
    return int(((thermal_k > 303) & (thermal_k < 313)).sum())


def test_visible_victim_gives_a_larger_human_region_than_a_buried_one():
    s = scene(".V.v.\n.....\n.....\n", "1 2 N")
    sensors = Sensors(s, seed=2)
    visible = human_pixels(sensors.read(Pose(1, 1, Heading.N)).thermal_k)
    buried = human_pixels(sensors.read(Pose(3, 1, Heading.N)).thermal_k)
    assert buried > 0
    assert visible > 4 * buried


def test_victim_heat_shrinks_with_distance():
    s = scene("..V..\n.....\n.....\n.....\n.....\n", "2 4 N")
    sensors = Sensors(s, seed=2)
    sizes = [human_pixels(sensors.read(Pose(2, y, Heading.N)).thermal_k) for y in (1, 2, 3, 4)]
    assert sizes == sorted(sizes, reverse=True) and sizes[-1] < sizes[0] / 4


def test_rubble_between_robot_and_victim_hides_the_heat():
    open_view = scene("..V..\n.....\n.....\n", "2 2 N")
    blocked = scene("..V..\n..#..\n.....\n", "2 2 N")
    pose = Pose(2, 2, Heading.N)
    assert human_pixels(Sensors(open_view, seed=1).read(pose).thermal_k) > 20
    assert human_pixels(Sensors(blocked, seed=1).read(pose).thermal_k) == 0
    # Climbable rubble does not block line of sight.
    low = scene("..V..\n..c..\n.....\n", "2 2 N")
    assert human_pixels(Sensors(low, seed=1).read(pose).thermal_k) > 20


def test_thermal_field_of_view_is_about_55_degrees():
    s = scene("V....\n.....\n.....\n.....\n", "3 3 N")
    # The victim at 2 columns left, 3 rows ahead: bearing 33.7°, outside ±27.5° but for its
    # nearest edge; at 1 column left, 3 ahead (18.4°) it is well inside.
    wide = human_pixels(Sensors(s, seed=0).read(Pose(3, 3, Heading.N)).thermal_k)
    inside = human_pixels(Sensors(s, seed=0).read(Pose(1, 3, Heading.N)).thermal_k)
    behind = human_pixels(Sensors(s, seed=0).read(Pose(1, 3, Heading.S)).thermal_k)
    assert inside > 5 and wide < inside and behind == 0


def test_hot_objects_are_far_above_and_decoys_at_ambient():
    s = scene(".H.R.\n.....\n", "1 1 N")
    sensors = Sensors(s, seed=0)
    hot = sensors.read(Pose(1, 1, Heading.N)).thermal_k
    decoy = sensors.read(Pose(3, 1, Heading.N)).thermal_k
    assert hot.max() > 340
    assert decoy.max() < 295 and abs(float(decoy.mean()) - 293) < 1


def test_readings_are_seeded_and_noisy():
    s = sim.resolve_scene("A")
    pose = s.starts[0]
    a = Sensors(s, seed=4).read(pose)
    b = Sensors(s, seed=4).read(pose)
    c = Sensors(s, seed=5).read(pose)
    assert np.array_equal(a.depth_mm, b.depth_mm) and np.array_equal(a.thermal_k, b.thermal_k)
    assert not np.array_equal(a.depth_mm, c.depth_mm)
    clean = Sensors(s, noise=False).read(pose)
    assert 1.0 < float(np.std(a.depth_mm - clean.depth_mm)) < 6.0


def test_thermal_from_anywhere_matches_the_cell_poses_and_turns_in_between():
    s = scene("..V..\n.....\n.....\n", "2 2 N")
    thermal = Sensors(s, seed=0).thermal
    for heading in Heading:
        at_cell = thermal.clean(Pose(2, 2, heading))
        anywhere = thermal.read_at(2.0, 2.0, heading.yaw, None)
        assert np.allclose(at_cell, anywhere, atol=1e-3)
    # Turning away from the victim (north, ahead) to the east, the heat slides left and out.
    seen = [human_pixels(thermal.read_at(2.0, 2.0, math.pi / 2 - a, None)) for a in (0, 0.3, 1.2)]
    assert seen[0] > seen[2] and seen[2] == 0
    # Driving towards it, part-way, the victim grows.
    assert human_pixels(thermal.read_at(2.0, 1.5, math.pi / 2, None)) > seen[0]
