"""Reading an event log's items: a payload's field, checked (an ``EventLogError`` names the
item's seq and kind, the field and what to do), and the items that make up one trial."""

from __future__ import annotations

import itertools
from typing import Any

from server.deliberation.cells import CellBelief
from server.recording import StoredItem
from server.study.metrics_records import Cell, EventLogError

__all__ = [
    "NONE",
    "belief_of",
    "cell_of",
    "field_of",
    "first_mode",
    "trial_start",
    "trial_window",
]

NONE = type(None)
"""A JSON null's type, for ``field_of``'s ``types``."""


def field_of(item: StoredItem, path: str, types: tuple[type, ...]) -> Any:
    """``item``'s payload field ``path`` (``a.b``), refused unless of one of ``types``."""
    value: Any = item.payload
    for key in path.split("."):
        if not isinstance(value, dict) or key not in value:
            raise EventLogError(
                f"event log item seq {item.seq} ({item.kind}): its payload has no field "
                f"{path!r}; only logs the console recorded (server.recording, schema v1) can "
                "be read: record the trial again, or remove this item"
            )
        value = value[key]
    if (isinstance(value, bool) and bool not in types) or not isinstance(value, types):
        names = " or ".join("null" if t is NONE else t.__name__ for t in types)
        raise EventLogError(
            f"event log item seq {item.seq} ({item.kind}): field {path!r} is {value!r}, "
            f"not {names}; the item is damaged: record the trial again, or remove it"
        )
    return value


def cell_of(item: StoredItem, path: str) -> Cell:
    """``item``'s field ``path`` as a cell: ``[x, y]`` on the wire."""
    value = field_of(item, path, (list,))
    if len(value) != 2 or not all(isinstance(v, int) and not isinstance(v, bool) for v in value):
        raise EventLogError(
            f"event log item seq {item.seq} ({item.kind}): field {path!r} is {value!r}, "
            "not a cell [x, y] of two integers; the item is damaged: remove it"
        )
    return (value[0], value[1])


def belief_of(value: object, where: str) -> CellBelief:
    """A cell category: its name (a ``map_update``'s) or its value (a session row's map)."""
    try:
        if isinstance(value, str):
            return CellBelief[value.upper()]
        if isinstance(value, int) and not isinstance(value, bool):
            return CellBelief(value)
    except (KeyError, ValueError):
        pass
    names = ", ".join(c.name.lower() for c in CellBelief)
    raise EventLogError(f"{where}: {value!r} is no cell category (one of {names})")


def trial_window(items: list[StoredItem]) -> tuple[list[StoredItem], StoredItem | None]:
    """The trial's items: from the first to the first ``trial_ended`` or ``session_ended``
    (or the last), and that end. The trial's clock starts at its ``trial_started``
    (``trial_start``): the items before it (the session waiting for Start) are kept, as the
    map and mode they set count, but their time does not."""
    if not items:
        raise EventLogError("the event log is empty: a trial needs its session's items")
    for before, item in itertools.pairwise(items):
        if item.seq <= before.seq or item.time < before.time:
            raise EventLogError(
                f"event log item seq {item.seq} ({item.kind}) comes after seq {before.seq} "
                "but is not later in seq and time: pass the items in seq order"
            )
    for item in items[1:]:
        if item.kind == "session_started":
            raise EventLogError(
                f"event log item seq {item.seq} starts a second session: a trial is one "
                "session; pass one session's items (SessionStore.items(session_id))"
            )
    for i, item in enumerate(items):
        if item.kind in ("session_ended", "trial_ended"):
            return items[: i + 1], item  # what follows (a second end, states) is not the trial
    return items, None


def trial_start(window: list[StoredItem]) -> float:
    """When the trial's clock starts: its ``trial_started`` (Start was pressed), else the
    first item (a log from before trials waited for Start)."""
    for item in window:
        if item.kind == "trial_started":
            return item.time
    return window[0].time


def first_mode(window: list[StoredItem]) -> str:
    """The mode the trial started in (a log cut from its session_started on still says)."""
    for item in window:
        if item.kind in ("session_started", "mode_changed"):
            key = "data.mode" if item.kind == "session_started" else "data.previous"
            return str(field_of(item, key, (str,)))
        if item.kind == "state":
            return str(field_of(item, "mode", (str,)))
    raise EventLogError(
        "the event log never says the mode (no session_started, state or mode_changed "
        "item): pass the session's items from its session_started on"
    )
