"""The 3-D map of one viser client: belief grid, point cloud, robot, trail, victims, the
exploration direction, the cell a prompt is about, the operator's waypoint and the way ahead.

World frame as in ``sim.geometry``: ``X`` east, ``Y`` north, ``Z`` up, origin at the grid's
south-west corner. The grid is drawn as instanced boxes, one batched mesh per tile of
``TILE`` × ``TILE`` cells, each box coloured and raised by its cell's category (see
``CATEGORY_STYLE``); a change of some cells re-sends only the tiles they are in, never the
world. Everything is client-scoped (``client.scene``): a browser without a token sees none
of it. The robot is a cell-wide box with a heading arrow; the trail shows the last
``TRAIL_SHOWN`` moves, fading with age; labels never overlap (``map_labels``); the layers
``trail``, ``utilities``, ``labels`` and ``points`` can each be switched off (``set_layer``).
"""

from __future__ import annotations

import math

import numpy as np
import viser

from hri_web.panels.map_labels import MapLabels
from hri_web.panels.map_layout import utility_text
from hri_web.panels.map_style import (
    CATEGORY_STYLE,
    CELL_COLORS,
    CELL_HEIGHTS,
    CUBE_FACES,
    CUBE_VERTICES,
    CategoryStyle,
    legend_html,
)
from robot_bridge.types import Heading, Pose
from server.deliberation.cells import CellBelief
from server.deliberation.decisions import Prompt, PromptKind
from server.events import StateSnapshot
from sim.imaging import colorize

__all__ = [
    "CATEGORY_STYLE",
    "LAYERS",
    "TILE",
    "TRAIL_SHOWN",
    "CategoryStyle",
    "MapView",
    "legend_html",
]

TILE = 8
"""Cells per side of one batched mesh: the unit of an incremental map update."""
TRAIL_SHOWN = 40
"""The trail shows the robot's last this many cells, the oldest faintest."""
LAYERS = ("trail", "utilities", "labels", "points")
"""What can be switched off on the map."""
MAX_SHOWN_POINTS = 20_000
"""At most this many points of the belief's cloud are sent to a browser (every n-th)."""


def _yaw_wxyz(yaw: float) -> tuple[float, float, float, float]:
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


_PROMPT_WORDS = {PromptKind.VICTIM: "victim?", PromptKind.DIRECTION: "which way?"}
_AHEAD_COLOURS = {"blocked": (230, 30, 30), "caution": (240, 160, 32)}


class MapView:
    """One client's 3-D map; ``apply_*`` methods take what changed."""

    def __init__(self, scene: viser.SceneApi, width: int, height: int, cell_m: float) -> None:
        self.scene = scene
        self.width, self.height, self.cell_m = width, height, cell_m
        self.grid = np.full((height, width), -1, dtype=np.int16)
        self._tiles: dict[tuple[int, int], viser.BatchedMeshHandle] = {}
        self._victims: dict[tuple[int, int], viser.SceneNodeHandle] = {}
        self._pose: Pose | None = None
        self._place: tuple[float, float, float] | None = None
        self._utilities: tuple[tuple[str, float], ...] | None = None
        self._direction: str | None = None
        self._trail: tuple[Pose, ...] = ()
        self.layers = dict.fromkeys(LAYERS, True)
        self.tile_updates = 0
        """Tiles re-sent so far (the incremental map's cost, for tests and benchmarks)."""
        self.labels = MapLabels(scene, cell_m)
        scene.set_up_direction("+z")
        scene.configure_environment_map("warehouse", environment_intensity=0.25)
        scene.configure_default_lights(True, cast_shadow=False)
        scene.add_grid(
            "/ground",
            width=width * cell_m + 2,
            height=height * cell_m + 2,
            position=(width * cell_m / 2, height * cell_m / 2, -0.02),
            cell_size=cell_m,
            section_size=cell_m * TILE,
        )
        self._robot = scene.add_frame("/robot", show_axes=False, visible=False)
        # At least a cell wide, so it is seen on the whole map; the arrow shows its heading.
        scene.add_box(
            "/robot/body",
            color=(40, 96, 208),
            dimensions=(0.9 * cell_m, 0.8 * cell_m, 0.3),
            position=(0.0, 0.0, 0.2),
        )
        scene.add_arrows(
            "/robot/heading",
            np.array([[[-0.3 * cell_m, 0.0, 0.42], [0.75 * cell_m, 0.0, 0.42]]], np.float32),
            (255, 215, 0),
            shaft_radius=0.07 * cell_m,
            head_radius=0.22 * cell_m,
            head_length=0.35 * cell_m,
        )
        self._trail_line: viser.LineSegmentsHandle | None = None
        self._cloud = scene.add_point_cloud(
            "/points",
            np.zeros((1, 3), dtype=np.float32),
            (200, 200, 200),
            point_size=0.04,
            visible=False,
        )
        self._prompt_box = scene.add_box(
            "/prompt_cell",
            color=(255, 215, 0),
            dimensions=(cell_m, cell_m, 1.2),
            wireframe=True,
            visible=False,
        )
        self._waypoint = scene.add_box(
            "/waypoint",
            color=(0, 200, 200),
            dimensions=(0.8 * cell_m, 0.8 * cell_m, 0.6),
            wireframe=True,
            visible=False,
        )
        self.waypoint: tuple[int, int] | None = None
        self._ahead = scene.add_box(
            "/ahead",
            color=(230, 30, 30),
            dimensions=(0.96 * cell_m, 0.96 * cell_m, 1.0),
            opacity=0.45,
            visible=False,
        )
        self.ahead: tuple[str, tuple[int, int] | None] = ("clear", None)
        self._arrow = scene.add_arrows(
            "/direction",
            np.zeros((1, 2, 3), dtype=np.float32),
            (255, 140, 0),
            shaft_radius=0.06,
            head_radius=0.16,
            head_length=0.3,
            visible=False,
        )

    # -- geometry ---------------------------------------------------------------------------
    def centre(self, x: float, y: float) -> tuple[float, float]:
        """World X, Y of the centre of cell ``(x, y)``."""
        return ((x + 0.5) * self.cell_m, (self.height - y - 0.5) * self.cell_m)

    @property
    def robot_xy(self) -> tuple[float, float] | None:
        """Where the robot is shown now (world X, Y), if it is."""
        return None if self._place is None else self.centre(self._place[0], self._place[1])

    # -- layers -------------------------------------------------------------------------------
    def set_layer(self, layer: str, on: bool) -> None:
        """Show or hide one of ``LAYERS``."""
        if layer not in LAYERS:
            raise ValueError(f"map layer {layer!r}: the layers are {', '.join(LAYERS)}")
        self.layers[layer] = on
        if layer in ("utilities", "labels"):
            self.labels.set_layer(layer, on)
        if layer == "utilities":
            self._place_direction()
        elif layer == "trail" and self._trail_line is not None:
            self._trail_line.visible = on
        elif layer == "points":
            self._cloud.visible = on and len(self._cloud.points) > 1

    # -- the grid -----------------------------------------------------------------------------
    def apply_grid(self, grid: np.ndarray) -> None:
        """Show ``grid`` (``[y, x]`` categories); only tiles that differ are re-sent."""
        changed = np.argwhere(grid.astype(np.int16) != self.grid)
        self.grid = grid.astype(np.int16).copy()
        self._send_tiles({(int(x) // TILE, int(y) // TILE) for y, x in changed})

    def apply_cells(self, cells: dict[tuple[int, int], int]) -> None:
        """Show changed cells ``{(x, y): category}``; re-sends only the tiles they are in."""
        tiles = set()
        for (x, y), category in cells.items():
            if self.grid[y, x] != category:
                self.grid[y, x] = category
                tiles.add((x // TILE, y // TILE))
        self._send_tiles(tiles)

    def _send_tiles(self, tiles: set[tuple[int, int]]) -> None:
        for tx, ty in sorted(tiles):
            x0, y0 = tx * TILE, ty * TILE
            block = self.grid[y0 : y0 + TILE, x0 : x0 + TILE]
            ys, xs = np.mgrid[y0 : y0 + block.shape[0], x0 : x0 + block.shape[1]]
            categories = block.ravel().astype(np.intp)
            heights = CELL_HEIGHTS[categories]
            cx = (xs.ravel() + 0.5) * self.cell_m
            cy = (self.height - ys.ravel() - 0.5) * self.cell_m
            base = np.where(categories == CellBelief.DROP, -0.15, 0.0)
            positions = np.stack([cx, cy, base + heights / 2], axis=1).astype(np.float32)
            side = 0.94 * self.cell_m
            scales = np.stack(
                [np.full_like(heights, side), np.full_like(heights, side), heights], axis=1
            ).astype(np.float32)
            colors = CELL_COLORS[categories]
            handle = self._tiles.get((tx, ty))
            if handle is None:
                self._tiles[(tx, ty)] = self.scene.add_batched_meshes_simple(
                    f"/grid/tile_{tx}_{ty}",
                    CUBE_VERTICES,
                    CUBE_FACES,
                    batched_wxyzs=np.tile(np.array([1, 0, 0, 0], np.float32), (len(heights), 1)),
                    batched_positions=positions,
                    batched_scales=scales,
                    batched_colors=colors,
                    lod="off",
                    flat_shading=True,
                    cast_shadow=False,
                    receive_shadow=False,
                )
            else:
                handle.batched_positions = positions
                handle.batched_scales = scales
                handle.batched_colors = colors
            self.tile_updates += 1

    # -- the robot and its trail --------------------------------------------------------------
    def apply_pose(self, pose: Pose | None) -> None:
        """Place the robot at ``pose``, facing its heading."""
        if pose is None or pose == self._pose:
            return
        self._pose = pose
        self.apply_place((pose.x, pose.y, pose.heading.yaw))
        self._place_direction()
        self._place_ahead()

    def apply_place(self, place: tuple[float, float, float] | None) -> None:
        """Show the robot at grid ``x``, ``y`` (fractional: part-way through a move) facing
        ``yaw``: the video's pose, so the model drives and turns smoothly."""
        if place is None or place == self._place:
            return
        self._place = place
        x, y = self.centre(place[0], place[1])
        self._robot.position = (x, y, 0.0)
        self._robot.wxyz = _yaw_wxyz(place[2])
        self._robot.visible = True
        self.labels.robot_at(self.centre(round(place[0]), round(place[1])))

    def apply_trail(self, trail: tuple[Pose, ...]) -> None:
        """Draw the last ``TRAIL_SHOWN`` cells the robot went through, in order, the older
        fainter (one small line re-sent as the robot goes on)."""
        cells: list[tuple[int, int]] = []
        for pose in trail[-4 * TRAIL_SHOWN :]:
            if not cells or cells[-1] != (pose.x, pose.y):
                cells.append((pose.x, pose.y))
        cells = cells[-(TRAIL_SHOWN + 1) :]
        self._trail = trail
        if len(cells) < 2:
            if self._trail_line is not None:
                self._trail_line.visible = False
            return
        centres = np.array([(*self.centre(x, y), 0.12) for x, y in cells], dtype=np.float32)
        segments = np.stack([centres[:-1], centres[1:]], axis=1)
        age = np.linspace(1.0, 0.0, len(segments))[:, None]  # 1: oldest
        newest, oldest = np.array([40, 96, 208]), np.array([215, 225, 245])
        colours = np.round(newest + (oldest - newest) * age).astype(np.uint8)
        colours = np.repeat(colours[:, None, :], 2, axis=1)
        if self._trail_line is None:
            self._trail_line = self.scene.add_line_segments(
                "/trail", segments, colours, thickness=0.08
            )
        else:
            self._trail_line.points = segments
            self._trail_line.colors = colours
        self._trail_line.visible = self.layers["trail"]

    @property
    def trail_cells(self) -> int:
        """Cells the trail shows now (0 when it is hidden or empty)."""
        line = self._trail_line
        return 0 if line is None or not line.visible else len(line.points) + 1

    def apply_points(self, points: np.ndarray) -> None:
        """Show the belief's point cloud (every n-th point beyond ``MAX_SHOWN_POINTS``)."""
        if len(points) == 0:
            self._cloud.visible = False
            return
        step = max(1, math.ceil(len(points) / MAX_SHOWN_POINTS))
        shown = np.ascontiguousarray(points[::step], dtype=np.float32)
        colors = colorize(shown[:, 2], -0.2, 1.2)
        self._cloud.points = shown
        self._cloud.colors = colors
        self._cloud.visible = self.layers["points"]

    # -- victims, direction, waypoint, the way ahead, prompt ------------------------------------
    def apply_snapshot(self, snapshot: StateSnapshot) -> None:
        """Victims, the exploration direction, the waypoint, the way ahead and the pose of
        a ``state``."""
        self.apply_pose(snapshot.pose)
        tagged = set(snapshot.victims)
        for cell in list(self._victims):
            if cell not in tagged:
                self._victims.pop(cell).remove()
                self.labels.drop(f"victim_{cell[0]}_{cell[1]}")
        for index, cell in enumerate(snapshot.victims):
            if cell in self._victims:
                continue
            x, y = self.centre(*cell)
            self._victims[cell] = self.scene.add_icosphere(
                f"/victims/v_{cell[0]}_{cell[1]}",
                radius=0.22 * self.cell_m,
                color=(230, 20, 50),
                position=(x, y, 0.75),
            )
            self.labels.put(
                f"victim_{cell[0]}_{cell[1]}", f"victim {index + 1}", (x, y), priority=2
            )
        if snapshot.utilities != self._utilities or snapshot.direction != self._direction:
            self._utilities, self._direction = snapshot.utilities, snapshot.direction
            self._place_direction()
        self.apply_waypoint(snapshot.waypoint)
        ahead = self._pose.ahead() if self._pose is not None else None
        if (snapshot.ahead, ahead) != self.ahead:
            self.ahead = (snapshot.ahead, ahead)
            self._place_ahead()

    def apply_waypoint(self, cell: tuple[int, int] | None) -> None:
        """Mark the operator's waypoint (hide the mark when there is none)."""
        if cell == self.waypoint:
            return
        self.waypoint = cell
        if cell is None:
            self._waypoint.visible = False
            self.labels.drop("waypoint")
            return
        x, y = self.centre(*cell)
        self._waypoint.position = (x, y, 0.3)
        self._waypoint.visible = True
        self.labels.put("waypoint", "waypoint", (x, y), priority=3)

    def _place_ahead(self) -> None:
        level, _ = self.ahead
        pose = self._pose
        colour = _AHEAD_COLOURS.get(level)
        if colour is None or pose is None:
            self._ahead.visible = False
            return
        x, y = self.centre(*pose.ahead())
        self._ahead.color = colour
        self._ahead.position = (x, y, 0.5)
        self._ahead.visible = True

    def _place_direction(self) -> None:
        pose, utilities = self._pose, self._utilities
        keys = [f"utility_{h.name}" for h in Heading]
        if pose is None or not utilities or not self.layers["utilities"]:
            self._arrow.visible = False
            for key in keys:
                self.labels.drop(key)
            return
        x, y = self.centre(pose.x, pose.y)
        texts = utility_text(utilities)
        reach = 2.2 * self.cell_m
        for heading in Heading:
            chosen = heading.name == self._direction
            text = texts.get(heading.name, f"{heading.name} —")
            anchor = (x + reach * math.cos(heading.yaw), y + reach * math.sin(heading.yaw))
            self.labels.put(
                f"utility_{heading.name}",
                f"» {text}" if chosen else text,
                anchor,
                layer="utilities",
                priority=1,
            )
        if self._direction is None:
            self._arrow.visible = False
            return
        yaw = Heading[self._direction].yaw
        start = np.array([x, y, 0.55], dtype=np.float32)
        end = start + np.array([math.cos(yaw), math.sin(yaw), 0.0], np.float32) * 1.6 * self.cell_m
        self._arrow.points = np.stack([start, end])[None]
        self._arrow.visible = True

    def apply_prompt(self, prompt: Prompt | None) -> None:
        """Highlight the cell an open prompt is about (hide it when none is open)."""
        if prompt is None or prompt.cell is None:
            self._prompt_box.visible = False
            self.labels.drop("prompt")
            return
        x, y = self.centre(*prompt.cell)
        self._prompt_box.position = (x, y, 0.6)
        self._prompt_box.visible = True
        words = _PROMPT_WORDS.get(prompt.kind, "take over?")
        self.labels.put("prompt", f"prompt {prompt.id}: {words}", (x, y), priority=4)
