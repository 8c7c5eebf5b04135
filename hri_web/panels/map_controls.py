"""The map's controls of one viser client: the top-down camera and following the robot,
the layers (trail, utilities, labels, points), picking a waypoint with a click, and the
"way ahead" indicator.

A waypoint is picked the way RViz's "2D Goal Pose" tool works: press "Send robot to a
cell", then click a cell on the map; the click is one-shot (a second press cancels), so a
click that only focuses the 3-D view (for the driving keys) never sends the robot anywhere.
Which cell was clicked is worked out here (``map_layout.cell_of_ray``); whether the robot
may go there is the runtime's to say.
"""

from __future__ import annotations

import html
import threading
from collections.abc import Callable
from typing import Any

import viser

from hri_web.panels.map import LAYERS, MapView
from hri_web.panels.map_layout import cell_of_ray, top_down_view
from server.events import StateSnapshot

__all__ = ["AheadPanel", "MapControls", "ahead_html"]

PICK = "Send robot to a cell"
CANCEL = "Cancel: don't send the robot"
_LAYER_LABELS = {"trail": "Trail", "utilities": "Utilities", "labels": "Labels", "points": "Points"}

_AHEAD_STYLE = {
    "blocked": ("#fde8e8", "#b01010", "BLOCKED AHEAD"),
    "caution": ("#fff3dc", "#8a5a00", "Careful ahead"),
    "clear": ("#e8f5ea", "#1e6b30", "Ahead: clear"),
}


def ahead_html(level: str, reason: str) -> str:
    """The way-ahead indicator: a coloured bar with the level and its reason."""
    background, colour, title = _AHEAD_STYLE.get(level, _AHEAD_STYLE["clear"])
    detail = f": {html.escape(reason)}" if level != "clear" and reason else ""
    weight = "700" if level == "blocked" else "600"
    return (
        f'<div id="ahead-indicator" data-level="{html.escape(level)}" '
        # A fixed height: a change of the text never moves the controls below it.
        f'style="height:40px;box-sizing:border-box;overflow:hidden;padding:3px 8px;'
        f"border-radius:4px;background:{background};color:{colour};font-weight:{weight};"
        f'font-size:12px;line-height:17px" title="{html.escape(reason)}">{title}{detail}</div>'
    )


class AheadPanel:
    """Shows whether a forward move would collide, from each ``state``."""

    def __init__(self, gui: viser.GuiApi, *, order: float) -> None:
        self.view = gui.add_html(ahead_html("clear", ""), order=order)
        self.shown: tuple[str, str] = ("clear", "")

    def apply(self, snapshot: StateSnapshot | None) -> None:
        """Redraw when the way ahead changed."""
        if snapshot is None:
            return
        now = (snapshot.ahead, snapshot.ahead_reason)
        if now != self.shown:
            self.shown = now
            self.view.content = ahead_html(*now)


class MapControls:
    """The "Map" folder of one client (in ``gui``, the current container) for ``view``.
    ``on_cell(cell)`` hears a picked cell (``None``: the click missed the map); with
    ``may_send`` false there is no waypoint button (observers, replays)."""

    def __init__(
        self,
        gui: viser.GuiApi,
        client: viser.ClientHandle,
        view: MapView,
        on_cell: Callable[[tuple[int, int] | None], Any],
        *,
        may_send: bool,
    ) -> None:
        self.client = client
        self.view = view
        self.on_cell = on_cell
        self._lock = threading.Lock()
        self._armed: Callable[[Any], None] | None = None
        self._fitted: tuple[float, tuple[float, float, float]] | None = None
        """The aspect and camera position of the last top-down fit."""
        self._followed: tuple[float, float] | None = None
        self.pick: viser.GuiButtonHandle | None = None
        if may_send:
            self.pick = gui.add_button(PICK, hint="then click a known cell on the map")
            self.pick.on_click(lambda _: self.toggle_pick())
        top = gui.add_button("Top-down view", hint="the whole map from above, north up")
        top.on_click(lambda _: self.fit())
        self.follow = gui.add_checkbox("Follow robot", False, hint="keep the robot in view")
        self.follow.on_update(lambda _: self._follow_now())
        self.layers: dict[str, viser.GuiCheckboxHandle] = {}
        for layer in LAYERS:
            self.layers[layer] = box = gui.add_checkbox(_LAYER_LABELS[layer], True)
            box.on_update(self._layer_switch(layer, box))
        self.fit()
        client.camera.on_update(self._camera_reported)

    def _layer_switch(self, layer: str, box: viser.GuiCheckboxHandle) -> Callable[[Any], None]:
        return lambda _: self.view.set_layer(layer, box.value)

    # -- the camera -----------------------------------------------------------------------------
    def fit(self) -> None:
        """The top-down view of the whole map, fitted to the tab's 3-D view."""
        view = self.view
        camera = self.client.camera
        if camera.update_timestamp == 0.0 or camera.image_height <= 0:
            return  # the tab has not told its view yet: fitted when it does
        fitted = top_down_view(view.width * view.cell_m, view.height * view.cell_m, camera.aspect)
        self._fitted = (camera.aspect, fitted.position)
        with self.client.atomic():
            camera.fov = fitted.fov
            # viser moves look_at along with position: position first, then look_at.
            camera.position = fitted.position
            camera.look_at = fitted.look_at

    def _camera_reported(self, camera: viser.CameraHandle) -> None:
        """The tab told its view's shape: the top-down view is fitted to it, and fitted
        again when the shape changes (a resized window, a panel docked) while the camera
        is still where the last fit put it (the operator has not moved it)."""
        if camera.image_height <= 0:
            return
        fitted = self._fitted
        if fitted is None:
            self.fit()
            return
        aspect, position = fitted
        moved = max(abs(a - b) for a, b in zip(camera.position, position, strict=True))
        if abs(camera.aspect - aspect) > 0.01 * aspect and moved < 1e-3:
            self.fit()

    def follow_robot(self) -> None:
        """While "Follow robot" is on, keep the camera on the robot (its distance and
        angle as the operator left them)."""
        if self.follow.value:
            self._follow_now()

    def _follow_now(self) -> None:
        xy = self.view.robot_xy
        if not self.follow.value or xy is None or xy == self._followed:
            return
        self._followed = xy
        camera = self.client.camera
        if camera.update_timestamp == 0.0:
            return
        look, pos = camera.look_at, camera.position
        dx, dy = xy[0] - look[0], xy[1] - look[1]
        # Moving the position moves look_at with it: the view keeps its angle and distance.
        camera.position = (pos[0] + dx, pos[1] + dy, pos[2])

    # -- picking a waypoint ---------------------------------------------------------------------
    @property
    def picking(self) -> bool:
        """Whether the next click on the map picks a waypoint."""
        return self._armed is not None

    def toggle_pick(self) -> None:
        """Arm the next click on the map to pick a cell, or cancel that."""
        with self._lock:
            if self._armed is not None:
                self._disarm()
                return

            def clicked(event: viser.SceneClickEvent) -> None:
                with self._lock:
                    if self._armed is not clicked:
                        return
                    self._disarm()
                view = self.view
                cell = cell_of_ray(
                    event.ray_origin, event.ray_direction, view.width, view.height, view.cell_m
                )
                self.on_cell(cell)

            self.client.scene.on_click()(clicked)
            self._armed = clicked
            if self.pick is not None:
                self.pick.label = CANCEL

    def _disarm(self) -> None:
        armed, self._armed = self._armed, None
        if armed is not None:
            self.client.scene.remove_click_callback(armed)
        if self.pick is not None:
            self.pick.label = PICK
