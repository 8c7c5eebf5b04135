"""Reading and writing scene files (SCENES.md, version 1), with errors that point at the text.

A file is UTF-8: header lines ``# key: value`` first, then the grid, one row per line, row 0
north. Unknown keys, bad values and bad cells are errors naming the file, the 1-based line
and column, and the offending key or character.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import NoReturn, TypeVar

import numpy as np

from sim.errors import SceneFormatError
from sim.geometry import Heading, Pose
from sim.scene import CELL_CHARS, DEFAULT_CELL_M, CellKind, Scene
from sim.scene_heat_io import HEAT_KEYS, HEAT_REPEATABLE, format_heat, parse_heat

__all__ = [
    "SHIPPED_SCENES",
    "format_scene",
    "load_scene",
    "parse_scene",
    "resolve_scene",
    "save_scene",
    "shipped_scene_path",
]

SHIPPED_SCENES = ("A", "B", "C")
"""The benchmark scenes that ship inside the package (``sim/scenes/``)."""

_KEYS = ("scene", "cell_m", "start", "seed", *HEAT_KEYS)
_REPEATABLE = {"start", *HEAT_REPEATABLE}
_Number = TypeVar("_Number")


def parse_scene(text: str, *, path: str | Path | None = None) -> Scene:
    """Parse the text of a scene file; ``path`` only names the source in errors."""

    def fail(message: str, line: int | None = None, column: int | None = None) -> NoReturn:
        raise SceneFormatError(message, path=path, line=line, column=column)

    headers: dict[str, list[tuple[int, int, str]]] = {}
    rows: list[tuple[int, str]] = []
    lines = text.split("\n")
    # A final newline (or several) ends the file; blank lines inside it are errors.
    while lines and lines[-1].strip("\r") == "":
        lines.pop()
    for number, raw in enumerate(lines, start=1):
        line = raw[:-1] if raw.endswith("\r") else raw
        if line.startswith("# "):
            if rows:
                fail(
                    "header line after the grid has begun; move every '# key: value' line "
                    "above the first grid row",
                    number,
                    1,
                )
            body = line[2:]
            raw_key, sep, value = body.partition(":")
            key = raw_key.strip()
            value_column = 2 + len(raw_key) + 1 + (len(value) - len(value.lstrip())) + 1
            if not sep:
                fail(f"header {body!r} has no ':'; write it as '# key: value'", number, 3)
            if key not in _KEYS:
                fail(
                    f"unknown header key {key!r}; the keys are {', '.join(_KEYS)}",
                    number,
                    3,
                )
            if key in headers and key not in _REPEATABLE:
                first = headers[key][0][0]
                fail(f"header key {key!r} given twice (first on line {first})", number, 3)
            headers.setdefault(key, []).append((number, value_column, value.strip()))
            continue
        if line == "":
            if rows:
                fail("blank line inside the grid; remove it", number, 1)
            fail("blank line before the grid; remove it", number, 1)
        for column, char in enumerate(line, start=1):
            if char not in CELL_CHARS:
                hint = ""
                if char == " " and line.startswith("#"):
                    hint = " (a header needs '# ' at the very start of the line)"
                elif column == 2 and line.startswith("#") and ":" in line:
                    hint = " (this looks like a header: write '# key: value' with a space)"
                fail(
                    f"unknown cell character {char!r}; cells are {' '.join(CELL_CHARS)}{hint}",
                    number,
                    column,
                )
        if rows and len(line) != len(rows[0][1]):
            fail(
                f"grid row is {len(line)} cells wide but the first row (line {rows[0][0]}) "
                f"is {len(rows[0][1])}; every row must have the same width",
                number,
                min(len(line), len(rows[0][1])) + 1,
            )
        rows.append((number, line))

    if "scene" not in headers:
        fail("missing header '# scene: NAME'; add it above the grid", 1, 1)
    name_line, name_column, name = headers["scene"][0]
    if not name:
        fail("header 'scene' is empty; give the scene a name", name_line, name_column)

    def header_value(key: str, convert: Callable[[str], _Number], problem: str) -> _Number | None:
        """The value of header ``key`` as ``convert`` reads it (``None`` if not given)."""
        if key not in headers:
            return None
        line_no, col, value = headers[key][0]
        try:
            return convert(value)
        except ValueError:
            fail(f"{key} {value!r} {problem}", line_no, col)

    cell_m = header_value("cell_m", float, "is not a number of metres, e.g. 0.9165")
    if cell_m is None:
        cell_m = DEFAULT_CELL_M
    elif not math.isfinite(cell_m) or cell_m <= 0:
        line_no, col, value = headers["cell_m"][0]
        fail(f"cell_m {value!r} must be a positive number of metres", line_no, col)
    seed = header_value("seed", int, "is not an integer")

    if not rows:
        fail("the file has no grid rows; add the grid below the headers", len(lines) + 1, 1)
    grid = np.array([[CellKind.from_char(c) for c in row] for _, row in rows], dtype=np.uint8)
    height, width = grid.shape

    if "start" not in headers:
        fail("missing header '# start: x y heading'; give at least one start", 1, 1)
    starts: list[Pose] = []
    for line_no, col, value in headers["start"]:
        parts = value.split()
        if len(parts) != 3:
            fail(
                f"start {value!r} must be 'x y heading', e.g. '# start: 1 18 N'",
                line_no,
                col,
            )
        try:
            x, y = int(parts[0]), int(parts[1])
        except ValueError:
            fail(f"start {value!r}: x and y must be integers", line_no, col)
        try:
            heading = Heading.parse(parts[2])
        except ValueError as err:
            fail(f"start {value!r}: {err}", line_no, col)
        if not (0 <= x < width and 0 <= y < height):
            fail(
                f"start {value!r} lies outside the {width}×{height} grid "
                f"(x 0..{width - 1}, y 0..{height - 1})",
                line_no,
                col,
            )
        kind = CellKind(int(grid[y, x]))
        if kind is not CellKind.OPEN:
            fail(
                f"start {value!r} is on a {kind.char!r} cell; a start must be open floor '.'",
                line_no,
                col,
            )
        pose = Pose(x, y, heading)
        if pose in starts:
            fail(f"start {value!r} is given twice", line_no, col)
        starts.append(pose)

    thermal = parse_heat(headers, grid, fail)
    return Scene(
        name=name, grid=grid, starts=tuple(starts), cell_m=cell_m, seed=seed, thermal=thermal
    )


def format_scene(scene: Scene) -> str:
    """The text of a scene file for ``scene``; ``parse_scene`` reads it back equal."""
    lines = [f"# scene: {scene.name}", f"# cell_m: {scene.cell_m!r}"]
    lines += [f"# start: {start}" for start in scene.starts]
    if scene.seed is not None:
        lines.append(f"# seed: {scene.seed}")
    lines += format_heat(scene.thermal)
    lines += scene.rows()
    return "\n".join(lines) + "\n"


def load_scene(path: str | Path) -> Scene:
    """Load a scene file; ``SceneFormatError`` names the file, line and column of a fault."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise SceneFormatError(
            "no such scene file; give a path to a .txt scene or one of "
            + ", ".join(SHIPPED_SCENES),
            path=path,
        ) from None
    except OSError as err:
        raise SceneFormatError(f"cannot read the file: {err.strerror}", path=path) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data[: err.start].count(b"\n") + 1
        column = err.start - (data.rfind(b"\n", 0, err.start) + 1) + 1
        raise SceneFormatError(
            f"byte 0x{data[err.start]:02x} is not UTF-8; save the file as UTF-8",
            path=path,
            line=line,
            column=column,
        ) from None
    if text.startswith("\ufeff"):
        text = text[1:]
    return parse_scene(text, path=path)


def save_scene(scene: Scene, path: str | Path) -> Path:
    """Write ``scene`` to ``path`` (UTF-8, ``\\n`` line ends) and return the path."""
    path = Path(path)
    path.write_text(format_scene(scene), encoding="utf-8", newline="\n")
    return path


def shipped_scene_path(name: str) -> Path:
    """The path of a scene that ships in the package (``A``, ``B`` or ``C``)."""
    if name not in SHIPPED_SCENES:
        raise SceneFormatError(
            f"there is no shipped scene {name!r}; the shipped scenes are "
            + ", ".join(SHIPPED_SCENES),
            path=name,
        )
    return Path(str(resources.files("sim") / "scenes" / f"{name}.txt"))


def resolve_scene(spec: str | Path) -> Scene:
    """A shipped scene by name (``A``, ``B``, ``C``) or a scene file by path."""
    if isinstance(spec, str) and spec in SHIPPED_SCENES:
        return load_scene(shipped_scene_path(spec))
    return load_scene(spec)
