"""The heat options of a scene file (``docs/scenes.md``, "Heat options"): reading them from
the header lines with errors naming the line, column and field, and writing them back.

    # thermal_sensor: mlx90640
    # thermal_noise_k: 0.2
    # heat: 5 3 radiator temp_k=309.5 emissivity=0.9
    # victim: 12 7 skin_k=301 exposed=0.4
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NoReturn

import numpy as np

from sim.heat import HEAT_KINDS, SENSORS, HeatSource, ThermalOptions, VictimHeat
from sim.scene import CellKind

__all__ = ["HEAT_KEYS", "format_heat", "parse_heat"]

HEAT_KEYS = ("thermal_sensor", "thermal_noise_k", "heat", "victim")
"""Header keys of the heat options (``heat`` and ``victim`` repeat, one per cell)."""
HEAT_REPEATABLE = {"heat", "victim"}

_FIELDS = {"heat": ("temp_k", "emissivity"), "victim": ("skin_k", "exposed", "emissivity")}
_EXAMPLE = {"heat": "'# heat: 5 3 pipe temp_k=309'", "victim": "'# victim: 12 7 skin_k=301'"}

Fail = Callable[[str, int | None, int | None], NoReturn]
Header = tuple[int, int, str]


def parse_heat(headers: dict[str, list[Header]], grid: np.ndarray, fail: Fail) -> ThermalOptions:
    """The ``ThermalOptions`` of the header lines (line, value column, value) by key."""
    sensor = "ideal"
    if "thermal_sensor" in headers:
        line, col, value = headers["thermal_sensor"][0]
        if value not in SENSORS:
            fail(
                f"thermal_sensor {value!r} is unknown; give one of {', '.join(SENSORS)}", line, col
            )
        sensor = value
    noise: float | None = None
    if "thermal_noise_k" in headers:
        line, col, value = headers["thermal_noise_k"][0]
        try:
            noise = float(value)
        except ValueError:
            noise = math.nan
        if not (math.isfinite(noise) and noise >= 0):
            fail(f"thermal_noise_k {value!r}: σ in kelvin, a number ≥ 0, e.g. 0.15", line, col)
    sources = tuple(_entry("heat", h, grid, fail) for h in headers.get("heat", []))
    victims = tuple(_entry("victim", h, grid, fail) for h in headers.get("victim", []))
    seen: dict[tuple[int, int], int] = {}
    for key in ("heat", "victim"):
        for (line, col, _), item in zip(
            headers.get(key, []), sources if key == "heat" else victims, strict=True
        ):
            cell = (item.x, item.y)
            if cell in seen:
                fail(
                    f"{key} {item.x} {item.y}: the cell already has heat options (line "
                    f"{seen[cell]}); give each cell one line",
                    line,
                    col,
                )
            seen[cell] = line
    return ThermalOptions(
        sensor=sensor,
        noise_k=noise,
        sources=tuple(s for s in sources if isinstance(s, HeatSource)),
        victims=tuple(v for v in victims if isinstance(v, VictimHeat)),
    )


def _entry(key: str, header: Header, grid: np.ndarray, fail: Fail) -> HeatSource | VictimHeat:
    line, col, value = header
    tokens: list[tuple[int, str]] = []  # (column, text)
    at = 0
    for text in value.split():
        at = value.index(text, at)
        tokens.append((col + at, text))
        at += len(text)
    if len(tokens) < 2:
        fail(f"{key} {value!r} must start with 'x y', e.g. {_EXAMPLE[key]}", line, col)
    try:
        x, y = int(tokens[0][1]), int(tokens[1][1])
    except ValueError:
        fail(f"{key} {value!r}: x and y must be integers, e.g. {_EXAMPLE[key]}", line, col)
    height, width = grid.shape
    if not (0 <= x < width and 0 <= y < height):
        fail(f"{key} {value!r}: cell {x} {y} lies outside the {width}×{height} grid", line, col)
    kind = CellKind(int(grid[y, x]))
    rest = tokens[2:]
    heat_kind = "hot"
    if key == "heat":
        if kind is not CellKind.HOT:
            fail(
                f"heat {value!r}: cell {x} {y} is {kind.char!r}; heat options go on 'H' cells",
                line,
                col,
            )
        if not rest or "=" in rest[0][1]:
            fail(
                f"heat {value!r}: give the kind after 'x y', one of {', '.join(HEAT_KINDS)}",
                line,
                rest[0][0] if rest else col,
            )
        heat_col, heat_kind = rest[0]
        if heat_kind not in HEAT_KINDS:
            fail(
                f"heat {value!r}: kind {heat_kind!r} is unknown; the kinds are "
                f"{', '.join(HEAT_KINDS)}",
                line,
                heat_col,
            )
        rest = rest[1:]
    elif kind not in (CellKind.VICTIM, CellKind.BURIED_VICTIM):
        fail(
            f"victim {value!r}: cell {x} {y} is {kind.char!r}; victim options go on 'V' or "
            "'v' cells",
            line,
            col,
        )
    values: dict[str, float] = {}
    for at_col, text in rest:
        field, sep, number = text.partition("=")
        if not sep or field not in _FIELDS[key]:
            fail(
                f"{key} {value!r}: {text!r} is not a field; the fields are "
                f"{', '.join(f + '=NUMBER' for f in _FIELDS[key])}",
                line,
                at_col,
            )
        if field in values:
            fail(f"{key} {value!r}: field {field!r} given twice", line, at_col)
        try:
            values[field] = float(number)
        except ValueError:
            fail(
                f"{key} {value!r}: {field} {number!r} is not a number",
                line,
                at_col + len(field) + 1,
            )
    try:
        if key == "heat":
            return HeatSource(x, y, heat_kind, values.get("temp_k"), values.get("emissivity"))
        return VictimHeat(
            x, y, values.get("skin_k"), values.get("exposed"), values.get("emissivity")
        )
    except ValueError as err:
        fail(f"{key} {value!r}: {err}", line, col)


def format_heat(options: ThermalOptions) -> list[str]:
    """The header lines of ``options`` (none for the defaults), in the order parsed."""
    lines = []
    if options.sensor != "ideal":
        lines.append(f"# thermal_sensor: {options.sensor}")
    if options.noise_k is not None:
        lines.append(f"# thermal_noise_k: {options.noise_k!r}")
    lines += [f"# heat: {s.text()}" for s in options.sources]
    lines += [f"# victim: {v.text()}" for v in options.victims]
    return lines
