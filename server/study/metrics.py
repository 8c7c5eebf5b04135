"""One trial's metrics, recomputed from its raw event log (docs/study-metrics.md).

The log is what the recorder stored of one session: ``server.recording.StoredItem``s in seq
order, each payload the JSON a WebSocket client got (``state``, ``map_update``, ``prompt``,
``prompt_closed`` and ``event`` messages). The ground truth is the scene the trial ran in.
Nothing here trusts a total the console kept: every figure is counted again from the
events (``server.study.metrics_replay``), so that a report can be checked against the log
it came from, and a new measure can be added to a finished study.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

from server.recording import SessionStore, StoredItem
from server.study.metrics_records import (
    COLLISION_KINDS,
    DRIVING_STATES,
    MEASURES,
    PROMPT_KINDS,
    ControlChange,
    EventLogError,
    GroundTruth,
    Handover,
    Measure,
    PromptRecord,
    TagRecord,
    TrialMetrics,
)
from server.study.metrics_replay import TrialReplay

__all__ = [
    "COLLISION_KINDS",
    "DRIVING_STATES",
    "MEASURES",
    "PROMPT_KINDS",
    "ControlChange",
    "EventLogError",
    "GroundTruth",
    "Handover",
    "Measure",
    "PromptRecord",
    "TagRecord",
    "TrialMetrics",
    "session_metrics",
    "trial_metrics",
]


def trial_metrics(
    items: Iterable[StoredItem],
    truth: GroundTruth,
    *,
    cell_m: float,
    initial_cells: Iterable[Sequence[int]] = (),
    tolerance_cells: int = 0,
) -> TrialMetrics:
    """The metrics of one trial from its items: one session's, in seq order, from its
    ``session_started``; the trial's clock runs from its ``trial_started`` (else the first
    item) to the first ``trial_ended`` or ``session_ended`` (else the last item).

    ``cell_m``: the session's cell side in metres (its row's ``map["cell_m"]``);
    ``initial_cells``: the belief map at the start (``map["cells"]``, ``[x, y, CellBelief
    value]`` each); ``tolerance_cells``: how far (Chebyshev distance, in cells) a tag may
    lie from a true victim and still find it (0, the default: the victim's own cell only).
    ``EventLogError`` names the item and field of a log that cannot be read."""
    if not (isinstance(cell_m, int | float) and math.isfinite(cell_m) and cell_m > 0):
        raise ValueError(f"cell_m = {cell_m!r}: a cell's side must be a positive number of metres")
    if not isinstance(tolerance_cells, int) or tolerance_cells < 0:
        raise ValueError(f"tolerance_cells = {tolerance_cells!r}: must be an integer ≥ 0")
    return TrialReplay(truth, float(cell_m), initial_cells, tolerance_cells).run(items)


def session_metrics(
    store: SessionStore, session_id: int, truth: GroundTruth, *, tolerance_cells: int = 0
) -> TrialMetrics:
    """The metrics of the recorded session ``session_id``, its whole log one trial (the
    cell side and the initial map from its row)."""
    row = store.session(session_id)
    return trial_metrics(
        store.items(session_id),
        truth,
        cell_m=float(row.map["cell_m"]),
        initial_cells=row.map.get("cells", ()),
        tolerance_cells=tolerance_cells,
    )
