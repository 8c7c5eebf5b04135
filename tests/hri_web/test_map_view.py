"""The 3-D map on a real viser scene: a trail of the last cells only, layers that switch,
utilities as shares, and labels that never overlap each other or the robot however the
prompt, the victims, the waypoint and the utilities crowd together."""

from __future__ import annotations

import itertools
from collections.abc import Iterator

import pytest
import viser

from hri_web.panels.map import TRAIL_SHOWN, MapView
from robot_bridge.types import Heading, LinkState, Pose
from server.deliberation.decisions import Mode, Prompt, PromptKind
from server.events import StateSnapshot
from tests.server.process_helpers import free_port


@pytest.fixture(scope="module")
def scene() -> Iterator[viser.SceneApi]:
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    yield server.scene
    server.stop()


def snapshot(**changes: object) -> StateSnapshot:
    values: dict[str, object] = {
        "pose": Pose(5, 5, Heading.E),
        "mode": Mode.SEMI_AUTO,
        "holder": None,
        "holder_role": None,
        "estop": False,
        "driver": "sim",
        "link": LinkState.CONNECTED,
        "coverage": None,
        "victims": (),
        "counts": (),
        "moving": False,
        "operator_driving": False,
        "done": False,
        "pending_prompt": None,
        "last_command_id": None,
    }
    values.update(changes)
    return StateSnapshot(**values)  # type: ignore[arg-type]


def test_the_trail_shows_only_the_last_cells_and_switches_off(scene: viser.SceneApi) -> None:
    view = MapView(scene, 20, 20, 0.9)
    lap = [Pose(x, 2, Heading.E) for x in range(1, 19)] + [
        Pose(x, 3, Heading.W) for x in range(18, 0, -1)
    ]
    view.apply_trail(tuple(lap * 4))
    assert view.trail_cells == TRAIL_SHOWN + 1
    view.set_layer("trail", False)
    assert view.trail_cells == 0
    view.set_layer("trail", True)
    assert view.trail_cells == TRAIL_SHOWN + 1
    with pytest.raises(ValueError, match="the layers are trail, utilities, labels, points"):
        view.set_layer("victims", False)


def test_crowded_labels_never_overlap_and_utilities_are_shares(scene: viser.SceneApi) -> None:
    view = MapView(scene, 20, 20, 0.9)
    view.apply_pose(Pose(5, 5, Heading.E))
    utilities = (("N", 32200.0), ("E", 16100.0), ("S", 0.0), ("W", 32200.0))
    view.apply_snapshot(
        snapshot(
            utilities=utilities,
            direction="N",
            victims=((7, 5), (5, 3), (6, 5)),  # right where the utility labels go
            waypoint=(3, 5),
        )
    )
    view.apply_prompt(Prompt(1, PromptKind.TAKEOVER, "stuck", cell=(7, 5)))
    labels = view.labels
    assert labels.text("utility_N") == "» N 40%" and labels.text("utility_E") == "E 20%"
    assert all("e+" not in (labels.text(k) or "") for k in labels.names())
    boxes = [box for box in labels.placed.values() if box is not None]
    assert len(boxes) >= 8  # 4 utilities, 3 victims, the waypoint, the prompt: few hidden
    robot = view.robot_xy
    assert robot is not None
    for a, b in itertools.combinations(boxes, 2):
        assert not a.overlaps(b), (a, b)
    for box in boxes:
        assert (
            abs(box.centre[0] - robot[0]) >= box.half_width
            or abs(box.centre[1] - robot[1]) >= box.half_height
        ), box

    view.set_layer("utilities", False)
    assert all(not k.startswith("utility_") for k in labels.placed)
    view.set_layer("labels", False)
    assert labels.placed == {}
