"""Headings, poses and the grid's coordinate conventions.

Grid: column ``x`` grows east, row ``y`` grows south, row 0 is the northern edge (SCENES.md).
World (metres, right-handed, z up): ``X`` east, ``Y`` north, origin at the grid's south-west
corner, so cell ``(x, y)`` of a grid ``height`` rows tall has its centre at
``((x + 0.5)·cell_m, (height - y - 0.5)·cell_m)``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

__all__ = ["Heading", "Pose"]


class Heading(enum.IntEnum):
    """The four directions the robot can face, numbered clockwise from north."""

    N = 0
    E = 1
    S = 2
    W = 3

    @property
    def dx(self) -> int:
        """Column step of one cell forward."""
        return (0, 1, 0, -1)[self]

    @property
    def dy(self) -> int:
        """Row step of one cell forward (rows grow south)."""
        return (-1, 0, 1, 0)[self]

    @property
    def yaw(self) -> float:
        """Heading as a world yaw angle in radians, counter-clockwise from east."""
        return (1.5707963267948966, 0.0, -1.5707963267948966, 3.141592653589793)[self]

    def left(self) -> Heading:
        """The heading after a 90° turn to the left."""
        return Heading((self - 1) % 4)

    def right(self) -> Heading:
        """The heading after a 90° turn to the right."""
        return Heading((self + 1) % 4)

    def opposite(self) -> Heading:
        """The heading behind."""
        return Heading((self + 2) % 4)

    @classmethod
    def parse(cls, text: str) -> Heading:
        """Read ``N``, ``E``, ``S`` or ``W``; raise ``ValueError`` naming the bad text."""
        try:
            return cls[text]
        except KeyError:
            raise ValueError(f"heading {text!r} is not one of N E S W") from None


@dataclass(frozen=True, slots=True)
class Pose:
    """The robot's cell and the direction it faces."""

    x: int
    y: int
    heading: Heading

    def ahead(self, steps: int = 1) -> tuple[int, int]:
        """The cell ``steps`` cells in front (negative: behind)."""
        return self.x + steps * self.heading.dx, self.y + steps * self.heading.dy

    def behind(self) -> tuple[int, int]:
        """The cell directly behind."""
        return self.ahead(-1)

    def moved(self, x: int, y: int) -> Pose:
        """The same heading in another cell."""
        return Pose(x, y, self.heading)

    def turned(self, heading: Heading) -> Pose:
        """The same cell facing another way."""
        return Pose(self.x, self.y, heading)

    def __str__(self) -> str:
        return f"{self.x} {self.y} {self.heading.name}"
