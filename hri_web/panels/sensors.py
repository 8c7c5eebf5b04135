"""What the robot senses, for one viser client: front and rear cameras, the thermal image
with its °C colour scale, the depth view ``D_xy`` and the IR proximity drawing.

Images are JPEG-encoded by viser per client; ``SensorPanel.apply_frame`` is called by the
render thread at most at the console's video rate.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence

import numpy as np
import viser

from robot_bridge.types import SensorFrame, VideoFrame
from sim.imaging import colorize, depth_image, thermal_image, upscale

__all__ = [
    "IR_HYSTERESIS_MM",
    "IR_NAMES",
    "IR_NEAR_MM",
    "THERMAL_HIGH_K",
    "THERMAL_LOW_K",
    "IrBand",
    "SensorPanel",
    "ir_band",
    "ir_bands",
    "ir_svg",
    "thermal_scale_html",
]

THERMAL_LOW_K = 288.0
THERMAL_HIGH_K = 315.0
"""The thermal image's colour range in kelvin (14.9 °C … 41.9 °C; hotter saturates)."""
KELVIN_0C = 273.15
IR_NAMES = ("FL", "L", "Rear", "R", "FR")
"""The five IR rangers in ``SensorFrame.ir_mm`` order."""
IR_ANGLES_DEG = (45.0, 90.0, 180.0, -90.0, -45.0)
"""Each ranger's beam, counter-clockwise from straight ahead."""
IR_NEAR_MM = 300.0
"""Closer than this the ranger is drawn red (near); up to twice that, orange."""
IR_HYSTERESIS_MM = 40.0
"""A ranger leaves a nearer band only once it reads this much beyond the band's edge, so
a reading that wavers around 300 mm (sensor noise, ±5 mm) stays one colour."""
IR_MAX_MM = 800.0
_NO_CAMERA = np.full((120, 160, 3), 40, dtype=np.uint8)


def thermal_scale_html() -> str:
    """The thermal image's colour bar with °C ticks."""
    stops = colorize(np.linspace(THERMAL_LOW_K, THERMAL_HIGH_K, 8), THERMAL_LOW_K, THERMAL_HIGH_K)
    gradient = ", ".join(f"rgb({r},{g},{b})" for r, g, b in stops)
    low_c, high_c = THERMAL_LOW_K - KELVIN_0C, THERMAL_HIGH_K - KELVIN_0C
    ticks = "".join(
        f'<span style="position:absolute;left:{(c - low_c) / (high_c - low_c) * 100:.1f}%;'
        f'transform:translateX(-50%);white-space:nowrap">{c} °C</span>'
        for c in range(15, 45, 5)
        if low_c <= c <= high_c
    )
    return (
        '<div id="thermal-scale" style="font-size:11px;margin:2px 22px 14px 22px">'
        f'<div style="height:10px;border-radius:2px;background:linear-gradient(to right, '
        f'{gradient})"></div><div style="position:relative;height:12px">{ticks}</div></div>'
    )


class IrBand(enum.IntEnum):
    """How near a ranger's obstacle is: the colour of its beam."""

    NEAR = 0
    """Under ``IR_NEAR_MM``: red."""
    CLOSE = 1
    """Under twice that: orange."""
    CLEAR = 2
    """Farther: green."""
    NONE = 3
    """Nothing in range: grey."""


_BAND_COLOURS = {
    IrBand.NEAR: "#e02020",
    IrBand.CLOSE: "#f0a020",
    IrBand.CLEAR: "#30a050",
    IrBand.NONE: "#9aa0a6",
}
_EDGES = (IR_NEAR_MM, 2 * IR_NEAR_MM)
"""The upper edges of ``NEAR`` and ``CLOSE``."""


def ir_band(mm: float, previous: IrBand | None = None) -> IrBand:
    """The band of a reading of ``mm``, given the ranger's ``previous`` band: a reading goes
    into a nearer band as soon as it crosses that band's edge, but back out to a farther one
    only ``IR_HYSTERESIS_MM`` past the edge, so it never flickers about a threshold."""
    if not math.isfinite(mm):
        return IrBand.NONE
    plain: IrBand = (
        IrBand.NEAR if mm < _EDGES[0] else IrBand.CLOSE if mm < _EDGES[1] else IrBand.CLEAR
    )
    if previous is None or previous is IrBand.NONE or plain <= previous:
        return plain
    # Farther than the previous band's edge: leave it only once clearly past that edge.
    band: IrBand = previous
    while band < IrBand.CLEAR and mm >= _EDGES[band] + IR_HYSTERESIS_MM:
        band = IrBand(band + 1)
    return band


def ir_bands(ir_mm: Sequence[float], previous: Sequence[IrBand] | None = None) -> list[IrBand]:
    """``ir_band`` of each ranger."""
    before: Sequence[IrBand | None] = previous or [None] * len(ir_mm)
    return [ir_band(float(mm), band) for mm, band in zip(ir_mm, before, strict=False)]


def ir_svg(ir_mm: np.ndarray | None, bands: Sequence[IrBand] | None = None) -> str:
    """The robot seen from above (forward is up) with its five IR beams and readings in mm,
    coloured by ``bands`` (``ir_bands``; without them, by the readings alone)."""
    width, size, cx, cy = 300, 250, 150, 112
    parts = [
        f'<svg id="ir-proximity" viewBox="0 0 {width} {size}" width="100%" height="220" '
        'xmlns="http://www.w3.org/2000/svg" style="font-family:sans-serif">',
        f'<rect x="{cx - 22}" y="{cy - 28}" width="44" height="56" rx="6" fill="#2860d0"/>',
        f'<polygon points="{cx - 10},{cy - 20} {cx + 10},{cy - 20} {cx},{cy - 34}" fill="#fff"/>',
    ]
    values = [math.inf] * 5 if ir_mm is None else [float(v) for v in ir_mm[:5]]
    shown_bands = list(bands) if bands is not None else ir_bands(values)
    for name, angle, mm, band in zip(IR_NAMES, IR_ANGLES_DEG, values, shown_bands, strict=False):
        colour = _BAND_COLOURS[band]
        shown = IR_MAX_MM if not math.isfinite(mm) else min(mm, IR_MAX_MM)
        length = 20 + 40 * shown / IR_MAX_MM
        # Screen: forward is up (-y), counter-clockwise turns to the left (-x).
        rad = math.radians(angle)
        dx, dy = -math.sin(rad), -math.cos(rad)
        x0, y0 = cx + 30 * dx, cy + 34 * dy
        x1, y1 = cx + (30 + length) * dx, cy + (34 + length) * dy
        text = "—" if not math.isfinite(mm) else f"{mm:.0f} mm"
        near = "near" if band is IrBand.NEAR else "clear"
        parts.append(
            f'<line class="ir-beam ir-{near}" data-sensor="{name}" data-band="{band.name}" '
            f'x1="{x0:.0f}" y1="{y0:.0f}" '
            f'x2="{x1:.0f}" y2="{y1:.0f}" stroke="{colour}" stroke-width="9" '
            'stroke-linecap="round"/>'
        )
        # The label beyond the beam's end, kept inside the drawing (the rear one too).
        tx, ty = cx + (62 + length) * dx, cy + (50 + length) * dy
        tx, ty = min(max(tx, 46.0), width - 46.0), min(max(ty + 4, 12.0), size - 6.0)
        parts.append(
            f'<text class="ir-label" data-sensor="{name}" x="{tx:.0f}" y="{ty:.0f}" '
            f'text-anchor="middle" font-size="12" fill="{colour}">{name} {text}</text>'
        )
    parts.append("</svg>")
    return "".join(parts)


class SensorPanel:
    """The sensor views of one client, in ``gui`` (the current container)."""

    def __init__(self, gui: viser.GuiApi, *, jpeg_quality: int = 70) -> None:
        self.jpeg_quality = jpeg_quality
        self.front = gui.add_image(
            upscale(_NO_CAMERA, 2), label="Front camera", format="jpeg", jpeg_quality=jpeg_quality
        )
        self.rear = gui.add_image(
            upscale(_NO_CAMERA, 2), label="Rear camera", format="jpeg", jpeg_quality=jpeg_quality
        )
        blank = np.full((24, 32), THERMAL_LOW_K, dtype=np.float32)
        self.thermal = gui.add_image(
            upscale(thermal_image(blank, low=THERMAL_LOW_K, high=THERMAL_HIGH_K), 10),
            label="Thermal (°C)",
            format="jpeg",
            jpeg_quality=85,
        )
        self.thermal_scale = gui.add_html(thermal_scale_html())
        self.thermal_text = gui.add_markdown("Hottest: —")
        self.depth = gui.add_image(
            upscale(depth_image(np.zeros((24, 32), np.float32)), 10),
            label="Depth D_xy (near = bright, no return = magenta)",
            format="jpeg",
            jpeg_quality=85,
        )
        self.frames = 0
        self.videos = 0

    def apply_video(self, video: VideoFrame) -> None:
        """Show the cameras of one video frame (its thermal image too, where it has one)."""
        self.front.image = upscale(video.front, 2)
        if video.rear is not None:
            self.rear.image = upscale(video.rear, 2)
        if video.thermal_k is not None:
            self._show_thermal(video.thermal_k)
        self.videos += 1

    def apply_frame(self, frame: SensorFrame) -> None:
        """Show one sensor frame (its cameras too, from a driver that puts them there)."""
        if frame.front_camera is not None:
            self.front.image = upscale(frame.front_camera, 2)
        if frame.rear_camera is not None:
            self.rear.image = upscale(frame.rear_camera, 2)
        self._show_thermal(frame.thermal_k)
        self.depth.image = upscale(depth_image(frame.depth_mm), 10)
        self.frames += 1

    def _show_thermal(self, thermal_k: np.ndarray) -> None:
        kelvin = np.asarray(thermal_k, dtype=np.float32)
        self.thermal.image = upscale(
            thermal_image(kelvin, low=THERMAL_LOW_K, high=THERMAL_HIGH_K), 10
        )
        hottest = float(np.nanmax(kelvin)) - KELVIN_0C if kelvin.size else float("nan")
        self.thermal_text.content = f"Hottest in view: **{hottest:.1f} °C**"


class IrPanel:
    """The IR proximity drawing of one client."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self.view = gui.add_html(ir_svg(None))
        self._last: tuple[float, ...] | None = None
        self.bands: list[IrBand] | None = None
        """Each ranger's colour band now (with hysteresis: ``ir_band``)."""

    def apply_frame(self, frame: SensorFrame) -> None:
        """Redraw when a ranger's reading changed."""
        values = tuple(float(v) for v in frame.ir_mm[:5])
        if values != self._last:
            self._last = values
            self.bands = ir_bands(values, self.bands)
            self.view.content = ir_svg(frame.ir_mm, self.bands)
