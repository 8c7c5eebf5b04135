"""All of the robot's sensors together, read from one pose with one seeded generator."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from sim.geometry import Pose
from sim.scene import Scene
from sim.sensors.depth import DepthSensor
from sim.sensors.infrared import InfraredSensor
from sim.sensors.terrain import TerrainModel, TerrainParameters
from sim.sensors.thermal import ThermalParameters, ThermalSensor

if TYPE_CHECKING:
    from sim.sensors.camera import CameraRenderer

__all__ = ["SensorReading", "Sensors"]


@dataclass(frozen=True, eq=False)
class SensorReading:
    """What the robot senses at one pose (cameras are separate: see ``Sensors.camera``).

    - ``depth_mm``: float32 ``(24, 32)``, ``D_xy`` of the cell ahead, 0 = no return
      (``sim.sensors.depth`` says what a value means);
    - ``ir_mm``: float64 ``(5,)``, front-left, left, rear, right, front-right; ``inf`` =
      nothing in range;
    - ``thermal_k``: float32 ``(24, 32)``, kelvin;
    - ``points``: float32 ``(N, 3)``, the depth frame's points in world metres.
    """

    pose: Pose
    depth_mm: np.ndarray
    ir_mm: np.ndarray
    thermal_k: np.ndarray
    points: np.ndarray = field(repr=False)


class Sensors:
    """The depth sensor, the five IR rangers, the thermal camera and the colour cameras.

    ``seed`` seeds the sensor noise (and, with the scene's own seed, nothing else: the
    terrain's shape comes from the scene's seed so it is the same on every run).
    ``noise=False`` gives the noise-free readings.
    """

    def __init__(
        self,
        scene: Scene,
        *,
        seed: int | None = None,
        noise: bool = True,
        terrain: TerrainParameters | None = None,
        thermal: ThermalParameters | None = None,
    ) -> None:
        self.scene = scene
        self.terrain = TerrainModel(scene, seed=scene.seed, params=terrain)
        self.depth = DepthSensor(scene, self.terrain)
        self.infrared = InfraredSensor(scene)
        self.thermal = ThermalSensor(scene, params=thermal)
        self._rng = np.random.default_rng(seed) if noise else None
        self._camera: CameraRenderer | None = None

    def reseed(self, seed: int | None) -> None:
        """Restart the noise generator (a no-op when noise is off)."""
        if self._rng is not None:
            self._rng = np.random.default_rng(seed)

    def read(self, pose: Pose) -> SensorReading:
        """Depth, IR, thermal and the depth frame's 3-D points from ``pose``."""
        depth = self.depth.read(pose, self._rng)
        return SensorReading(
            pose=pose,
            depth_mm=depth,
            ir_mm=self.infrared.read(pose, self._rng),
            thermal_k=self.thermal.read(pose, self._rng),
            points=self.depth.points(pose, depth),
        )

    def camera(self, pose: Pose, *, rear: bool = False) -> np.ndarray:
        """The front (or rear) colour camera, ``(120, 160, 3)`` uint8."""
        return self._renderer().render(pose, rear=rear)

    def camera_at(self, x_m: float, y_m: float, yaw: float) -> np.ndarray:
        """The colour camera at any point of the scene (metres) looking along ``yaw``
        (radians, counter-clockwise from east): a frame in the middle of a move."""
        return self._renderer().render_at(x_m, y_m, yaw)

    def _renderer(self) -> CameraRenderer:
        if self._camera is None:
            from sim.sensors.camera import CameraRenderer

            self._camera = CameraRenderer(self.scene)
        return self._camera
