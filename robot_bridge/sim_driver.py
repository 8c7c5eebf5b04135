"""``SimDriver``: the simulator as a robot, behind the same interface as a serial robot."""

from __future__ import annotations

import asyncio
import time
from typing import Literal

from robot_bridge.errors import NotConnectedError, RobotBusyError, RobotEStoppedError
from robot_bridge.serial.emulator import odometry_of
from robot_bridge.types import (
    Action,
    LinkHealth,
    LinkState,
    MoveResult,
    Odometry,
    RobotInfo,
    SensorFrame,
)
from sim.sensors import Sensors
from sim.world import Move, Outcome, World

__all__ = ["SimDriver"]

_OUTCOMES = {
    Outcome.DONE: MoveResult.DONE,
    Outcome.COLLIDED: MoveResult.COLLIDED,
    Outcome.STUCK: MoveResult.STUCK,
    Outcome.FELL: MoveResult.FELL,
}
_MOVES = {
    Action.FORWARD: Move.FORWARD,
    Action.BACKWARD: Move.BACKWARD,
    Action.ROTATE_LEFT: Move.ROTATE_LEFT,
    Action.ROTATE_RIGHT: Move.ROTATE_RIGHT,
}


class SimDriver:
    """A simulated robot: ``sim.World`` for motion, ``sim.sensors.Sensors`` for sensing.

    ``move_seconds`` is how long a move takes (real time, 1 s by default); ``speed="max"``
    makes moves instant, for benchmarks and tests. ``cameras`` renders the front and rear
    colour images into each frame.
    """

    def __init__(
        self,
        world: World,
        sensors: Sensors,
        *,
        move_seconds: float = 1.0,
        speed: Literal["real", "max"] = "real",
        cameras: bool = False,
    ) -> None:
        self.world = world
        self.sensors = sensors
        self.move_seconds = 0.0 if speed == "max" else move_seconds
        self.cameras = cameras
        self._origin = world.pose
        self._cell_mm = int(world.scene.cell_m * 1000 + 0.5)
        self._state = LinkState.DISCONNECTED
        self._estop = False
        self._moving = False
        self._stop = asyncio.Event()
        self._moves = 0

    @property
    def name(self) -> str:
        """Always ``"sim"``."""
        return "sim"

    @property
    def info(self) -> RobotInfo | None:
        """The simulated robot's sizes, as HELLO_ACK would give them."""
        if self._state is not LinkState.CONNECTED:
            return None
        return RobotInfo("sim", 1, 1, 0, 5, 32, 24, 32, 24, 500, self._cell_mm)

    def health(self) -> LinkHealth:
        """No link to speak of: only the state and the moves carried out."""
        return LinkHealth(state=self._state, packets_sent=self._moves)

    async def connect(self) -> RobotInfo:
        """Nothing to reach: the simulator is here."""
        self._state = LinkState.CONNECTED
        info = self.info
        assert info is not None
        return info

    async def close(self) -> None:
        """Stop any move and let go."""
        self._stop.set()
        self._state = LinkState.CLOSED

    async def sense(self) -> SensorFrame:
        """Read every sensor at the robot's pose (cameras if enabled)."""
        self._require()
        pose = self.world.pose
        reading = self.sensors.read(pose)
        x_mm, y_mm, cdeg = odometry_of(self._origin, pose, self._cell_mm)
        return SensorFrame(
            time=time.monotonic(),
            pose=pose,
            depth_mm=reading.depth_mm,
            ir_mm=reading.ir_mm,
            thermal_k=reading.thermal_k,
            odometry=Odometry(x_mm, y_mm, cdeg / 100),
            points=reading.points,
            front_camera=self.sensors.camera(pose) if self.cameras else None,
            rear_camera=self.sensors.camera(pose, rear=True) if self.cameras else None,
            moving=self._moving,
            estop=self._estop,
        )

    async def execute(self, action: Action) -> MoveResult:
        """Carry out one move, taking ``move_seconds``; STOP/ESTOP end it STOPPED."""
        self._require()
        if action is Action.STOP:
            await self.stop()
            return MoveResult.STOPPED
        if self._estop:
            raise RobotEStoppedError("the simulated robot's e-stop is latched; reset() clears it")
        if self._moving:
            raise RobotBusyError("the simulated robot is already moving; wait for its result")
        self._moving = True
        self._stop.clear()
        try:
            if self.move_seconds > 0:
                try:
                    await asyncio.wait_for(self._stop.wait(), self.move_seconds)
                    return MoveResult.STOPPED
                except TimeoutError:
                    pass
            self._moves += 1
            return _OUTCOMES[self.world.step(_MOVES[action]).outcome]
        finally:
            self._moving = False

    async def stop(self) -> None:
        """End a move under way (it returns STOPPED)."""
        self._stop.set()

    async def estop(self) -> None:
        """Stop and latch until ``reset``."""
        self._estop = True
        self._stop.set()

    async def reset(self) -> None:
        """Clear the e-stop latch."""
        self._estop = False

    def _require(self) -> None:
        if self._state is not LinkState.CONNECTED:
            raise NotConnectedError(
                f"the simulator driver is {self._state.value}; call connect() first"
            )
