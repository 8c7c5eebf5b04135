"""What viewers see: the console's state now, as the console and the API read it."""

from __future__ import annotations

from typing import TYPE_CHECKING

import sim
from server.driving import driving_state
from server.events import StateSnapshot

if TYPE_CHECKING:
    from server.runtime.runtime import Runtime
    from server.runtime.types import DeliberationController

__all__ = ["coverage_of", "map_cells", "take_snapshot"]


def coverage_of(runtime: Runtime) -> float | None:
    """Share of the scene the belief map has explored (``None`` for a real robot: coverage
    is ground truth)."""
    scene = runtime.scene
    if scene is None:
        return None
    belief = runtime.controller.belief
    return sim.measure_coverage(
        scene, visited=belief.visited, classified=belief.classified
    ).fraction


def take_snapshot(runtime: Runtime) -> StateSnapshot:
    """The console's state now: mode, who drives, the robot's pose, counts, holds and the
    trial."""
    state = runtime.state
    controller = runtime.controller
    belief = controller.belief
    utility = controller.utility
    holder = runtime.control.holder
    counts = dict(state.counts)
    counts["hc_requests"] = controller.hc_requests
    faults = runtime.faults.active
    trial = runtime.trials.status()
    takeover = controller.operator_driving
    return StateSnapshot(
        pose=state.frame.pose if state.frame is not None else belief.pose,
        mode=runtime.mode,
        holder=holder.label if holder else None,
        holder_role=holder.role if holder else None,
        estop=runtime.estop.latched,
        driver=runtime.bridge.driver.name,
        link=runtime.bridge.driver.health().state,
        coverage=coverage_of(runtime),
        victims=tuple(tag.cell for tag in controller.tagged),
        counts=tuple(counts.items()),
        moving=state.running_command is not None,
        operator_driving=takeover,
        done=state.session_over,
        pending_prompt=state.open_prompt.id if state.open_prompt else None,
        last_command_id=state.last_command_id,
        utilities=(
            tuple((h.name, float(u)) for h, u in utility.utilities.items())
            if utility is not None
            else None
        ),
        direction=(
            utility.direction.name
            if utility is not None and utility.direction is not None
            else None
        ),
        faults=tuple((f.code, f.text, f.latched) for f in faults),
        waiting_for_operator=(
            "reconnect" if state.reconnect is not None else "fault" if faults else None
        ),
        trial=trial,
        driving=driving_state(
            estop=runtime.estop.latched,
            trial=trial.state,
            mode=runtime.mode,
            takeover=takeover,
            holder=holder.label if holder else None,
            done=state.session_over,
        ),
        estop_by=runtime.estop.by if runtime.estop.latched else None,
        takeover_resolved=takeover and controller.takeover_resolved,
    )


def map_cells(
    controller: DeliberationController, cells: list[tuple[int, int]] | None = None
) -> tuple[tuple[int, int, int], ...]:
    """Cells of the belief map as ``(x, y, CellBelief value)``: ``cells``, or every one."""
    grid = controller.belief.grid
    if cells is None:
        cells = [(x, y) for y in range(grid.shape[0]) for x in range(grid.shape[1])]
    return tuple((x, y, int(grid[y, x])) for x, y in cells)
