"""Turning sensor arrays into pictures a person can look at: colour maps and PNG files.

numpy and the standard library only (zlib), so the simulator needs no imaging package.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

__all__ = [
    "colorize",
    "depth_image",
    "stack",
    "thermal_image",
    "tile",
    "upscale",
    "write_png",
]

# Control points of a perceptually ordered map, dark blue → purple → orange → pale yellow.
_RAMP = np.array(
    [
        [0, 0, 4],
        [40, 11, 84],
        [101, 21, 110],
        [159, 42, 99],
        [212, 72, 66],
        [245, 125, 21],
        [250, 193, 39],
        [252, 255, 164],
    ],
    dtype=float,
)


def colorize(values: np.ndarray, low: float, high: float) -> np.ndarray:
    """Map ``values`` linearly from ``[low, high]`` onto the colour ramp, uint8 RGB."""
    t = np.clip((np.asarray(values, dtype=float) - low) / (high - low), 0.0, 1.0)
    pos = t * (len(_RAMP) - 1)
    i = np.minimum(pos.astype(int), len(_RAMP) - 2)
    f = (pos - i)[..., None]
    return (_RAMP[i] * (1 - f) + _RAMP[i + 1] * f).astype(np.uint8)


def thermal_image(kelvin: np.ndarray, *, low: float = 288.0, high: float = 315.0) -> np.ndarray:
    """A thermal frame as colours; hotter than ``high`` saturates (hot objects glow white)."""
    return colorize(kelvin, low, high)


def depth_image(depth_mm: np.ndarray, *, far_mm: float = 3000.0) -> np.ndarray:
    """A depth frame as grey levels, near = bright; no return (0) is shown magenta."""
    d = np.asarray(depth_mm, dtype=float)
    grey = (255 * (1.0 - np.clip(d / far_mm, 0.0, 1.0))).astype(np.uint8)
    rgb = np.repeat(grey[..., None], 3, axis=2)
    rgb[d <= 0] = (200, 0, 200)
    return rgb


def upscale(image: np.ndarray, factor: int) -> np.ndarray:
    """Nearest-neighbour enlargement by an integer factor."""
    return np.repeat(np.repeat(image, factor, axis=0), factor, axis=1)


def tile(images: list[np.ndarray], *, gap: int = 4, background: int = 24) -> np.ndarray:
    """Images side by side, top-aligned, on a dark background."""
    height = max(im.shape[0] for im in images)
    width = sum(im.shape[1] for im in images) + gap * (len(images) + 1)
    canvas = np.full((height + 2 * gap, width, 3), background, dtype=np.uint8)
    x = gap
    for im in images:
        canvas[gap : gap + im.shape[0], x : x + im.shape[1]] = im
        x += im.shape[1] + gap
    return canvas


def stack(images: list[np.ndarray], *, background: int = 24) -> np.ndarray:
    """Images one above the other, left-aligned, padded to the widest."""
    width = max(im.shape[1] for im in images)
    padded = []
    for im in images:
        pad = np.full((im.shape[0], width, 3), background, dtype=np.uint8)
        pad[:, : im.shape[1]] = im
        padded.append(pad)
    return np.vstack(padded)


def write_png(path: str | Path, image: np.ndarray) -> Path:
    """Write an RGB (h, w, 3) or grey (h, w) uint8 array as a PNG file."""
    image = np.ascontiguousarray(image, dtype=np.uint8)
    if image.ndim == 2:
        colour_type, channels = 0, 1
    elif image.ndim == 3 and image.shape[2] == 3:
        colour_type, channels = 2, 3
    else:
        raise ValueError(f"write_png takes (h, w) or (h, w, 3) arrays, not {image.shape}")
    height, width = image.shape[:2]
    raw = np.zeros((height, 1 + width * channels), dtype=np.uint8)  # filter byte 0 per row
    raw[:, 1:] = image.reshape(height, width * channels)

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    header = struct.pack(">IIBBBBB", width, height, 8, colour_type, 0, 0, 0)
    png = (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(raw.tobytes(), 6))
        + chunk(b"IEND", b"")
    )
    path = Path(path)
    path.write_bytes(png)
    return path
