"""A click on a known cell of the 3-D map sends the robot there (the operator's waypoint,
like an RViz goal pose), and a click on a cell it cannot go to is refused in plain words.

The runtime, the controller (nearest-frontier brain), the simulator and the viser console
are the real thing, served in-process, on scene A, autonomous (no prompt opens a panel
that would change the 3-D view's shape while the test aims at a cell). The test finds
where a cell shows on the tab's canvas from the top-down view the map opens with
(``map_layout.top_down_view``), fitted to the canvas the browser really has.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from playwright.sync_api import Browser, FloatRect, Page, expect

import sim
from hri_web.panels.map_controls import CANCEL, PICK
from hri_web.panels.map_layout import screen_of, top_down_view
from robot_bridge.bridge import Bridge
from robot_bridge.types import MapSpec
from server.deliberation.baselines.nearest_frontier import FrontierBrain
from server.deliberation.cells import PASSABLE, CellBelief
from server.deliberation.controller import Controller
from server.deliberation.decisions import Mode
from server.deliberation.exploration import ExplorationWeights
from server.deliberation.targeting import NearestFrontierPicker
from server.deliberation.waypoints import WaypointError, plan_waypoint
from server.events import FrameSensed, WaypointEnded, WaypointSet
from server.robots import RobotFactory
from server.runtime import Runtime, RuntimeConfig
from sim.sensors import Sensors
from tests.hri_web.conftest import OPERATOR, console_time_passes, shot, wait_for
from tests.hri_web.test_console import button, open_console
from tests.server.console_helpers import Console, SpyDriver
from tests.server.trial_helpers import heard

pytestmark = pytest.mark.timeout(300)  # software WebGL on a busy machine
START = 2  # (10, 1) facing east, in the open middle of the scene's north side
MOVE_S = 1.0
SLOW_MS = 60_000
"""Software WebGL on a busy 2-core machine can hold a tab for tens of seconds."""


def real_console() -> Console:
    """Scene A with the real controller (nearest-frontier), autonomous, started."""
    scene = sim.load_scene(sim.shipped_scene_path("A"))
    world = sim.World(scene, START, seed=1)
    driver = SpyDriver(world, Sensors(scene, seed=2), move_seconds=MOVE_S, speed="real")
    console = Console(scene, driver, None)  # type: ignore[arg-type]

    def controller(
        spec: MapSpec, mode: Mode, weights: ExplorationWeights, policy: object = None
    ) -> Controller:
        return Controller(
            spec.width,
            spec.height,
            cell_m=spec.cell_m,
            mode=mode,
            weights=weights,
            brain=FrontierBrain(),
            picker=NearestFrontierPicker(),
        )

    console.runtime = Runtime(
        Bridge(driver, quiet_s=1.0),
        controller,  # type: ignore[arg-type]
        start=START,
        mode=Mode.AUTONOMOUS,
        config=RuntimeConfig(autostart=True, video_hz=0.0),  # no cameras: a lighter tab
        robots=RobotFactory(move_seconds=MOVE_S, seed=1),
    )
    return console


def far_known_cell(runtime: Runtime, page: Page) -> tuple[int, int] | None:
    """A known passable cell 5–12 steps from the robot, the farthest such (not one it is
    about to enter anyway), outside the top left of the view where notifications show."""
    belief = runtime.controller.belief
    grid, pose = belief.grid.copy(), belief.pose
    best: tuple[int, tuple[int, int]] | None = None
    box = canvas(page)
    for y, x in np.argwhere(PASSABLE[grid]):
        u, v = where_on_canvas(box, runtime.map_spec, (int(x), int(y)))
        if v < 0.4 and u < 0.75:
            continue
        if not canvas_at(page, box["x"] + u * box["width"], box["y"] + v * box["height"]):
            continue  # under the prompt window or a notification: a click would land there
        try:
            cost = plan_waypoint(grid, pose, (int(x), int(y))).cost
        except WaypointError:
            continue
        if 5 <= cost <= 12 and (best is None or cost > best[0]):
            best = (cost, (int(x), int(y)))
    return None if best is None else best[1]


def canvas_at(page: Page, x: float, y: float) -> bool:
    """Whether a click at (``x``, ``y``) reaches the 3-D view's canvas (nothing over it)."""
    return bool(
        page.evaluate("([x, y]) => document.elementFromPoint(x, y)?.tagName === 'CANVAS'", [x, y])
    )


def canvas(page: Page) -> FloatRect:
    """Where the tab's 3-D view is on the page: the largest canvas (other panels may draw
    on canvases of their own)."""
    boxes = [b for c in page.locator("canvas").all() if (b := c.bounding_box()) is not None]
    assert boxes, "no canvas on the page"
    return max(boxes, key=lambda b: b["width"] * b["height"])


def where_on_canvas(box: FloatRect, spec: MapSpec, cell: tuple[int, int]) -> tuple[float, float]:
    """Where the centre of ``cell`` shows on the 3-D view ``box``, 0…1 across and down (the
    map's top-down view, fitted to the canvas)."""
    aspect = box["width"] / box["height"]
    view = top_down_view(spec.width * spec.cell_m, spec.height * spec.cell_m, aspect)
    x, y = (cell[0] + 0.5) * spec.cell_m, (spec.height - cell[1] - 0.5) * spec.cell_m
    return screen_of(view, (x, y, 0.05), aspect)


def click_cell(page: Page, spec: MapSpec, cell: tuple[int, int]) -> None:
    """Click the centre of ``cell`` on the tab's 3-D view (which nothing may cover there)."""
    box = canvas(page)
    u, v = where_on_canvas(box, spec, cell)
    x, y = box["x"] + u * box["width"], box["y"] + v * box["height"]
    covering = page.evaluate("([x, y]) => document.elementFromPoint(x, y)?.outerHTML", [x, y])
    assert canvas_at(page, x, y), f"cell {cell} at ({x:.0f}, {y:.0f}) is under {covering!r:.200}"
    page.mouse.click(x, y)


def test_a_click_on_a_known_cell_sends_the_robot_there(
    browser: Browser, in_process_factory: Any
) -> None:
    context = browser.new_context(viewport={"width": 1280, "height": 760})
    context.set_default_timeout(SLOW_MS)
    page = context.new_page()
    try:
        check_waypoint_clicks(page, in_process_factory)
    finally:
        context.close()


def check_waypoint_clicks(page: Page, in_process_factory: Any) -> None:
    console = real_console()
    runtime = console.runtime
    events = heard(runtime)
    served = in_process_factory(console)
    open_console(page, served.console(OPERATOR))
    console_time_passes(page)  # the tab reported its view; the map is fitted to it
    spec = runtime.map_spec

    # An unknown cell first: refused, saying why, and the robot is not sent anywhere.
    unknown = next(
        (int(x), int(y))
        for y, x in np.argwhere(runtime.controller.belief.grid == CellBelief.UNKNOWN)
        if x > 14 and y > 14
    )
    button(page, PICK).click()
    expect(button(page, CANCEL)).to_be_visible(timeout=SLOW_MS)
    click_cell(page, spec, unknown)
    expect(page.get_by_text(f"Send to cell ({unknown[0]}, {unknown[1]}) refused")).to_be_visible(
        timeout=SLOW_MS
    )
    expect(page.get_by_text("is not mapped yet", exact=False)).to_be_visible(timeout=SLOW_MS)
    expect(button(page, PICK)).to_be_visible(timeout=SLOW_MS)  # one click, one pick
    assert runtime.waypoints.cell is None

    # Pick first, then choose the cell: whatever the pick shows (a hint, a notification) is
    # on the page by then, and far_known_cell leaves out every cell something covers.
    button(page, PICK).click()
    expect(button(page, CANCEL)).to_be_visible(timeout=SLOW_MS)
    goal = wait_for("a known cell a few steps away", lambda: far_known_cell(runtime, page), 30)
    click_cell(page, spec, goal)
    wait_for(
        f"the waypoint {goal} to be set",
        lambda: any(isinstance(e.body, WaypointSet) for e in events),
        timeout=SLOW_MS / 1000,
    )
    expect(page.get_by_text(f"The robot goes to cell ({goal[0]}, {goal[1]}) next.")).to_be_visible(
        timeout=SLOW_MS
    )
    sent = [e.body for e in events if isinstance(e.body, WaypointSet)]
    assert [(w.cell, w.by) for w in sent] == [(goal, "Operator")]  # the tab's human name
    shot(page, "map-waypoint")

    def reached() -> bool:
        return any(
            isinstance(e.body, WaypointEnded) and e.body.cell == goal and e.body.reason == "reached"
            for e in events
        )

    wait_for("the robot to reach the waypoint", reached, timeout=90)
    # It was there (it explores on afterwards): a look from the goal after the waypoint.
    since = next(i for i, e in enumerate(events) if isinstance(e.body, WaypointSet))
    looks = [e.body.frame.pose for e in events[since:] if isinstance(e.body, FrameSensed)]
    assert any(p is not None and (p.x, p.y) == goal for p in looks)
