"""How much of a scene a robot has explored, measured the same way by every benchmark.

SCENES.md: a scene is *fully explored* when every reachable cell has been visited and every
cell that borders a reachable cell has been classified by the depth sensor (faced from a
neighbour) or identified as a victim. Cells beyond the grid are walls and need no
classifying. The border is taken 4-connected, because the robot faces a cell only from a
4-neighbour.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.scene import Scene

__all__ = ["Coverage", "measure_coverage"]


@dataclass(frozen=True, slots=True)
class Coverage:
    """Counts of what is known; ``fraction`` and ``fully_explored`` follow from them."""

    visited: int
    """Reachable cells the robot has stood in."""
    reachable: int
    classified: int
    """Border cells classified by depth or identified as victims."""
    border: int

    @property
    def fraction(self) -> float:
        """Share of the cells to know (reachable + border) that are known, 0…1."""
        total = self.reachable + self.border
        return 1.0 if total == 0 else (self.visited + self.classified) / total

    @property
    def percent(self) -> float:
        """``fraction`` in percent."""
        return 100.0 * self.fraction

    @property
    def fully_explored(self) -> bool:
        """Every reachable cell visited and every border cell classified."""
        return self.visited == self.reachable and self.classified == self.border


def _mask(scene: Scene, name: str, value: np.ndarray) -> np.ndarray:
    mask = np.asarray(value, dtype=bool)
    if mask.shape != scene.grid.shape:
        raise ValueError(
            f"{name} mask has shape {mask.shape}, but scene {scene.name!r} is "
            f"{scene.height} rows × {scene.width} columns; pass one value per cell, [y, x]"
        )
    return mask


def measure_coverage(scene: Scene, *, visited: np.ndarray, classified: np.ndarray) -> Coverage:
    """Coverage of ``scene`` given boolean ``[y, x]`` masks of visited and classified cells.

    ``classified`` marks every cell whose kind the robot has determined from the depth
    sensor, or that it identified as a victim; cells outside the border are ignored.
    """
    visited = _mask(scene, "visited", visited)
    classified = _mask(scene, "classified", classified)
    reachable, border = scene.reachable, scene.border
    return Coverage(
        visited=int((visited & reachable).sum()),
        reachable=int(reachable.sum()),
        classified=int((classified & border).sum()),
        border=int(border.sum()),
    )
