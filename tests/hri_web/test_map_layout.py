"""The map's pure helpers: short numbers, utilities as shares, labels that never overlap,
the top-down camera and the cell under a click; and the IR bands' hysteresis."""

from __future__ import annotations

import itertools
import math
import random

import pytest

from hri_web.panels.map_layout import (
    LabelBox,
    LabelRequest,
    cell_of_ray,
    layout_labels,
    screen_of,
    short_number,
    top_down_view,
    utility_text,
)
from hri_web.panels.sensors import IR_HYSTERESIS_MM, IR_NEAR_MM, IrBand, ir_band, ir_bands, ir_svg


@pytest.mark.parametrize(
    ("value", "text"),
    [
        (32200.0, "32k"),
        (3220.0, "3.2k"),
        (1000.0, "1k"),
        (812.4, "812"),
        (42.0, "42"),
        (12.34, "12.3"),
        (3.14159, "3.14"),
        (0.5, "0.5"),
        (0.042, "0.04"),
        (0.001, "<0.01"),
        (0.0, "0"),
        (-3220.0, "−3.2k"),
        (1.5e6, "1.5M"),
        (2.5e10, "25G"),
        (math.nan, "—"),
        (math.inf, "∞"),
    ],
)
def test_short_numbers_never_use_scientific_notation(value: float, text: str) -> None:
    assert short_number(value) == text


def test_short_numbers_stay_short_over_many_magnitudes() -> None:
    for exponent in range(-4, 12):
        for mantissa in (1.0, 2.5, 9.99):
            text = short_number(mantissa * 10.0**exponent)
            assert "e" not in text and len(text) <= 5, text


def test_utilities_show_as_whole_percent_shares() -> None:
    texts = utility_text([("N", 32200.0), ("E", 16100.0), ("S", 0.0), ("W", 32200.0)])
    assert texts == {"N": "N 40%", "E": "E 20%", "S": "S 0%", "W": "W 40%"}
    assert utility_text([("N", 0.0), ("E", 0.0)]) == {"N": "N 0", "E": "E 0"}


def test_labels_never_overlap_each_other_or_the_robot() -> None:
    rng = random.Random(7)
    robot = LabelBox("robot", (5.0, 5.0), 0.5, 0.5)
    for _ in range(50):
        requests = [
            LabelRequest(
                f"l{i}",
                "x" * rng.randint(3, 20),
                (rng.uniform(3, 7), rng.uniform(3, 7)),  # crowded around the robot
                0.3,
                rng.randint(0, 4),
            )
            for i in range(12)
        ]
        placed = layout_labels(requests, [robot])
        boxes = [box for box in placed.values() if box is not None]
        assert set(placed) == {r.key for r in requests}
        for a, b in itertools.combinations([*boxes, robot], 2):
            assert not a.overlaps(b), (a, b)


def test_the_labels_that_overlapped_on_the_old_map_are_both_shown_apart() -> None:
    # "prompt 1: takeover" was drawn over "u_E = 3.22e+04": the same anchor here.
    requests = [
        LabelRequest("prompt", "prompt 1: take over?", (4.0, 2.0), 0.3, 4),
        LabelRequest("utility_E", "» E 40%", (4.0, 2.0), 0.3, 1),
    ]
    placed = layout_labels(requests)
    prompt, utility = placed["prompt"], placed["utility_E"]
    assert prompt is not None and utility is not None and not prompt.overlaps(utility)
    # The higher priority keeps the first place (just above its anchor).
    assert prompt.centre[0] == 4.0 and prompt.centre[1] > 2.0


def test_a_label_with_no_free_place_is_hidden_not_drawn_over_another() -> None:
    wall = LabelBox("everything", (0.0, 0.0), 100.0, 100.0)
    assert layout_labels([LabelRequest("a", "abc", (0.0, 0.0), 0.3)], [wall]) == {"a": None}


def test_the_top_down_view_looks_straight_down_with_north_up_and_fits_the_map() -> None:
    view = top_down_view(18.0, 18.0, 1440 / 900)
    (px, py, pz), (lx, ly, lz) = view.position, view.look_at
    assert (lx, ly, lz) == (9.0, 9.0, 0.0)
    assert px == 9.0 and pz > 0 and math.degrees(math.atan2(ly - py, pz)) < 1.0
    aspect = 1440 / 900
    sw, ne = screen_of(view, (0.0, 0.0, 0.0), aspect), screen_of(view, (18.0, 18.0, 0.0), aspect)
    assert ne[0] > sw[0] and ne[1] < sw[1]  # east is right, north is up
    assert ne[0] - sw[0] <= 0.92 + 1e-9 and sw[1] - ne[1] <= 0.92 + 1e-9
    assert max(ne[0] - sw[0], sw[1] - ne[1]) == pytest.approx(0.92, abs=0.01)  # it fills
    centre = screen_of(view, (9.0, 9.0, 0.0), aspect)
    assert centre == pytest.approx((0.5, 0.5), abs=1e-9)


def test_a_click_ray_lands_on_the_cell_under_it() -> None:
    # 10 × 8 cells of 0.5 m; the ray from above the centre of cell (3, 2) (y 0 at north).
    x, y = (3 + 0.5) * 0.5, (8 - 2 - 0.5) * 0.5
    assert cell_of_ray((x + 1.0, y - 1.0, 10.0), (-0.1, 0.1, -1.0), 10, 8, 0.5) == (3, 2)
    assert cell_of_ray((x, y, 10.0), (0.0, 0.0, 1.0), 10, 8, 0.5) is None  # away from the floor
    assert cell_of_ray((-5.0, y, 10.0), (0.0, 0.0, -1.0), 10, 8, 0.5) is None  # off the map


def test_ir_bands_do_not_flicker_around_a_threshold() -> None:
    # Noise of ±10 mm around 300 mm: once red, it stays red.
    band: IrBand | None = None
    seen = []
    for mm in (305, 295, 302, 299, 310, 290, 306, 301, 320):
        band = ir_band(mm, band)
        seen.append(band)
    assert seen[0] is IrBand.CLOSE and set(seen[1:]) == {IrBand.NEAR}
    # Out of red only past the edge plus the hysteresis; straight in without it.
    assert ir_band(IR_NEAR_MM + IR_HYSTERESIS_MM - 1, IrBand.NEAR) is IrBand.NEAR
    assert ir_band(IR_NEAR_MM + IR_HYSTERESIS_MM, IrBand.NEAR) is IrBand.CLOSE
    assert ir_band(IR_NEAR_MM - 1, IrBand.CLEAR) is IrBand.NEAR
    assert ir_band(900, IrBand.NEAR) is IrBand.CLEAR
    assert ir_band(math.inf, IrBand.NEAR) is IrBand.NONE
    assert ir_band(610, IrBand.CLOSE) is IrBand.CLOSE and ir_band(610, None) is IrBand.CLEAR


def test_the_ir_drawing_shows_millimetres_and_keeps_every_label_inside() -> None:
    values = [293.0, 450.0, 120.0, math.inf, 302.0]
    svg = ir_svg(values, ir_bands(values))
    assert "FL 293 mm" in svg and "Rear 120 mm" in svg and "R —" in svg
    assert 'data-band="NEAR"' in svg
    for mm in (100.0, 800.0, math.inf):
        drawing = ir_svg([mm] * 5)
        for part in drawing.split('<text class="ir-label"')[1:]:
            y = float(part.split('y="')[1].split('"')[0])
            x = float(part.split('x="')[1].split('"')[0])
            assert 12 <= y <= 250 - 6 and 46 <= x <= 300 - 46, part
