"""What a scene says about heat: warm objects that can pass for a person, cooled and partly
buried victims, and the thermal sensor (scene options, ``docs/scenes.md``).

A scene without these options renders exactly as before (the shipped A, B and C): hot objects
``H`` at 360 K, victims at 307 K, an ideal sensor (blackbody sources, σ 0.15 K). The options:

- ``HeatSource`` on an ``H`` cell: a ``hot`` object (pipe, embers far above the human band,
  the default), or one *inside* the human band: a warm ``pipe``, a ``radiator``, ``embers``
  cooling under ash — each with its size, height above the floor, temperature and emissivity;
- ``VictimHeat`` on a ``V`` or ``v`` cell: its skin temperature (a cooled victim) and the
  share of the body exposed (a partly buried one);
- ``ThermalOptions.sensor``: ``ideal`` (today's) or ``mlx90640``, a real 32 × 24 thermopile
  array: noise of its NETD, a fixed per-pixel offset pattern, and every source seen through
  its emissivity (a source of emissivity ε at T reads ``(ε T⁴ + (1 − ε) T_room⁴)^¼``: it
  reflects the room for the rest — the total-radiance approximation of the 8–14 µm band).

numpy-free data and checks only; ``sim.sensors.thermal`` renders them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "HEAT_KINDS",
    "SENSORS",
    "HeatKind",
    "HeatSource",
    "SensorModel",
    "ThermalOptions",
    "VictimHeat",
    "apparent_k",
]


@dataclass(frozen=True, slots=True)
class HeatKind:
    """The defaults of one kind of warm object (sizes in metres, temperatures in kelvin)."""

    width_m: float
    height_m: float
    bottom_m: float
    temp_k: float
    emissivity: float
    """Under the ``mlx90640`` sensor; the ``ideal`` sensor treats every source as black."""
    what: str


HEAT_KINDS: dict[str, HeatKind] = {
    "hot": HeatKind(0.30, 0.20, 0.0, 360.0, 0.95, "hot pipe or embers, far above the band"),
    "pipe": HeatKind(0.90, 0.10, 0.20, 309.0, 0.95, "a warm water pipe across the cell"),
    "radiator": HeatKind(0.70, 0.50, 0.10, 308.0, 0.93, "a radiator left on low or cooling"),
    "embers": HeatKind(0.45, 0.15, 0.0, 311.0, 0.90, "a heap of embers cooling under ash"),
}
"""Warm-object kinds of the ``heat`` option; every kind but ``hot`` lies in the human band
(303–313 K) as the ``ideal`` sensor sees it, and still does through its emissivity."""

SKIN_EMISSIVITY = 0.98
"""Human skin in the thermal infrared (about 0.98; ``mlx90640`` sensor only)."""
SKIN_K = 307.0
"""A victim's skin by default (34 °C)."""


@dataclass(frozen=True, slots=True)
class SensorModel:
    """One thermal sensor: NETD (σ of per-frame pixel noise, K), σ of the fixed per-pixel
    offsets (K), and whether sources are seen through their emissivity."""

    noise_k: float
    offset_k: float
    radiometric: bool
    what: str


SENSORS: dict[str, SensorModel] = {
    "ideal": SensorModel(0.15, 0.0, False, "today's: black sources, white noise"),
    "mlx90640": SensorModel(
        0.25,
        0.20,
        True,
        "MLX90640-class array: NETD 0.1 K at 1 Hz, about 0.25 K at 8 Hz; "
        "residual offsets after calibration; emissivities",
    ),
}


@dataclass(frozen=True, slots=True)
class HeatSource:
    """A warm object on an ``H`` cell: its kind and any of the kind's defaults overridden."""

    x: int
    y: int
    kind: str = "hot"
    temp_k: float | None = None
    emissivity: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in HEAT_KINDS:
            raise ValueError(
                f"heat kind {self.kind!r} is unknown; the kinds are {', '.join(HEAT_KINDS)}"
            )
        _check_temp("temp_k", self.temp_k)
        _check_emissivity(self.emissivity)

    @property
    def spec(self) -> HeatKind:
        """The kind's defaults."""
        return HEAT_KINDS[self.kind]

    def text(self) -> str:
        """The option's value as a scene file writes it."""
        out = f"{self.x} {self.y} {self.kind}"
        if self.temp_k is not None:
            out += f" temp_k={self.temp_k!r}"
        if self.emissivity is not None:
            out += f" emissivity={self.emissivity!r}"
        return out


@dataclass(frozen=True, slots=True)
class VictimHeat:
    """A victim's heat on a ``V`` or ``v`` cell: skin temperature (a cooled victim reads
    lower) and the share of the body exposed (``None``: the cell's default, the whole
    0.6 × 0.3 m body for ``V``, a 0.15 × 0.12 m patch for ``v``); ``emissivity`` of skin."""

    x: int
    y: int
    skin_k: float | None = None
    exposed: float | None = None
    emissivity: float | None = None

    def __post_init__(self) -> None:
        _check_temp("skin_k", self.skin_k)
        if self.exposed is not None and not (math.isfinite(self.exposed) and 0 < self.exposed <= 1):
            raise ValueError(
                f"exposed={self.exposed!r}: the share of the body in view, above 0 and at most 1"
            )
        _check_emissivity(self.emissivity)

    def text(self) -> str:
        """The option's value as a scene file writes it."""
        out = f"{self.x} {self.y}"
        for key in ("skin_k", "exposed", "emissivity"):
            value = getattr(self, key)
            if value is not None:
                out += f" {key}={value!r}"
        return out


@dataclass(frozen=True, slots=True)
class ThermalOptions:
    """A scene's heat options; the defaults render as the shipped scenes always have."""

    sensor: str = "ideal"
    noise_k: float | None = None
    """σ of the per-frame pixel noise, K (``None``: the sensor's NETD)."""
    sources: tuple[HeatSource, ...] = ()
    victims: tuple[VictimHeat, ...] = ()

    def __post_init__(self) -> None:
        if self.sensor not in SENSORS:
            raise ValueError(
                f"thermal_sensor {self.sensor!r} is unknown; the sensors are {', '.join(SENSORS)}"
            )
        if self.noise_k is not None and not (math.isfinite(self.noise_k) and self.noise_k >= 0):
            raise ValueError(f"thermal_noise_k={self.noise_k!r}: σ in kelvin, a number ≥ 0")
        cells = [(s.x, s.y) for s in self.sources] + [(v.x, v.y) for v in self.victims]
        if len(set(cells)) != len(cells):
            raise ValueError("a cell has two heat options; give each cell one")

    @property
    def model(self) -> SensorModel:
        """The sensor's figures."""
        return SENSORS[self.sensor]

    @property
    def is_default(self) -> bool:
        """Whether nothing is set (the scene renders as ever)."""
        return self == ThermalOptions()

    def source_at(self, x: int, y: int) -> HeatSource | None:
        """The ``heat`` option of a cell, if any."""
        return next((s for s in self.sources if (s.x, s.y) == (x, y)), None)

    def victim_at(self, x: int, y: int) -> VictimHeat | None:
        """The ``victim`` option of a cell, if any."""
        return next((v for v in self.victims if (v.x, v.y) == (x, y)), None)


def apparent_k(temp_k: float, emissivity: float, ambient_k: float) -> float:
    """What a thermopile reads off a grey surface at ``temp_k`` reflecting a room at
    ``ambient_k`` (total-radiance approximation); a black body (1) reads its own."""
    if emissivity == 1.0:
        return float(temp_k)
    return float((emissivity * temp_k**4 + (1 - emissivity) * ambient_k**4) ** 0.25)


def _check_temp(key: str, value: float | None) -> None:
    if value is not None and not (math.isfinite(value) and 200.0 <= value <= 1500.0):
        raise ValueError(f"{key}={value!r}: kelvin, from 200 to 1500 (a room is about 293)")


def _check_emissivity(value: float | None) -> None:
    if value is not None and not (math.isfinite(value) and 0 < value <= 1):
        raise ValueError(
            f"emissivity={value!r}: above 0 and at most 1 (skin 0.98, bare metal ~0.1)"
        )
