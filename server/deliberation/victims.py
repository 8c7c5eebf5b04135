"""Victim identification from the thermal image: the paper's ``p = f(h, s)`` (Sec. IV-C).

``h`` says whether a human heat signature is in view, ``s`` how large the heat region is; the
probability ``p`` that a victim is ahead grows with both. Above 0.7 the robot tags the victim
itself, below 0.3 it dismisses the heat, in between it asks the operator (PAPER.md). The
paper gives no formula for ``f`` and no numbers; ours are in ``VictimParams``, each with its
reason.

What a frame means (``docs/scenes.md``, the same for the simulator and a serial robot): a
thermopile array, ``rows × cols`` pixels (24 × 32 on the simulated and the reference robot),
kelvin, row 0 at the top, column 0 at the left, looking straight ahead and level; its pixels
divide the horizontal field of view into equal angles.
"""

from __future__ import annotations

import enum
import math
import numbers
from dataclasses import dataclass

import numpy as np

from server.deliberation.checks import check_number

__all__ = [
    "HeatEstimate",
    "VictimCall",
    "VictimParams",
    "call",
    "estimate_victim",
    "human_band",
]


class VictimCall(enum.Enum):
    """What to do about the heat in view, decided from ``p`` (PAPER.md)."""

    TAG = "tag"
    """``p > tag_above``: a victim for sure; the robot tags it itself."""
    ASK = "ask"
    """``dismiss_below ≤ p ≤ tag_above``: uncertain; the operator decides (HC, level 2)."""
    DISMISS = "dismiss"
    """``p < dismiss_below``: no victim; nothing to report."""


@dataclass(frozen=True, slots=True)
class VictimParams:
    """The numbers of ``f(h, s)``. Ours unless noted: the paper gives only the two thresholds.

    ``f`` is a logistic curve in the logarithm of the region's share of the image,

        p = h · 1 / (1 + exp(−(ln s − ln size_mid) / size_spread)),

    because the image of a person shrinks with the square of the distance: a log scale treats
    "twice as far" the same at any range, and the curve rises from 0 (a speck) to 1 (a body
    filling the view). ``p`` is 0 without a human signature and grows with ``s``.

    Attributes:
        human_low_k, human_high_k: the human heat band, 303–313 K (30–40 °C). Skin in a cool
            room reads 30–35 °C on a thermopile; a feverish or exposed body up to 40 °C.
            The room (293 K) and a person-shaped decoy (at room temperature) stay below it.
            A pixel only partly covered by a person mixes the two (at 293 K ambient and 307 K
            skin, more than 70 % covered is in the band), so the band edge also decides how
            much of a region's rim counts.
        hot_k: a pixel above this is a hot object, not a person, 323 K (50 °C): no living
            body is that warm; pipes and embers are far above it (360 K in the simulator).
            Pixels between ``human_high_k`` and ``hot_k`` belong to no class: the blurred rim
            of something hotter than a person.
        min_pixels: the smallest connected human-band region that is a heat signature
            (``h``), 4 pixels: one or two warm pixels are noise, a reflection or a dead
            pixel; a mostly buried victim one cell away shows 12 pixels, three times more.
        size_mid: the region share ``s`` at which ``p = 0.5``, 0.016 (12 of 768 pixels):
            what a mostly buried victim (0.15 × 0.12 m of exposed body, 0.35 m high) shows in
            the simulator from the adjacent cell — the very case the operator should decide,
            so it sits in the middle of the operator's band.
        size_spread: how fast ``p`` rises, in natural-log units of ``s``, 1.0: ``p`` crosses
            0.3 at ``size_mid / 2.33`` and 0.7 at ``size_mid × 2.33`` (shares 0.0069–0.037,
            5–28 of 768 pixels), a factor 2.3 of margin either side of the buried victim. A
            visible victim (a 0.6 × 0.3 m body) one cell away fills 260 pixels, p = 0.96;
            two cells away 72 pixels, p = 0.85: both tagged. Three cells away (24 pixels,
            p = 0.66) it is asked about, four (12, p = 0.49) too; a buried victim two cells
            away (4 pixels, p = 0.24) is dismissed until the robot comes closer.
        fov_deg: the camera's horizontal field of view, 55° (the simulator's and the
            reference robot's thermopile array), for ``HeatEstimate.bearing_rad``.
        tag_above, dismiss_below: the paper's thresholds, 0.7 and 0.3.
    """

    human_low_k: float = 303.0
    human_high_k: float = 313.0
    hot_k: float = 323.0
    min_pixels: int = 4
    size_mid: float = 0.016
    size_spread: float = 1.0
    fov_deg: float = 55.0
    tag_above: float = 0.7
    dismiss_below: float = 0.3

    def __post_init__(self) -> None:
        for name in (
            "human_low_k",
            "human_high_k",
            "hot_k",
            "size_mid",
            "size_spread",
            "fov_deg",
            "tag_above",
            "dismiss_below",
        ):
            check_number("VictimParams", name, getattr(self, name))
        if self.human_low_k <= 0:
            raise ValueError(
                f"VictimParams.human_low_k = {self.human_low_k!r}: temperatures are kelvin, "
                "> 0 (the human band is about 303–313 K)"
            )
        if not self.human_low_k < self.human_high_k < self.hot_k:
            raise ValueError(
                f"VictimParams: human_low_k = {self.human_low_k!r}, human_high_k = "
                f"{self.human_high_k!r}, hot_k = {self.hot_k!r} must rise strictly "
                "(the human band, then hotter than any person)"
            )
        if isinstance(self.min_pixels, bool) or not isinstance(self.min_pixels, int):
            raise ValueError(
                f"VictimParams.min_pixels = {self.min_pixels!r}: must be a whole number of pixels"
            )
        if self.min_pixels < 1:
            raise ValueError(
                f"VictimParams.min_pixels = {self.min_pixels!r}: must be at least 1 pixel"
            )
        if not 0 < self.size_mid < 1:
            raise ValueError(
                f"VictimParams.size_mid = {self.size_mid!r}: a share of the image, "
                "between 0 and 1 exclusive"
            )
        if self.size_spread <= 0:
            raise ValueError(
                f"VictimParams.size_spread = {self.size_spread!r}: must be > 0 "
                "(p must grow with the region's size)"
            )
        if not 0 < self.fov_deg < 180:
            raise ValueError(
                f"VictimParams.fov_deg = {self.fov_deg!r}: a field of view in degrees, "
                "between 0 and 180 exclusive"
            )
        if not 0 < self.dismiss_below < self.tag_above < 1:
            raise ValueError(
                f"VictimParams: dismiss_below = {self.dismiss_below!r} and tag_above = "
                f"{self.tag_above!r} must satisfy 0 < dismiss_below < tag_above < 1 "
                "(the paper's are 0.3 and 0.7)"
            )


@dataclass(frozen=True, slots=True)
class HeatEstimate:
    """What the thermal image says about a victim ahead, and the figures ``p`` rests on.

    ``human`` is ``h``: a connected human-band region of at least ``min_pixels``; ``size`` is
    ``s``: the share of the image's pixels in the largest human-band region, ``0 … 1``
    (measured even when it is too small for ``h``; 0 when no pixel is in the band); ``p`` is
    ``f(h, s)``, 0 without ``h``; ``column`` the region's centroid column (``0 … cols − 1``)
    and ``bearing_rad`` its angle from the optical axis, positive to the left (both ``None``
    without ``h``); ``hot_object`` whether any pixel is hotter than ``hot_k``.
    """

    human: bool
    size: float
    p: float
    column: float | None
    bearing_rad: float | None
    hot_object: bool


def _check_image(thermal_k: object) -> np.ndarray:
    if not isinstance(thermal_k, np.ndarray):
        raise ValueError(
            f"thermal_k must be a numpy array (kelvin), got {type(thermal_k).__name__}"
        )
    if thermal_k.ndim != 2 or thermal_k.size == 0:
        raise ValueError(
            f"thermal_k has shape {thermal_k.shape}: expected rows × columns "
            "(the simulator and the reference robot send 24 × 32)"
        )
    if thermal_k.dtype.kind != "f":
        raise ValueError(
            f"thermal_k has dtype {thermal_k.dtype}: expected float kelvin "
            "(convert raw counts to kelvin first)"
        )
    image = thermal_k.astype(np.float64, copy=False)
    if not np.isfinite(image).all():
        raise ValueError(
            f"thermal_k holds {int(np.count_nonzero(~np.isfinite(image)))} NaN or infinite "
            "pixels: mask dead pixels with the room temperature before estimating"
        )
    # No scene a robot enters averages below -123 °C, while a °C image of one averages
    # far below 150: a low mean is an image in °C (the mean is cheaper than a median).
    mean = float(image.mean())
    if mean < 150.0:
        raise ValueError(
            f"thermal_k has a mean of {mean:.1f}: expected kelvin (a room is about 293 K); "
            "convert °C with + 273.15"
        )
    return image


def human_band(image: np.ndarray, params: VictimParams) -> np.ndarray:
    """The pixels of ``image`` (kelvin) in the human band, less the 8-neighbourhood of every
    pixel warmer than the band (the rim of a hot object passes through the band)."""
    above = image > params.human_high_k
    band = (image >= params.human_low_k) & ~above
    if above.any():
        near = above.copy()
        near[1:, :] |= above[:-1, :]
        near[:-1, :] |= above[1:, :]
        wide = near.copy()
        wide[:, 1:] |= near[:, :-1]
        wide[:, :-1] |= near[:, 1:]
        band &= ~wide
    result: np.ndarray = band
    return result


def _largest_region(mask: np.ndarray) -> tuple[int, float]:
    """Size and centroid column of the largest 8-connected region of ``mask``.

    Runs of ``True`` along each row are joined with the overlapping (or diagonally touching)
    runs of the row above by union–find: a few dozen runs even for a body filling the view.
    """
    rows, cols = mask.shape
    padded = np.zeros((rows, cols + 2), dtype=np.int8)
    padded[:, 1:-1] = mask
    edges = np.flatnonzero(np.diff(padded.ravel()))
    if edges.size == 0:
        return 0, math.nan
    # Edges alternate start, end; ``k`` marks the change between flat pixels k and k + 1,
    # and a run never crosses a row thanks to the padding columns.
    width = cols + 2
    first = edges[0::2] + 1  # flat index of a run's first pixel
    last = edges[1::2] + 1  # flat index just past its last pixel
    run_row = (first // width).tolist()
    run_start = (first % width - 1).tolist()
    run_end = (last % width - 1).tolist()  # exclusive
    n = len(run_row)
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    row, row_first = -2, 0  # the row being scanned and its first run
    above_first = above_end = 0  # the runs of the row just above it (empty at first)
    for i in range(n):
        if run_row[i] != row:
            above_first, above_end = (row_first, i) if run_row[i] == row + 1 else (i, i)
            row, row_first = run_row[i], i
        for j in range(above_first, above_end):
            # 8-connected: runs touch when they overlap after widening by one pixel.
            if run_start[j] <= run_end[i] and run_start[i] <= run_end[j]:
                a, b = find(i), find(j)
                if a != b:
                    parent[a] = b
    sizes: dict[int, int] = {}
    column_sums: dict[int, float] = {}
    for i in range(n):
        root = find(i)
        length = run_end[i] - run_start[i]
        sizes[root] = sizes.get(root, 0) + length
        column_sums[root] = column_sums.get(root, 0.0) + (
            (run_start[i] + run_end[i] - 1) * length / 2.0
        )
    best = max(sizes, key=lambda r: sizes[r])
    return sizes[best], column_sums[best] / sizes[best]


def _probability(size: float, params: VictimParams) -> float:
    """``f(1, s)``: the logistic curve in ``ln s`` of ``VictimParams``."""
    x = (math.log(size) - math.log(params.size_mid)) / params.size_spread
    # The two halves keep exp() from overflowing for a steep curve (a small size_spread).
    if x >= 0.0:
        return 1.0 / (1.0 + math.exp(-x))
    e = math.exp(x)
    return e / (1.0 + e)


def estimate_victim(
    thermal_k: np.ndarray,
    *,
    params: VictimParams = VictimParams(),  # frozen: safe to share
) -> HeatEstimate:
    """``h``, ``s`` and ``p = f(h, s)`` from one thermal image in kelvin (Sec. IV-C).

    Human-band pixels (``human_low_k ≤ T ≤ human_high_k``) that touch a pixel warmer than
    the band are dropped first: they are the rim of a hot object, mixed with the cooler
    background, not a person. The largest 8-connected region of the rest is the heat
    signature; ``h`` holds when it has at least ``min_pixels`` pixels. Raises ``ValueError``
    for an image that is not a non-empty 2-D float array, holds NaN or infinity, or is not
    in kelvin (a mean below 150 K: an image in °C).
    """
    image = _check_image(thermal_k)
    cols = image.shape[1]
    hot_object = bool((image > params.hot_k).any())
    band = human_band(image, params)
    pixels, column = _largest_region(band) if band.any() else (0, math.nan)
    if pixels < params.min_pixels:
        return HeatEstimate(
            human=False,
            size=pixels / image.size,
            p=0.0,
            column=None,
            bearing_rad=None,
            hot_object=hot_object,
        )
    size = pixels / image.size
    half = math.radians(params.fov_deg) / 2
    bearing = half - (column + 0.5) * (2 * half / cols)
    return HeatEstimate(
        human=True,
        size=size,
        p=_probability(size, params),
        column=column,
        bearing_rad=bearing,
        hot_object=hot_object,
    )


def call(p: float, params: VictimParams = VictimParams()) -> VictimCall:
    """The paper's decision on ``p``: ``TAG`` above ``tag_above``, ``DISMISS`` below
    ``dismiss_below``, ``ASK`` (the operator decides) from one to the other, both included.

    A ``p`` exactly at 0.7 or 0.3 is uncertain, so it goes to the operator: the paper tags
    only when ``p > 0.7`` and dismisses only when ``p < 0.3``. Raises ``ValueError`` for a
    ``p`` outside ``[0, 1]`` or not a number.
    """
    if isinstance(p, bool) or not isinstance(p, numbers.Real) or not 0.0 <= p <= 1.0:
        raise ValueError(f"p = {p!r}: a victim probability must be a number in [0, 1]")
    if p > params.tag_above:
        return VictimCall.TAG
    if p < params.dismiss_below:
        return VictimCall.DISMISS
    return VictimCall.ASK
