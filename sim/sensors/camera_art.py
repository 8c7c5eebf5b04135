"""Billboard art for the colour cameras: victims, buried victims, decoys and hot objects.

Small RGBA pictures painted once per scene from shaded ellipses and capsules, so that a
person looking at a camera frame tells a victim from a decoy at a glance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.scene import CellKind, Scene

__all__ = ["Art", "hash01", "place_sprites"]


def hash01(a: np.ndarray, b: np.ndarray | int, c: np.ndarray | int) -> np.ndarray:
    """A deterministic value in [0, 1) per integer triple (the texture's only randomness)."""
    h = np.asarray(a).astype(np.uint32) * np.uint32(0x9E3779B1)
    h ^= np.asarray(b).astype(np.uint32) * np.uint32(0x85EBCA77)
    h ^= np.asarray(c).astype(np.uint32) * np.uint32(0xC2B2AE3D)
    h ^= h >> np.uint32(15)
    h *= np.uint32(0x2C1B3C6D)
    h ^= h >> np.uint32(12)
    return (h >> np.uint32(8)).astype(np.float32) * np.float32(1.0 / (1 << 24))


# -- billboard art: small RGBA pictures drawn once from ellipses and capsules ----------------
_SKINS = ((226.0, 178.0, 142.0), (205.0, 150.0, 112.0), (182.0, 128.0, 96.0))
_SHIRTS = ((40.0, 92.0, 172.0), (48.0, 132.0, 84.0), (112.0, 64.0, 142.0), (30.0, 120.0, 130.0))
_TROUSERS = ((52.0, 58.0, 82.0), (92.0, 78.0, 54.0))
_HAIR = (58.0, 40.0, 26.0)


@dataclass(frozen=True)
class Art:
    """One billboard picture and its size in the world; ``glow`` is how self-lit it is."""

    rgb: np.ndarray  # (rows, cols, 3) float32
    alpha: np.ndarray  # (rows, cols) bool
    width_m: float
    height_m: float
    glow: float = 0.0


class _Canvas:
    """A tiny painter for billboard pictures; shapes are shaded to look rounded."""

    def __init__(self, cols: int, rows: int) -> None:
        self.rgb = np.zeros((rows, cols, 3), dtype=np.float32)
        self.alpha = np.zeros((rows, cols), dtype=bool)
        self._y, self._x = np.mgrid[0:rows, 0:cols] + 0.5

    def _fill(self, q: np.ndarray, rgb: tuple[float, ...], rounded: float) -> None:
        inside = q <= 1.0
        shade = (1.0 + rounded * 0.5) - rounded * q[inside]  # lit in the middle
        self.rgb[inside] = np.asarray(rgb, dtype=np.float32) * shade[:, None]
        self.alpha |= inside

    def ellipse(
        self, cx: float, cy: float, rx: float, ry: float, rgb: tuple[float, ...], p: float = 2
    ) -> None:
        """Fill an ellipse (``p`` > 2: a rounded rectangle)."""
        q = np.abs((self._x - cx) / rx) ** p + np.abs((self._y - cy) / ry) ** p
        self._fill(q, rgb, 0.3)

    def capsule(
        self, a: tuple[float, float], b: tuple[float, float], r: float, rgb: tuple[float, ...]
    ) -> None:
        """Fill a limb: every point within ``r`` of the segment from ``a`` to ``b``."""
        dx, dy = b[0] - a[0], b[1] - a[1]
        s = np.clip(((self._x - a[0]) * dx + (self._y - a[1]) * dy) / (dx * dx + dy * dy), 0, 1)
        dist = np.hypot(self._x - a[0] - s * dx, self._y - a[1] - s * dy)
        self._fill(dist / r, rgb, 0.35)

    def art(self, width_m: float, height_m: float, glow: float = 0.0) -> Art:
        """Finish: outline the silhouette so the shape reads against any background."""
        a = self.alpha
        edge = a.copy()
        edge[1:-1, 1:-1] = a[1:-1, 1:-1] & ~(
            a[:-2, 1:-1] & a[2:, 1:-1] & a[1:-1, :-2] & a[1:-1, 2:]
        )
        self.rgb[edge] *= 0.55
        return Art(np.clip(self.rgb, 0.0, 255.0), a, width_m, height_m, glow)


def _victim(pick: int) -> Art:
    """A person lying on their side, head left, one arm raised: skin, hair, shirt, trousers."""
    skin, shirt = _SKINS[pick % 3], _SHIRTS[pick % 4]
    legs, shoe = _TROUSERS[pick % 2], (30.0, 28.0, 28.0)
    c = _Canvas(64, 24)
    c.capsule((33, 19.5), (45, 20.5), 3.0, tuple(0.8 * v for v in legs))
    c.capsule((45, 20.5), (57, 21.0), 2.6, tuple(0.8 * v for v in legs))
    c.ellipse(60, 21, 3, 2.2, shoe)
    c.capsule((33, 17), (44, 14.5), 3.2, legs)
    c.capsule((44, 14.5), (55, 18.5), 2.8, legs)
    c.ellipse(58.5, 19, 3, 2.2, shoe)
    c.ellipse(23, 17.5, 11.5, 5.8, shirt)
    c.capsule((11, 17), (14, 17), 2.0, skin)
    c.capsule((17, 13.5), (26, 12), 2.4, tuple(0.85 * v for v in shirt))
    c.capsule((26, 12), (31, 8), 1.8, skin)
    c.ellipse(32, 6.8, 2.2, 2.2, skin)
    c.ellipse(6.4, 15.2, 4.8, 4.8, _HAIR)
    c.ellipse(8.6, 17.2, 4.2, 4.4, skin)
    c.ellipse(10.6, 16.2, 0.7, 0.7, (40.0, 30.0, 30.0))
    return c.art(0.87, 0.40)


def _buried(pick: int) -> Art:
    """A rubble heap with a head and a raised hand sticking out of it."""
    skin, shirt = _SKINS[pick % 3], _SHIRTS[pick % 4]
    c = _Canvas(64, 28)
    c.capsule((45, 22), (46, 13), 2.6, shirt)
    c.capsule((46, 13), (47.5, 6), 1.9, skin)
    c.ellipse(48, 4.6, 2.4, 2.0, skin)
    for tip in ((45.6, 0.9), (47.6, 0.5), (49.6, 0.9), (51.8, 3.6)):
        c.capsule((48, 3.6), tip, 0.75, skin)
    c.ellipse(15, 10.5, 5.2, 5.0, _HAIR)
    c.ellipse(16.6, 11.9, 4.4, 4.6, skin)
    c.ellipse(19, 10.9, 0.7, 0.7, (40.0, 30.0, 30.0))
    heap = (118.0, 110.0, 98.0)
    c.ellipse(32, 31, 31, 18, heap)
    c.ellipse(10, 30, 10, 13, tuple(0.9 * v for v in heap))
    c.ellipse(27, 15, 8, 4.5, tuple(0.95 * v for v in heap))
    c.ellipse(55, 30, 10, 15, tuple(1.05 * v for v in heap))
    ys, xs = np.mgrid[0:28, 0:64]
    chunks = c.alpha & (ys > 11) & (hash01(xs // 3, ys // 2, 11) > 0.7)
    c.rgb[chunks] *= 0.7  # loose stones on the heap
    c.capsule((24, 20), (41, 14), 0.9, (125.0, 68.0, 44.0))  # rusty rebar
    return c.art(0.87, 0.45)


def _decoy() -> Art:
    """A red button-tufted cushion: person-sized at a glance, plainly an object up close."""
    c = _Canvas(48, 20)
    c.ellipse(24, 12.5, 22.5, 7.2, (130.0, 18.0, 22.0), p=5)
    c.ellipse(24, 12.3, 20.5, 5.8, (196.0, 30.0, 34.0), p=5)
    for x in (11.0, 24.0, 37.0):
        c.ellipse(x, 12.3, 1.3, 1.1, (90.0, 10.0, 14.0))
    c.ellipse(41, 17.5, 2.2, 1.4, (230.0, 230.0, 220.0), p=6)  # a care label
    return c.art(0.70, 0.30)


def _hot() -> Art:
    """A glowing pipe over a bed of embers: yellow core, orange, dull red rims."""
    c = _Canvas(56, 22)
    c.ellipse(28, 23, 26, 6, (46.0, 38.0, 34.0))
    ys, xs = np.mgrid[0:22, 0:56]
    embers = c.alpha & (hash01(xs, ys, 5) > 0.8)
    c.rgb[embers] = (255.0, 120.0, 20.0)
    c.capsule((4, 11), (52, 11), 5.5, (255.0, 150.0, 30.0))
    band = np.clip(np.abs(ys + 0.5 - 11.0) / 5.5, 0.0, 1.0)[..., None]
    core, rim = np.array([255.0, 232.0, 90.0]), np.array([172.0, 36.0, 8.0])
    glow = (
        core * (1 - band) ** 2
        + np.array([255.0, 132.0, 12.0]) * 2 * band * (1 - band)
        + rim * band**2
    ).astype(np.float32)
    pipe = c.alpha & (np.abs(ys + 0.5 - 11.0) <= 5.5) & (xs > 0) & (xs < 55) & ~embers
    c.rgb[pipe] = glow[pipe]
    for x in (9.0, 47.0):
        c.ellipse(x, 11, 1.5, 7, (150.0, 42.0, 20.0), p=6)  # flanges
    return c.art(0.82, 0.35, glow=0.75)


def place_sprites(scene: Scene) -> list[tuple[int, int, Art]]:
    """The billboard of every victim, buried victim, decoy and hot cell of a scene."""
    decoy, hot = _decoy(), _hot()
    found: list[tuple[int, int, Art]] = []
    ys, xs = np.nonzero(
        np.isin(scene.grid, [CellKind.VICTIM, CellKind.BURIED_VICTIM, CellKind.DECOY, CellKind.HOT])
    )
    for x, y in zip(xs.tolist(), ys.tolist(), strict=True):
        kind = scene.kind(x, y)
        pick = x * 7 + y * 13  # each person dressed a little differently
        if kind is CellKind.VICTIM:
            found.append((x, y, _victim(pick)))
        elif kind is CellKind.BURIED_VICTIM:
            found.append((x, y, _buried(pick)))
        elif kind is CellKind.DECOY:
            found.append((x, y, decoy))
        else:
            found.append((x, y, hot))
    return found
