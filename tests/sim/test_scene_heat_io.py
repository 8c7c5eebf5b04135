"""The heat options of a scene file: they round-trip, and every bad one is an error naming
the file, the line, the column and the field (docs/scenes.md, "Heat options")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import sim
from sim.heat import HeatSource, ThermalOptions, VictimHeat

BASE = """\
# scene: heat
# start: 0 0 N
# thermal_sensor: mlx90640
# thermal_noise_k: 0.2
# heat: 2 0 radiator temp_k=309.5
# heat: 3 1 pipe
# victim: 3 0 skin_k=301 exposed=0.4
# victim: 1 1 emissivity=0.97
..HV
.v.H
"""


def test_options_parse_and_round_trip(tmp_path: Path):
    scene = sim.parse_scene(BASE)
    assert scene.thermal == ThermalOptions(
        sensor="mlx90640",
        noise_k=0.2,
        sources=(HeatSource(2, 0, "radiator", temp_k=309.5), HeatSource(3, 1, "pipe")),
        victims=(VictimHeat(3, 0, skin_k=301.0, exposed=0.4), VictimHeat(1, 1, emissivity=0.97)),
    )
    path = sim.save_scene(scene, tmp_path / "s.txt")
    assert sim.load_scene(path) == scene
    assert sim.load_scene(path) != sim.parse_scene(BASE.replace("temp_k=309.5", "temp_k=309"))


def test_the_shipped_scenes_have_no_options_and_still_round_trip_byte_for_byte():
    for name in sim.SHIPPED_SCENES:
        path = sim.shipped_scene_path(name)
        scene = sim.load_scene(path)
        assert scene.thermal.is_default
        assert sim.format_scene(scene) == path.read_text(encoding="utf-8")


@pytest.mark.parametrize(
    ("old", "new", "line", "column", "words"),
    [
        ("thermal_sensor: mlx90640", "thermal_sensor: flir", 3, 19, "thermal_sensor 'flir'"),
        ("thermal_noise_k: 0.2", "thermal_noise_k: loud", 4, 20, "thermal_noise_k 'loud'"),
        ("thermal_noise_k: 0.2", "thermal_noise_k: -1", 4, 20, "≥ 0"),
        ("heat: 2 0 radiator", "heat: 0 0 radiator", 5, 9, "heat options go on 'H' cells"),
        ("heat: 2 0 radiator", "heat: 2 0 stove", 5, 13, "kind 'stove' is unknown"),
        ("heat: 3 1 pipe", "heat: 3 1", 6, 9, "give the kind"),
        ("heat: 3 1 pipe", "heat: 3 1 pipe temp=3", 6, 18, "'temp=3' is not a field"),
        ("temp_k=309.5", "temp_k=warm", 5, 29, "temp_k 'warm' is not a number"),
        ("temp_k=309.5", "temp_k=5000", 5, 9, "temp_k=5000.0: kelvin"),
        ("temp_k=309.5", "temp_k=1 temp_k=2", 5, 31, "field 'temp_k' given twice"),
        ("heat: 3 1 pipe", "heat: 9 9 pipe", 6, 9, "outside the 4×2 grid"),
        ("heat: 3 1 pipe", "heat: x 1 pipe", 6, 9, "x and y must be integers"),
        ("victim: 3 0 skin_k", "victim: 2 0 skin_k", 7, 11, "victim options go on 'V' or 'v'"),
        ("exposed=0.4", "exposed=0", 7, 11, "exposed=0.0: the share of the body"),
        ("emissivity=0.97", "emissivity=1.5", 8, 11, "emissivity=1.5: above 0"),
        ("victim: 1 1", "victim: 3 0", 8, 11, "already has heat options (line 7)"),
    ],
)
def test_a_bad_option_names_file_line_column_and_field(
    tmp_path: Path, old: str, new: str, line: int, column: int, words: str
):
    assert old in BASE
    path = tmp_path / "bad.txt"
    path.write_text(BASE.replace(old, new, 1), encoding="utf-8")
    with pytest.raises(sim.SceneFormatError) as caught:
        sim.load_scene(path)
    error = caught.value
    assert (error.path, error.line, error.column) == (str(path), line, column), str(error)
    assert words in error.message
    assert str(error).startswith(f"{path}:{line}:{column}: ")


def test_an_option_line_given_twice_where_only_one_is_allowed():
    text = BASE.replace(
        "# thermal_noise_k: 0.2\n", "# thermal_noise_k: 0.2\n# thermal_noise_k: 1\n"
    )
    with pytest.raises(sim.SceneFormatError, match=r":5:3: header key 'thermal_noise_k' given"):
        sim.parse_scene(text)


def test_a_scene_built_in_code_refuses_an_option_on_the_wrong_cell():
    grid = np.zeros((1, 3), dtype=np.uint8)
    grid[0, 2] = int(sim.CellKind.HOT)
    start = (sim.Pose(0, 0, sim.Heading.N),)
    sim.Scene("ok", grid, start, thermal=ThermalOptions(sources=(HeatSource(2, 0, "pipe"),)))
    with pytest.raises(ValueError, match=r"heat option at 1 0 needs a 'H' cell"):
        sim.Scene("bad", grid, start, thermal=ThermalOptions(sources=(HeatSource(1, 0),)))
    with pytest.raises(ValueError, match=r"victim option at 2 0 needs a 'V' or 'v' cell"):
        sim.Scene("bad", grid, start, thermal=ThermalOptions(victims=(VictimHeat(2, 0),)))
    with pytest.raises(ValueError, match="heat kind 'stove' is unknown"):
        HeatSource(2, 0, "stove")
