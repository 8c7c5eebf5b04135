"""The colour cameras show what an operator needs to see: walls, rubble, drops and victims."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim import Heading, Pose, Scene, parse_scene, resolve_scene
from sim.sensors.camera import CameraRenderer

CENTRE = slice(40, 120)  # the middle half of the columns


def scene(*rows: str, start: str) -> Scene:
    """A test scene from grid rows (row 0 north) and one start ``"x y H"``."""
    return parse_scene(f"# scene: t\n# start: {start}\n" + "\n".join(rows) + "\n")


def channels(image: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rgb = image.astype(np.float64)
    return rgb[..., 0], rgb[..., 1], rgb[..., 2]


def skin(image: np.ndarray) -> np.ndarray:
    """Pixels in a human skin tone: warm, red over green over blue, not grey, not red."""
    r, g, b = channels(image)
    with np.errstate(divide="ignore", invalid="ignore"):
        return (
            (r > 90)
            & (r - b > 35)
            & (g / r > 0.6)
            & (g / r < 0.88)
            & (b / r > 0.4)
            & (b / r < 0.75)
        )


def red(image: np.ndarray) -> np.ndarray:
    r, g, b = channels(image)
    return (r > 110) & (g < 0.35 * r) & (b < 0.35 * r)


def glowing(image: np.ndarray) -> np.ndarray:
    r, g, b = channels(image)
    return (r > 200) & (g > 100) & (b < 90)


def clothes(image: np.ndarray) -> np.ndarray:
    """Strongly coloured pixels with blue or green leading: shirts, not skin, rubble or fire."""
    r, g, b = channels(image)
    return (np.maximum(g, b) - r > 25) & (np.maximum(g, b) > 60)


def dark(image: np.ndarray) -> np.ndarray:
    return image.max(axis=2) < 20


def stone(image: np.ndarray) -> np.ndarray:
    """Lit, bluish-grey wall rubble (the floor is warm grey, the ceiling near black)."""
    r, _, b = channels(image)
    return (b >= r - 4) & (image.max(axis=2) - image.min(axis=2) < 40) & (image.mean(axis=2) > 40)


def front(s: Scene) -> np.ndarray:
    return CameraRenderer(s).render(s.starts[0])


# -- what every frame is ----------------------------------------------------------------------
@pytest.mark.parametrize("name", ["A", "B", "C"])
def test_every_start_renders_a_colour_frame_front_and_rear(name: str) -> None:
    s = resolve_scene(name)
    camera = CameraRenderer(s)
    for start in s.starts:
        for rear in (False, True):
            image = camera.render(start, rear=rear)
            assert image.shape == (120, 160, 3)
            assert image.dtype == np.uint8
            assert image.std() > 5  # a picture, not a flat fill


def test_the_frame_size_follows_the_arguments() -> None:
    image = CameraRenderer(resolve_scene("A"), width=64, height=48).render(
        resolve_scene("A").starts[0]
    )
    assert image.shape == (48, 64, 3)


def test_the_same_pose_gives_the_same_image() -> None:
    s = resolve_scene("A")
    a = CameraRenderer(s)
    b = CameraRenderer(s)
    pose = s.starts[1]
    first = a.render(pose)
    a.render(s.starts[2])  # another frame in between must leave nothing behind
    assert np.array_equal(first, a.render(pose))
    assert np.array_equal(first, b.render(pose))


def test_render_at_a_cell_centre_is_the_robot_view() -> None:
    s = resolve_scene("A")
    camera = CameraRenderer(s)
    pose = Pose(10, 1, Heading.E)
    x_m, y_m = s.cell_centre(pose.x, pose.y)
    assert np.array_equal(camera.render(pose), camera.render_at(x_m, y_m, 0.0))


def test_a_camera_outside_the_scene_is_refused_with_its_position() -> None:
    camera = CameraRenderer(resolve_scene("A"))
    with pytest.raises(ValueError, match=r"outside scene 'A'"):
        camera.render_at(-1.0, 3.0, 0.0)


# -- walls ----------------------------------------------------------------------------------
def test_a_wall_one_cell_ahead_fills_the_view_from_top_to_bottom() -> None:
    image = front(scene("...", ".#.", "...", start="1 2 N"))
    assert stone(image[:, CENTRE]).mean() > 0.9


def test_a_farther_wall_is_darker() -> None:
    rows = ["#####", *["....."] * 7]
    brightness = []
    for y in (1, 3, 6):
        image = front(scene(*rows, start=f"2 {y} N"))
        brightness.append(image[55:65, CENTRE].mean())
    assert brightness[0] > brightness[1] > brightness[2]


def test_a_tall_wall_hides_the_victim_behind_it() -> None:
    open_view = front(scene(".V.", "...", "...", "...", start="1 3 N"))
    walled = front(scene(".V.", "...", "###", "...", start="1 3 N"))
    assert skin(open_view).sum() > 20
    assert skin(walled).sum() == 0


def test_low_rubble_leaves_the_tall_wall_behind_it_in_view() -> None:
    rows = ["#####", ".....", ".....", ".....", "....."]
    over = front(scene(*rows[:2], "..c..", *rows[3:], start="2 4 N"))
    clear = front(scene(*rows, start="2 4 N"))
    blocked = front(scene(*rows[:2], "..#..", *rows[3:], start="2 4 N"))
    upper = slice(0, 59)  # above the horizon: low rubble never reaches up here
    assert stone(over[upper, CENTRE]).mean() > 0.3
    assert np.array_equal(over[upper], clear[upper])
    assert not np.array_equal(over[60:], clear[60:])  # the rubble is there, below
    assert not np.array_equal(blocked[upper], clear[upper])  # a tall block would hide it


# -- floor ----------------------------------------------------------------------------------
def test_a_drop_ahead_is_a_black_pit_in_the_floor() -> None:
    with_drop = front(scene(".....", "..D..", ".....", start="2 2 N"))
    without = front(scene(".....", ".....", ".....", start="2 2 N"))
    floor = (slice(61, 120), CENTRE)
    assert dark(with_drop[floor]).sum() > 500
    assert dark(without[floor]).sum() == 0


# -- victims and look-alikes --------------------------------------------------------------------
def test_a_victim_ahead_shows_skin_and_clothes_in_the_centre() -> None:
    image = front(scene("...", ".V.", "...", "...", start="1 3 N"))
    assert skin(image[:, CENTRE]).sum() > 20
    assert clothes(image[:, CENTRE]).sum() > 50
    assert skin(image[:, :30]).sum() == 0 and skin(image[:, 130:]).sum() == 0


def test_a_decoy_is_red_but_shows_no_skin() -> None:
    image = front(scene("...", ".R.", "...", "...", start="1 3 N"))
    assert red(image[:, CENTRE]).sum() > 50
    assert skin(image).sum() == 0


def test_a_buried_victim_shows_less_of_the_person_than_a_visible_one() -> None:
    buried = front(scene("...", ".v.", "...", start="1 2 N"))
    visible = front(scene("...", ".V.", "...", start="1 2 N"))
    assert skin(buried).sum() > 10  # a head or a hand sticks out
    person = [(skin(i) | clothes(i)).sum() for i in (buried, visible)]
    assert person[0] < 0.6 * person[1]


def test_a_hot_object_glows_and_is_no_person() -> None:
    image = front(scene("...", ".H.", "...", start="1 2 N"))
    assert glowing(image[:, CENTRE]).sum() > 100
    assert skin(image).sum() == 0


def test_the_rear_camera_sees_what_is_behind() -> None:
    s = scene("...", "...", "...", ".V.", start="1 1 N")
    camera = CameraRenderer(s)
    pose = s.starts[0]
    assert skin(camera.render(pose)).sum() == 0
    assert skin(camera.render(pose, rear=True)).sum() > 20
    assert np.array_equal(camera.render(pose, rear=True), camera.render(pose.turned(Heading.S)))


def test_a_victim_ahead_to_the_right_appears_right_of_centre() -> None:
    image = front(scene(".....", "...V.", ".....", ".....", start="2 3 N"))
    columns = np.nonzero(skin(image).any(axis=0))[0]
    assert columns.size and columns.min() > 80


def test_turning_the_camera_moves_the_view_the_right_way() -> None:
    s = scene(".....", "...V.", ".....", ".....", start="2 3 N")
    x_m, y_m = s.cell_centre(2, 3)
    camera = CameraRenderer(s)
    turned_right = camera.render_at(x_m, y_m, math.pi / 2 - math.radians(20))
    columns = np.nonzero(skin(turned_right).any(axis=0))[0]
    assert columns.size and 40 < columns.mean() < 120  # now nearer the centre
