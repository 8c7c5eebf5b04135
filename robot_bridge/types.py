"""The data every robot driver gives and takes: actions, move results, sensor frames, link state.

These are the types that cross the boundary between ``robot_bridge`` and the robot's mind
(``server.deliberation``); they are frozen dataclasses and enums, with numpy arrays inside.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from sim.geometry import Pose

__all__ = [
    "Action",
    "LinkEvent",
    "LinkHealth",
    "LinkState",
    "MoveResult",
    "Odometry",
    "RobotInfo",
    "SensorFrame",
    "VideoFrame",
]


class Action(enum.Enum):
    """A primitive the robot can be told to do (the paper's F, B, rotate θ, plus stop)."""

    FORWARD = "forward"
    """Drive one cell forward."""
    BACKWARD = "backward"
    """Drive one cell backward."""
    ROTATE_LEFT = "rotate_left"
    """Turn 90° to the left (counter-clockwise) on the spot."""
    ROTATE_RIGHT = "rotate_right"
    """Turn 90° to the right (clockwise) on the spot."""
    STOP = "stop"
    """Stop the motors now; a move under way ends ``STOPPED``."""


class MoveResult(enum.Enum):
    """How a move ended."""

    DONE = "done"
    """The robot moved one cell or turned 90°."""
    BLOCKED = "blocked"
    """The robot refused the move before touching anything (an obstacle was sensed)."""
    COLLIDED = "collided"
    """It drove into something and stayed where it was."""
    STUCK = "stuck"
    """Its wheels turned but it did not move (slipping on climbable rubble)."""
    STOPPED = "stopped"
    """STOP, e-stop or a watchdog ended the move early; the robot did not finish it."""
    FELL = "fell"
    """It went over a drop; it cannot move any more."""


@dataclass(frozen=True, slots=True)
class Odometry:
    """Where a robot believes it is, in the frame fixed where it entered the scene.

    Origin at the start cell's centre, ``+y_mm`` along the start heading, ``+x_mm`` to its
    right; ``heading_deg`` 0 is the start heading, growing clockwise (PROTOCOL.md, STATUS).
    """

    x_mm: int
    y_mm: int
    heading_deg: float


@dataclass(frozen=True, eq=False)
class SensorFrame:
    """One look at the world: pose, depth ``D_xy`` of the cell ahead, IR, thermal, cameras.

    ``pose`` is the grid cell and heading: the truth for the simulator; for a serial robot it
    is derived from ``odometry`` when the driver knows the start pose, else ``None``.
    ``depth_mm`` (float32, 24×32, 0 = no return) is the paper's ``D_xy``; ``ir_mm`` (5 values,
    front-left, left, rear, right, front-right; ``inf`` = nothing in range); ``thermal_k``
    (float32, 24×32, kelvin). ``points`` are the depth frame's 3-D points in world metres when
    the source knows them (the simulator). Cameras are separate devices on a real robot.
    """

    time: float
    """Host monotonic clock (seconds) when the frame was complete."""
    pose: Pose | None
    depth_mm: np.ndarray
    ir_mm: np.ndarray
    thermal_k: np.ndarray
    odometry: Odometry | None = None
    points: np.ndarray | None = None
    front_camera: np.ndarray | None = None
    rear_camera: np.ndarray | None = None
    moving: bool = False
    """Whether the wheels were turning."""
    estop: bool = False
    """Whether the e-stop latch is set."""
    battery_mv: int | None = None
    robot_time_ms: int | None = None
    """The robot's own clock, where it reports one (serial STATUS ``t_ms``)."""


@dataclass(frozen=True, eq=False, slots=True)
class VideoFrame:
    """The colour cameras at one instant, at video rate and in the middle of a move too.

    A ``SensorFrame`` is the robot's look after a move, what the controller decides on; the
    video is what the operator watches while it drives, so it comes from its own stream
    (``Bridge.video``). ``front`` and ``rear`` are ``(height, width, 3)`` uint8; ``thermal_k``
    the thermal camera (as in ``SensorFrame``) where the source streams it too; ``place``
    where the robot was, grid ``x``, ``y`` in cells (fractional mid-move) and yaw in radians
    counter-clockwise from east, where the source knows it; ``moving`` whether a move was
    under way.
    """

    time: float
    """Host monotonic clock (seconds) when the images were taken."""
    front: np.ndarray
    rear: np.ndarray | None = None
    thermal_k: np.ndarray | None = None
    place: tuple[float, float, float] | None = None
    moving: bool = False


@dataclass(frozen=True, slots=True)
class RobotInfo:
    """What a robot says about itself when it connects (the serial HELLO_ACK)."""

    port: str
    """Where it was reached: a device path, a ``loop://``/``socket://`` URL or ``"sim"``."""
    protocol: int
    fw_major: int
    fw_minor: int
    ir_count: int
    depth_w: int
    depth_h: int
    thermal_w: int
    thermal_h: int
    watchdog_ms: int
    cell_mm: int


class LinkState(enum.Enum):
    """Where a driver's link to its robot stands."""

    DISCONNECTED = "disconnected"
    CONNECTING = "connecting"
    CONNECTED = "connected"
    LOST = "lost"
    """The port went away or the robot fell silent; the driver is reconnecting."""
    CLOSED = "closed"


@dataclass(frozen=True, slots=True)
class LinkEvent:
    """A change of link state, given to a driver's state callback."""

    state: LinkState
    port: str
    detail: str
    time: float
    """Host monotonic clock (seconds)."""


@dataclass(frozen=True, slots=True)
class LinkHealth:
    """Counters of one link, as seen by the receiving side."""

    state: LinkState
    packets_sent: int = 0
    packets_received: int = 0
    crc_errors: int = 0
    framing_errors: int = 0
    """Packets dropped for any reason other than the CRC (COBS, length, version, type)."""
    bad_payloads: int = 0
    """Packets with a good CRC whose payload did not fit their type; ignored."""
    lost_packets: int = 0
    """Gaps in the other side's ``seq``."""
    last_heard: float | None = None
    """Host monotonic clock (seconds) of the last valid packet, ``None`` before the first."""
    reconnects: int = 0
    resyncs: int = 0
    """Times the other side's ``seq`` jumped backwards (it restarted, or packets came out of
    order): followed from there, not counted as lost."""
