"""The robot's colour cameras: a numpy ray-caster of the scene grid (front and rear views).

The scene is drawn as a height field, one block per cell: walls and non-climbable rubble
are tall blocks (everything beyond the grid too), climbable rubble is a low rough block the
camera sees over, open floor is concrete with faint cell lines and a drop is a black pit.
All column rays step through the grid together (a DDA whose crossings are merged by one
sort), and the cells are painted front to back: a cell owns the rows between its top edge
and the lowest top edge of the cells before it, which makes occlusion exact for a height
field. Victims, buried victims, decoys and hot objects are billboards standing in their
cell, tested against a per-pixel depth buffer so walls and low rubble hide them correctly.

Speed comes from doing the costly work once per scene: every texture (floor and rubble
tops, block faces, the ceiling) is baked into one atlas, so a frame only computes a texel
index and a fog weight per pixel, in work arrays that are reused from frame to frame.
Units inside are cells (horizontal) and the camera is pinhole with square pixels; depth is
the distance along the viewing direction, as a z-buffer wants.
"""

from __future__ import annotations

import math

import numpy as np

from sim.geometry import Pose
from sim.scene import CellKind, Scene
from sim.sensors.camera_art import hash01, place_sprites

__all__ = ["CameraRenderer"]

# Materials of the height field: open floor (and the floor under victims, decoys and hot
# objects), climbable rubble, non-climbable rubble, the walls around the scene, drops.
_FLOOR, _CLIMB, _WALL, _BOUND, _PIT = range(5)

_WALL_M = (1.2, 1.8)  # tall blocks vary in height so a skyline of rubble reads as one
_BEYOND_M = 1.8  # the walls that enclose the scene
_CLIMB_M = (0.24, 0.34)  # low enough to see over from a 0.4 m camera
_FOG_M = 5.5  # distance at which the light has fallen to 1/e: a headlight in the dark
_FOG_RGB = (22.0, 22.0, 26.0)

# Base colours: warm concrete floor, cool grey rubble, olive-grey loose rubble, so the three
# read apart even in fog. Faces: stones per cell across and up, brightness spread, speckle.
_FLOOR_RGB = (122.0, 114.0, 100.0)
_CLIMB_RGB = (112.0, 104.0, 86.0)
_PIT_RGB = (5.0, 5.0, 6.0)
_FACES = {  # material: rgb, stones across and up a cell, spread, speckle, seams, jaggedness
    _CLIMB: ((104.0, 96.0, 80.0), 5.0, 9.0, 0.55, 0.25, 0.70, 0.5),
    _WALL: ((120.0, 124.0, 134.0), 2.5, 3.5, 0.45, 0.18, 0.60, 0.5),
    _BOUND: ((100.0, 104.0, 114.0), 3.0, 4.5, 0.25, 0.08, 0.62, 0.0),
}
_TOP_TEXELS = 16  # per cell side on floor and rubble tops
_FACE_TEXELS = 64  # per cell across and up a block face (a power of two: masked, not modded)
_FACE_ROWS = 128  # a face texture is two cells tall (at 0.92 m cells, above every block)
_VARIANTS = 16  # face textures per material; each cell picks one
_X_SIDE_SHADE = 0.78  # light comes along the rows: east and west faces are darker


def _face_textures(material: int) -> np.ndarray:
    """``(_VARIANTS, _FACE_ROWS, _FACE_TEXELS, 3)`` block faces: courses of uneven stones.

    Each course has its own offset and stone width, drawn from the variant and the course;
    rubble courses wander up and down (``jag``) so the heap does not read as masonry. The
    seams are two texels wide so they survive the sampling.
    """
    rgb, across, up, spread, speckle, seam, jag = _FACES[material]
    v, zr, ur = np.mgrid[0:_VARIANTS, 0:_FACE_ROWS, 0:_FACE_TEXELS]
    t = 1.0 / _FACE_TEXELS
    wander = jag * (hash01(ur * 6 // _FACE_TEXELS, v, material + 9) - 0.5)
    course_f = (zr + 0.5) * t * up + wander
    course = np.floor(course_f)
    jitter = hash01(course, v, material)
    width = across * (0.7 + 0.6 * jitter)
    stone_f = (ur + 0.5) * t * width + 7.0 * jitter
    stone = np.floor(stone_f)
    tex = 1.0 + spread * (hash01(stone, course, v * 31 + material) - 0.5)
    tex += speckle * (hash01(ur, zr, v * 977 + material) - 0.5)
    seams = (stone_f - stone < 2 * t * width) | (course_f - course < 2 * t * up)
    tex *= np.where(seams, seam, 1.0)
    tex *= 0.86 + 0.26 * hash01(v, material, 5)
    return np.asarray(rgb, dtype=np.float32) * tex[..., None]


def _top_texture(scene: Scene) -> np.ndarray:
    """``(rows·T, cols·T, 3)`` what the grid looks like from above, T texels per cell.

    Concrete with a faint line along every cell's north and west edge, loose gravel on
    climbable rubble, a black pit at a drop; each cell a little lighter or darker.
    """
    T = _TOP_TEXELS
    j, i = np.mgrid[0 : scene.height * T, 0 : scene.width * T]
    kind = scene.grid[j // T, i // T]
    tint = (0.86 + 0.26 * hash01(i // T, j // T, 7))[..., None]
    speck = hash01(i, j, 2)
    floor = 1.0 + 0.10 * (hash01(i // 4, j // 4, 1) - 0.5) + 0.08 * (speck - 0.5)
    floor *= np.where((i % T == 0) | (j % T == 0), 0.8, 1.0)
    gravel = 1.0 + 0.60 * (hash01(i // 2, j // 2, 3) - 0.5) + 0.25 * (speck - 0.5)
    out = np.asarray(_FLOOR_RGB, dtype=np.float32) * floor[..., None] * tint
    climb = kind == CellKind.CLIMBABLE
    out[climb] = (np.asarray(_CLIMB_RGB) * gravel[..., None] * tint)[climb]
    drop = kind == CellKind.DROP
    out[drop] = (np.asarray(_PIT_RGB) * (0.6 + speck[..., None]))[drop]
    return out


class _Scratch:
    """Full-frame work arrays reused by every frame: fresh ones would cost page faults."""

    def __init__(self, height: int, width: int) -> None:
        shape = (height, width)
        self.din, self.h, self.a, self.b, self.c, self.depth, self.px, self.py = (
            np.empty(shape, dtype=np.float32) for _ in range(8)
        )
        self.owner, self.flat, self.tex, self.i1, self.i2, self.i3 = (
            np.empty(shape, dtype=np.int32) for _ in range(6)
        )
        self.xs, self.far, self.sky, self.face = (np.empty(shape, dtype=bool) for _ in range(4))
        self.u8 = np.empty(shape, dtype=np.uint8)


class CameraRenderer:
    """Renders colour camera views of one scene.

    The per-scene tables (block heights, the texture atlas, the billboards) are built once
    here; ``render`` and ``render_at`` then cost a fixed number of numpy operations. One
    renderer reuses its work arrays, so give each thread its own.
    """

    def __init__(
        self,
        scene: Scene,
        *,
        width: int = 160,
        height: int = 120,
        fov_deg: float = 60.0,
        camera_height_m: float = 0.4,
        max_range_cells: int = 16,
    ) -> None:
        if width < 2 or height < 2 or not 1.0 <= fov_deg <= 150.0 or max_range_cells < 1:
            raise ValueError(
                f"camera of {width}×{height} px, fov {fov_deg}°, range {max_range_cells} "
                "cells: need at least 2×2 px, a fov of 1–150° and a range of ≥ 1 cell"
            )
        self.scene = scene
        self.width, self.height = width, height
        cell = scene.cell_m
        self._cell_m = cell
        self._cam_h = camera_height_m / cell
        self._range = float(max_range_cells)
        half = math.radians(fov_deg) / 2.0
        self._f = (width / 2.0) / math.tan(half)
        self._cy = height / 2.0  # level horizon through the middle of the image
        self._k = (np.arange(width) + 0.5 - width / 2.0) / self._f
        # Crossings per axis within the range: a ray's per-axis slope is at most 1/cos(half).
        self._crossings = math.ceil(max_range_cells / math.cos(half)) + 1
        pad = self._crossings + 2  # no ray within the range leaves the padded grid
        self._pad = pad

        # Per padded cell: block height (cells), material and where its face texture starts.
        kinds = np.pad(scene.grid, pad, constant_values=int(CellKind.RUBBLE))
        inside = np.pad(np.ones(scene.grid.shape, dtype=bool), pad, constant_values=False)
        self._pw = kinds.shape[1]
        ys, xs = np.mgrid[0 : kinds.shape[0], 0 : kinds.shape[1]]
        pick = hash01(xs, ys, 7)
        mat = np.full(kinds.shape, _FLOOR, dtype=np.int64)
        mat[kinds == CellKind.CLIMBABLE] = _CLIMB
        mat[kinds == CellKind.RUBBLE] = _WALL
        mat[~inside] = _BOUND
        mat[kinds == CellKind.DROP] = _PIT
        lo, hi = (
            np.where(mat == _CLIMB, _CLIMB_M[0], _WALL_M[0]),
            np.where(mat == _CLIMB, _CLIMB_M[1], _WALL_M[1]),
        )
        heights = np.where((mat == _CLIMB) | (mat == _WALL), lo + (hi - lo) * pick, 0.0)
        heights[~inside] = _BEYOND_M
        self._heights = (heights / cell).ravel()

        # The atlas, one uint8 plane per colour channel: tops, faces (material, variant,
        # lit side, darker x side), then one ceiling colour per image row.
        top = _top_texture(scene)
        self._top_w = top.shape[1]
        self._top_h = top.shape[0]
        face_size = _FACE_ROWS * _FACE_TEXELS
        faces = []
        face_base = np.zeros(kinds.shape, dtype=np.int64)
        variant = (hash01(xs, ys, 8) * _VARIANTS).astype(np.int64)
        start = top.shape[0] * top.shape[1]
        for slot, material in enumerate(_FACES):
            tex = _face_textures(material)
            faces.append(np.stack([tex, tex * _X_SIDE_SHADE], axis=1).reshape(-1, 3))
            first = start + slot * _VARIANTS * 2 * face_size
            face_base[mat == material] = first + variant[mat == material] * 2 * face_size
        self._face_base = face_base.ravel()
        self._side = face_size
        rows = np.arange(height) + 0.5 - self._cy
        glow = np.clip(1.0 - np.abs(rows) / height * 1.2, 0.35, 1.0)[:, None]
        sky = np.asarray(_FOG_RGB) * 1.6 * glow  # dark grey, lighter towards the horizon
        sky_start = start + len(faces) * _VARIANTS * 2 * face_size
        atlas = np.concatenate([top.reshape(-1, 3), *faces, sky])
        self._atlas = np.ascontiguousarray(np.clip(atlas + 0.5, 0, 255).astype(np.uint8).T)
        self._sky_idx = (sky_start + np.arange(height, dtype=np.int32))[:, None].repeat(width, 1)

        # Pixel rows below the horizon; with an odd height one row sits on it: nudge it down.
        self._rc = np.where(rows == 0.0, 1e-3, rows)[:, None].astype(np.float32)
        self._col_ids = np.arange(width, dtype=np.int32)
        self._horizon = math.ceil(self._cy - 0.5)
        self._s = _Scratch(height, width)

        found = place_sprites(scene)
        self._sprite_xy = np.array([(x + 0.5, y + 0.5) for x, y, _ in found]).reshape(-1, 2)
        self._sprite_xy += pad
        self._sprite_art = [art for _, _, art in found]

    # -- public ---------------------------------------------------------------------------
    def render(self, pose: Pose, *, rear: bool = False) -> np.ndarray:
        """The image of the front (or, with ``rear``, the rear) camera at a robot pose.

        The robot stands in the centre of its cell; returns ``(height, width, 3)`` uint8.
        """
        x_m, y_m = self.scene.cell_centre(pose.x, pose.y)
        yaw = pose.heading.yaw + (math.pi if rear else 0.0)
        return self.render_at(x_m, y_m, yaw)

    def render_at(self, x_m: float, y_m: float, yaw: float) -> np.ndarray:
        """The image of a camera at a world position (metres) looking along ``yaw``.

        ``yaw`` is in radians counter-clockwise from east (``sim.geometry``); the position
        must lie within the scene. The camera keeps its height above the floor even where
        the robot stands on climbable rubble, so the cells ahead stay in view.
        """
        gx, gy = x_m / self._cell_m, self.scene.height - y_m / self._cell_m
        if not (0.0 <= gx <= self.scene.width and 0.0 <= gy <= self.scene.height):
            size = (self.scene.width * self._cell_m, self.scene.height * self._cell_m)
            raise ValueError(
                f"camera at ({x_m:.3f}, {y_m:.3f}) m lies outside scene {self.scene.name!r}, "
                f"which spans 0–{size[0]:.3f} m east and 0–{size[1]:.3f} m north"
            )
        gx, gy = gx + self._pad, gy + self._pad  # padded grid coordinates from here on
        fwd = (math.cos(yaw), -math.sin(yaw))  # grid rows grow south, world Y north
        right = (math.sin(yaw), math.cos(yaw))
        dirx = fwd[0] + self._k * right[0]
        diry = fwd[1] + self._k * right[1]
        image = np.empty((self.height, self.width, 3), dtype=np.uint8)
        depth = self._paint(image, gx, gy, dirx, diry, *self._march(gx, gy, dirx, diry))
        self._draw_sprites(image, depth, gx, gy, fwd, right)
        return image

    # -- the height field -----------------------------------------------------------------
    def _march(
        self, gx: float, gy: float, dirx: np.ndarray, diry: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every cell each column ray passes, front to back, with its entry and exit depth.

        Returns arrays of shape (segments, width): padded flat cell index, the depths of
        the cell boundaries crossed (entry of segment j is boundary j-1) and whether each
        crossing went through an x (east/west) face.
        """
        n = self._crossings
        steps = np.arange(n)[:, None]
        # A ray parallel to an axis never crosses it: a huge finite step keeps the sort sane.
        inv_x = 1.0 / np.maximum(np.abs(dirx), 1e-12)
        inv_y = 1.0 / np.maximum(np.abs(diry), 1e-12)
        fx, fy = gx - math.floor(gx), gy - math.floor(gy)
        first_x = np.where(dirx > 0, 1.0 - fx, fx) * inv_x
        first_y = np.where(diry > 0, 1.0 - fy, fy) * inv_y
        events = np.concatenate([first_x + steps * inv_x, first_y + steps * inv_y])
        order = np.argsort(events, axis=0, kind="stable")
        t = np.take_along_axis(events, order, axis=0)
        is_x = order < n
        # After j crossings the ray is in the cell moved by the x and y crossings so far.
        moves = np.where(is_x, np.where(dirx > 0, 1, -1), np.where(diry > 0, self._pw, -self._pw))
        cells = np.empty((2 * n + 1, self.width), dtype=np.int64)
        cells[0] = math.floor(gy) * self._pw + math.floor(gx)
        np.cumsum(moves, axis=0, out=cells[1:])
        cells[1:] += cells[0]
        return cells, t, is_x

    def _paint(
        self,
        image: np.ndarray,
        gx: float,
        gy: float,
        dirx: np.ndarray,
        diry: np.ndarray,
        cells: np.ndarray,
        t: np.ndarray,
        is_x: np.ndarray,
    ) -> np.ndarray:
        """Shade every pixel from the cell that owns it into ``image``; returns the depths."""
        s, H, W, f, cam = self._s, self.height, self.width, self._f, self._cam_h
        n_seg = cells.shape[0]
        h = self._heights[cells]
        t_in = np.concatenate([np.full((1, W), 1e-6), np.maximum(t, 1e-6)])
        t_out = np.concatenate([np.minimum(t, self._range), np.full((1, W), self._range)])
        # A tall block's top edge is its near face's top; a low one's is its far edge.
        top = self._cy + f * (cam - h) / np.where(h > cam, t_in, np.maximum(t_out, 1e-6))
        top[t_in >= self._range] = H
        lowest = np.empty((n_seg + 2, W), dtype=np.int64)
        lowest[:n_seg] = np.clip(np.ceil(top - 0.5), 0, H)
        lowest[n_seg] = self._horizon  # beyond the range the fog owns the floor ...
        lowest[n_seg + 1] = 0  # ... and the ceiling the rest
        np.minimum.accumulate(lowest, axis=0, out=lowest)
        # The owner of row r is the number of segments whose lowest top edge lies below r.
        counts = np.bincount((lowest * W + self._col_ids).ravel(), minlength=(H + 1) * W)
        np.cumsum(counts.reshape(H + 1, W)[:0:-1], axis=0, dtype=np.int32, out=s.owner[::-1])

        # What each pixel sees, gathered from its owner; the fog and ceiling rows last.
        seg_d = np.full((n_seg + 2, W), self._range, dtype=np.float32)
        seg_d[:n_seg] = t_in
        seg_h = np.zeros((n_seg + 2, W), dtype=np.float32)
        seg_h[:n_seg] = h
        seg_x = np.zeros((n_seg + 2, W), dtype=bool)
        seg_x[1:n_seg] = is_x
        seg_tex = np.zeros((n_seg + 2, W), dtype=np.int32)
        seg_tex[:n_seg] = self._face_base[cells] + seg_x[:n_seg] * self._side
        np.multiply(s.owner, W, out=s.flat)
        s.flat += self._col_ids
        np.take(seg_d, s.flat, out=s.din)
        np.take(seg_h, s.flat, out=s.h)
        np.take(seg_tex, s.flat, out=s.tex)
        np.take(seg_x, s.flat, out=s.xs)
        np.greater_equal(s.owner, n_seg, out=s.far)
        np.equal(s.owner, n_seg + 1, out=s.sky)

        # A pixel shows its block's face below the face's top edge, else the block's top.
        rc, FT = self._rc, _FACE_TEXELS
        np.subtract(cam, s.h, out=s.a)
        s.a *= f
        np.multiply(rc, s.din, out=s.b)
        np.greater_equal(s.b, s.a, out=s.face)
        np.divide(s.a, rc, out=s.depth)
        np.copyto(s.depth, s.din, where=s.face)
        np.clip(s.depth, 0.0, self._range, out=s.depth)
        np.multiply(s.depth, dirx, out=s.px)
        s.px += gx
        np.multiply(s.depth, diry, out=s.py)
        s.py += gy
        # Face texel: across from where the ray hit the face, up from the hit height.
        np.copyto(s.a, s.px)
        np.copyto(s.a, s.py, where=s.xs)
        s.a *= FT
        np.copyto(s.i1, s.a, casting="unsafe")  # padded coordinates are ≥ 0: this floors
        np.bitwise_and(s.i1, FT - 1, out=s.i1)
        np.multiply(rc, s.depth, out=s.b)
        s.b *= -FT / f
        s.b += cam * FT
        np.maximum(s.b, 0.0, out=s.b)
        np.copyto(s.i2, s.b, casting="unsafe")
        np.bitwise_and(s.i2, _FACE_ROWS - 1, out=s.i2)  # taller blocks repeat the texture
        s.i2 *= FT
        s.i2 += s.i1
        s.i2 += s.tex
        # Top texel: where the ray meets the top plane, in the grid-wide top texture.
        T, pad = _TOP_TEXELS, self._pad
        np.subtract(s.px, pad, out=s.a)
        s.a *= T
        np.clip(s.a, 0, self._top_w - 1, out=s.a)
        np.copyto(s.i1, s.a, casting="unsafe")
        np.subtract(s.py, pad, out=s.b)
        s.b *= T
        np.clip(s.b, 0, self._top_h - 1, out=s.b)
        np.copyto(s.i3, s.b, casting="unsafe")
        s.i3 *= self._top_w
        s.i3 += s.i1
        np.copyto(s.i3, s.i2, where=s.face)
        np.copyto(s.i3, self._sky_idx, where=s.sky)

        # Light falls off with depth into fog; the far floor is all fog, the ceiling none.
        np.multiply(s.depth, -self._cell_m / _FOG_M, out=s.a)
        np.exp(s.a, out=s.a)
        np.copyto(s.a, 0.0, where=s.far)
        np.copyto(s.a, 1.0, where=s.sky)
        np.subtract(1.0, s.a, out=s.b)
        for ch in range(3):
            np.take(self._atlas[ch], s.i3, out=s.u8)
            np.multiply(s.u8, s.a, out=s.c)
            np.multiply(s.b, _FOG_RGB[ch], out=s.px)
            s.c += s.px
            image[..., ch] = s.c
        np.copyto(s.depth, self._range + 1.0, where=s.far)  # nothing hides behind fog
        return s.depth

    # -- billboards -----------------------------------------------------------------------
    def _draw_sprites(
        self,
        image: np.ndarray,
        depth: np.ndarray,
        gx: float,
        gy: float,
        fwd: tuple[float, float],
        right: tuple[float, float],
    ) -> None:
        """Paint the victims, decoys and hot objects in view, far to near, depth-tested."""
        if not self._sprite_art:
            return
        rel_x = self._sprite_xy[:, 0] - gx
        rel_y = self._sprite_xy[:, 1] - gy
        zs = rel_x * fwd[0] + rel_y * fwd[1]
        lat = rel_x * right[0] + rel_y * right[1]
        H, W, f, cy, cam = self.height, self.width, self._f, self._cy, self._cam_h
        for i in np.argsort(-zs):
            z = float(zs[i])
            if z < 0.25 or z > self._range:
                continue
            art = self._sprite_art[i]
            centre = W / 2.0 + f * float(lat[i]) / z
            half_w = f * art.width_m / self._cell_m / (2.0 * z)
            left, right_px = centre - half_w, centre + half_w
            bottom = cy + f * cam / z
            top = cy + f * (cam - art.height_m / self._cell_m) / z
            c0, c1 = max(0, math.ceil(left - 0.5)), min(W, math.ceil(right_px - 0.5))
            r0, r1 = max(0, math.ceil(top - 0.5)), min(H, math.ceil(bottom - 0.5))
            if c0 >= c1 or r0 >= r1:
                continue
            th, tw = art.alpha.shape
            u = ((np.arange(c0, c1) + 0.5 - left) * (tw / (right_px - left))).astype(np.int64)
            v = ((np.arange(r0, r1) + 0.5 - top) * (th / (bottom - top))).astype(np.int64)
            ix = np.ix_(np.clip(v, 0, th - 1), np.clip(u, 0, tw - 1))
            mask = art.alpha[ix] & (depth[r0:r1, c0:c1] > z)
            if not mask.any():
                continue
            fog = math.exp(-z * self._cell_m / _FOG_M)
            fog = 1.0 - (1.0 - fog) * (1.0 - art.glow)  # what glows gives its own light
            patch = image[r0:r1, c0:c1]
            patch[mask] = art.rgb[ix][mask] * fog + np.asarray(_FOG_RGB) * (1.0 - fog)
            depth[r0:r1, c0:c1][mask] = z
