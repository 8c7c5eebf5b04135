"""``ConsoleMirror``: what the console knows of the session, fed from the runtime's bus.

The runtime publishes on its asyncio loop; the viser views render from their own thread.
The mirror sits between them: ``apply`` (on the loop) folds each event into the picture and
notes what changed since the views last looked; ``take`` (on the render thread) hands over
those changes at once, under one lock, so a view never sees half an update. Telemetry is
latest-value-wins here as on the bus: a sensor frame or a video frame replaces the last one
not yet rendered; map cells merge, the newest category of a cell winning.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hri_web.panels.prompt_banner import QueuedPrompt, answer_words
from hri_web.panels.trial import end_reason_text
from robot_bridge.types import Pose, SensorFrame, VideoFrame
from server.deliberation.decisions import Prompt
from server.events import (
    Collision,
    ControlChanged,
    DeadmanStop,
    EStopChanged,
    Event,
    FrameSensed,
    MapChanged,
    ModeChanged,
    PromptClosed,
    PromptEscalated,
    PromptOpened,
    SessionEnded,
    SessionStarted,
    StateSnapshot,
    VictimTagged,
    VideoCaptured,
    WeightsChanged,
)
from server.link_events import LinkProblem
from server.trial_events import TrialEnded, TrialStarted

__all__ = ["Changes", "ConsoleMirror", "Notice"]

TRAIL_LENGTH = 5000
"""Poses of the trail kept; beyond it, the older half falls off."""


@dataclass(frozen=True, slots=True)
class Notice:
    """Something the operators are told in passing (a collision, a deadman stop …)."""

    title: str
    body: str
    color: str


@dataclass
class Changes:
    """What changed since the last ``take``: ``None`` / empty where nothing did."""

    full_map: np.ndarray | None = None
    """The whole grid ``[y, x]`` of ``CellBelief`` values, after a new session."""
    cells: dict[tuple[int, int], int] = field(default_factory=dict)
    frame: SensorFrame | None = None
    video: VideoFrame | None = None
    snapshot: StateSnapshot | None = None
    points: np.ndarray | None = None
    trail: tuple[Pose, ...] | None = None
    prompt_opened: Prompt | None = None
    prompt_closed: tuple[int, str, str] | None = None
    """``(prompt id, the answer in plain words or "withdrawn", by)`` of the prompt that closed."""
    notices: list[Notice] = field(default_factory=list)
    weights: tuple[float, float, float] | None = None
    escalated: list[tuple[int, int]] = field(default_factory=list)
    """``(prompt id, times)`` of each escalation since the last ``take``."""

    @property
    def empty(self) -> bool:
        """Whether there is nothing to render."""
        return (
            self.full_map is None
            and not self.cells
            and self.frame is None
            and self.video is None
            and self.snapshot is None
            and self.points is None
            and self.trail is None
            and self.prompt_opened is None
            and self.prompt_closed is None
            and not self.notices
            and self.weights is None
            and not self.escalated
        )


class ConsoleMirror:
    """The console's picture of the session (see the module's docstring).

    ``width`` × ``height`` cells of ``cell_m`` metres; ``points_every_s`` how often the point
    cloud is copied from the belief map (it is the heaviest thing the console sends).
    """

    def __init__(
        self, width: int, height: int, cell_m: float, *, points_every_s: float = 2.0
    ) -> None:
        self._lock = threading.Lock()
        self.ready = threading.Event()
        """Set when something changed; the render thread waits on it."""
        self.points_every_s = points_every_s
        self._last_points = 0.0
        self.reset(width, height, cell_m, np.zeros((height, width), dtype=np.uint8))

    def reset(
        self,
        width: int,
        height: int,
        cell_m: float,
        grid: np.ndarray,
        *,
        trail: tuple[Pose, ...] = (),
        points: np.ndarray | None = None,
    ) -> None:
        """A new session: a fresh map (``grid[y, x]``), no prompt; no trail and no cloud,
        or ``trail`` and ``points`` so far (a replay that jumps to a moment)."""
        with self._lock:
            self.width, self.height, self.cell_m = width, height, cell_m
            self.grid = np.array(grid, dtype=np.uint8)
            self.trail: list[Pose] = list(trail)
            self.frame: SensorFrame | None = None
            self.video: VideoFrame | None = None
            self.snapshot: StateSnapshot | None = None
            self.points = np.zeros((0, 3), dtype=np.float32)
            if points is not None:
                self.points = np.array(points, dtype=np.float32)
            self.prompt: Prompt | None = None
            self.prompts: dict[int, QueuedPrompt] = {}
            """The open prompts, oldest first (``prompt`` is the oldest)."""
            self.now = 0.0
            """The runtime's time of the newest event (the prompts' ages count on it)."""
            self.session_started = time.monotonic()
            self.session_name = ""
            self._pending = Changes(
                full_map=self.grid.copy(),
                trail=tuple(self.trail),
                points=None if points is None else self.points,
            )
        self.ready.set()

    # -- the loop's side ----------------------------------------------------------------------
    def apply(self, event: Event, *, points: Any = None) -> None:
        """Fold ``event`` in. ``points`` returns the belief's cloud (called at most every
        ``points_every_s``, on the loop, as the belief map is the loop's)."""
        body = event.body
        with self._lock:
            pending = self._pending
            self.now = max(self.now, event.time)
            if isinstance(body, FrameSensed):
                self.frame = pending.frame = body.frame
                self._track(body.frame.pose)
                now = time.monotonic()
                if points is not None and now - self._last_points >= self.points_every_s:
                    self._last_points = now
                    cloud = np.array(points(), dtype=np.float32)
                    if len(cloud) != len(self.points):
                        self.points = pending.points = cloud
            elif isinstance(body, VideoCaptured):
                self.video = pending.video = body.video
            elif isinstance(body, MapChanged):
                for x, y, category in body.cells:
                    if 0 <= x < self.width and 0 <= y < self.height:
                        self.grid[y, x] = category
                        pending.cells[(x, y)] = category
            elif isinstance(body, StateSnapshot):
                self.snapshot = pending.snapshot = body
                self._track(body.pose)
            elif isinstance(body, PromptOpened):
                pending.prompt_opened = body.prompt
                pending.prompt_closed = None
                self.prompts[body.prompt.id] = QueuedPrompt(body.prompt, event.time)
                self.prompt = next(iter(self.prompts.values())).prompt
            elif isinstance(body, PromptEscalated):
                queued = self.prompts.get(body.prompt_id)
                if queued is not None:
                    self.prompts[body.prompt_id] = QueuedPrompt(
                        queued.prompt, queued.opened_at, body.times
                    )
                    pending.escalated.append((body.prompt_id, body.times))
            elif isinstance(body, PromptClosed):
                closed = self.prompts.pop(body.prompt_id, None)
                first = next(iter(self.prompts.values()), None)
                self.prompt = None if first is None else first.prompt
                if pending.prompt_opened is not None and pending.prompt_opened.id == body.prompt_id:
                    pending.prompt_opened = None
                kind = closed.prompt.kind if closed is not None else None
                pending.prompt_closed = (
                    body.prompt_id,
                    answer_words(kind, body.response),
                    body.by,
                )
            elif isinstance(body, WeightsChanged):
                pending.weights = (body.w_l, body.w_p, body.w_q)
            elif isinstance(body, SessionStarted):
                self.session_name = f"scene {body.scene}, start {body.start} ({body.driver})"
            else:
                notice = _notice(body)
                if notice is not None:
                    pending.notices.append(notice)
                    del pending.notices[:-5]
        self.ready.set()

    def _track(self, pose: Pose | None) -> None:
        if pose is not None and (not self.trail or self.trail[-1] != pose):
            self.trail.append(pose)
            if len(self.trail) > TRAIL_LENGTH:
                del self.trail[: TRAIL_LENGTH // 2]
            self._pending.trail = tuple(self.trail)

    # -- the render thread's side -------------------------------------------------------------
    def take(self) -> Changes:
        """Everything that changed since the last ``take``."""
        with self._lock:
            changes, self._pending = self._pending, Changes()
            self.ready.clear()
        return changes

    def prompt_queue(self) -> tuple[tuple[QueuedPrompt, ...], float]:
        """The open prompts, oldest first, and the runtime's time now."""
        with self._lock:
            return tuple(self.prompts.values()), self.now

    def whole(self) -> Changes:
        """The whole picture, for a view that starts now."""
        with self._lock:
            return Changes(
                full_map=self.grid.copy(),
                frame=self.frame,
                video=self.video,
                snapshot=self.snapshot,
                points=self.points,
                trail=tuple(self.trail),
                prompt_opened=self.prompt,
            )


def _notice(body: object) -> Notice | None:
    """The notice an event is worth, if any."""
    if isinstance(body, Collision):
        return Notice(
            "Collision",
            f"{body.action.value} ended {body.result.value} ({body.by.value})",
            "orange",
        )
    if isinstance(body, DeadmanStop):
        return Notice("Deadman stop", f"{body.client}: {body.detail}", "orange")
    if isinstance(body, EStopChanged):
        if body.latched:
            return Notice("E-STOP", f"latched by {body.by}", "red")
        return Notice("E-stop reset", f"by {body.by}", "green")
    if isinstance(body, ControlChanged):
        who = body.holder or "nobody"
        return Notice("Control", f"{who} drives ({body.reason})", "blue")
    if isinstance(body, ModeChanged):
        return Notice("Mode", f"{body.previous.value} → {body.mode.value} by {body.by}", "blue")
    if isinstance(body, VictimTagged):
        by = "the operator" if body.by_operator else "the robot"
        return Notice("Victim tagged", f"cell {body.cell}, p = {body.p:.2f}, by {by}", "green")
    if isinstance(body, LinkProblem):
        return Notice("Link problem", body.detail, "red")
    if isinstance(body, SessionEnded):
        return Notice("Session ended", body.reason, "gray")
    if isinstance(body, TrialStarted):
        return Notice("Trial started", f"by {body.by}: the robot may move", "green")
    if isinstance(body, TrialEnded):
        return Notice("Trial ended", f"{end_reason_text(body.reason)}: see the summary", "gray")
    return None
