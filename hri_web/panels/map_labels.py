"""The 3-D map's labels, laid out so that none overlaps another or the robot.

Every label of the map (the four region utilities, the open prompt, the tagged victims,
the operator's waypoint) is a viser label sized in scene metres; whenever one changes, all
of them are placed again with ``map_layout.layout_labels`` (top-down, as the map opens)
and a label with no free place is hidden rather than drawn over another. Two layers can be
switched off: ``utilities`` and ``labels`` (the others).
"""

from __future__ import annotations

from dataclasses import dataclass

import viser

from hri_web.panels.map_layout import LabelBox, LabelRequest, layout_labels

__all__ = ["MapLabels"]


@dataclass(slots=True)
class _Label:
    handle: viser.LabelHandle
    request: LabelRequest
    layer: str
    shown: tuple[float, float] | None = None
    """Where the label is shown now (``None``: hidden); only a change is sent."""


class MapLabels:
    """The labels of one client's map; ``cell_m`` sets their size."""

    def __init__(self, scene: viser.SceneApi, cell_m: float) -> None:
        self.scene = scene
        self.cell_m = cell_m
        self.font_m = max(0.12, 0.3 * cell_m)
        self._labels: dict[str, _Label] = {}
        self._robot: tuple[float, float] | None = None
        self.layers = {"utilities": True, "labels": True}
        self.placed: dict[str, LabelBox | None] = {}
        """Where each label went at the last layout (``None``: hidden, no free place)."""

    def put(
        self,
        key: str,
        text: str,
        anchor: tuple[float, float],
        *,
        layer: str = "labels",
        priority: int = 0,
    ) -> None:
        """Show (or move, or re-word) the label ``key`` near the world point ``anchor``."""
        request = LabelRequest(key, text, anchor, self.font_m, priority)
        label = self._labels.get(key)
        if label is not None and label.request == request:
            return
        if label is None:
            handle = self.scene.add_label(
                f"/labels/{key}",
                text,
                font_size_mode="scene",
                font_scene_height=self.font_m,
                anchor="center-center",
                visible=False,
            )
            self._labels[key] = _Label(handle, request, layer)
        else:
            label.request = request
            label.handle.text = text
        self.layout()

    def drop(self, key: str) -> None:
        """Remove the label ``key`` (if shown)."""
        label = self._labels.pop(key, None)
        if label is not None:
            label.handle.remove()
            self.layout()

    def names(self) -> list[str]:
        """The labels there are now."""
        return list(self._labels)

    def text(self, key: str) -> str | None:
        """The text of the label ``key``, if there is one."""
        label = self._labels.get(key)
        return None if label is None else label.request.text

    def robot_at(self, xy: tuple[float, float] | None) -> None:
        """Keep the robot's cell clear of labels."""
        if xy != self._robot:
            self._robot = xy
            self.layout()

    def set_layer(self, layer: str, on: bool) -> None:
        """Show or hide a layer's labels (``utilities`` or ``labels``)."""
        if self.layers.get(layer) != on:
            self.layers[layer] = on
            self.layout()

    def layout(self) -> None:
        """Place every shown label again; none overlaps another or the robot."""
        shown = [lab for lab in self._labels.values() if self.layers.get(lab.layer, True)]
        clear = []
        if self._robot is not None:
            half = 0.55 * self.cell_m
            clear.append(LabelBox("robot", self._robot, half, half))
        self.placed = layout_labels([lab.request for lab in shown], clear)
        for key, label in self._labels.items():
            box = self.placed.get(key)
            where = None if box is None else box.centre
            if where == label.shown:
                continue
            label.shown = where
            if where is None:
                label.handle.visible = False
                continue
            label.handle.position = (where[0], where[1], 0.9)
            label.handle.visible = True
