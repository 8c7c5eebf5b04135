"""The disaster scene: a grid of cell kinds with its starts (SCENES.md, version 1)."""

from __future__ import annotations

import enum
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from sim.geometry import Heading, Pose
from sim.heat import ThermalOptions

__all__ = ["DEFAULT_CELL_M", "CellKind", "Scene"]

DEFAULT_CELL_M = 0.9165
"""Cell side in metres when a scene does not say (0.84 m² cells, as in the paper)."""


class CellKind(enum.IntEnum):
    """What fills one cell; the value is stored in ``Scene.grid``."""

    OPEN = 0
    CLIMBABLE = 1
    RUBBLE = 2
    DROP = 3
    VICTIM = 4
    BURIED_VICTIM = 5
    HOT = 6
    DECOY = 7

    @property
    def char(self) -> str:
        """The character of this kind in a scene file."""
        return _CHARS[self]

    @classmethod
    def from_char(cls, char: str) -> CellKind:
        """The kind of a scene-file character; ``KeyError`` when there is none."""
        return _KINDS[char]

    @property
    def passable(self) -> bool:
        """Whether the robot may drive into a cell of this kind (falling aside)."""
        return self in (CellKind.OPEN, CellKind.CLIMBABLE)

    @property
    def is_victim(self) -> bool:
        """Whether a person lies in a cell of this kind."""
        return self in (CellKind.VICTIM, CellKind.BURIED_VICTIM)


_CHARS = {
    CellKind.OPEN: ".",
    CellKind.CLIMBABLE: "c",
    CellKind.RUBBLE: "#",
    CellKind.DROP: "D",
    CellKind.VICTIM: "V",
    CellKind.BURIED_VICTIM: "v",
    CellKind.HOT: "H",
    CellKind.DECOY: "R",
}
_KINDS = {c: k for k, c in _CHARS.items()}
CELL_CHARS = "".join(_CHARS.values())

_PASSABLE = np.array([k.passable for k in CellKind])
_VICTIM = np.array([k.is_victim for k in CellKind])


@dataclass(frozen=True, eq=False)
class Scene:
    """A scene: name, cell size, starts, optional seed, the grid of ``CellKind`` values and
    its heat options (``sim.heat``: none by default).

    ``grid[y, x]`` is the kind of the cell in column ``x``, row ``y`` (row 0 north). The
    array is read-only; scenes compare equal when every field and every cell agree.
    """

    name: str
    grid: np.ndarray
    starts: tuple[Pose, ...]
    cell_m: float = DEFAULT_CELL_M
    seed: int | None = None
    thermal: ThermalOptions = field(default_factory=ThermalOptions)
    _reachable: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        grid = np.array(self.grid, dtype=np.uint8, copy=True)
        if grid.ndim != 2 or grid.size == 0:
            raise ValueError(f"scene {self.name!r}: the grid must be a non-empty 2-D array")
        if int(grid.max()) >= len(CellKind):
            raise ValueError(f"scene {self.name!r}: grid holds a value that is no CellKind")
        grid.setflags(write=False)
        object.__setattr__(self, "grid", grid)
        object.__setattr__(self, "starts", tuple(self.starts))
        for start in self.starts:
            if not self.in_bounds(start.x, start.y):
                raise ValueError(f"scene {self.name!r}: start {start} lies outside the grid")
        self._check_thermal()
        reachable = self._flood(self.starts)
        reachable.setflags(write=False)
        object.__setattr__(self, "_reachable", reachable)

    def _check_thermal(self) -> None:
        if not isinstance(self.thermal, ThermalOptions):
            raise ValueError(f"scene {self.name!r}: thermal must be sim.heat.ThermalOptions")
        wants = [(s.x, s.y, "heat", (CellKind.HOT,)) for s in self.thermal.sources] + [
            (v.x, v.y, "victim", (CellKind.VICTIM, CellKind.BURIED_VICTIM))
            for v in self.thermal.victims
        ]
        for x, y, key, kinds in wants:
            if not self.in_bounds(x, y) or self.kind(x, y) not in kinds:
                chars = " or ".join(repr(k.char) for k in kinds)
                raise ValueError(
                    f"scene {self.name!r}: {key} option at {x} {y} needs a {chars} cell"
                )

    # -- shape -------------------------------------------------------------------------
    @property
    def width(self) -> int:
        """Number of columns."""
        return int(self.grid.shape[1])

    @property
    def height(self) -> int:
        """Number of rows."""
        return int(self.grid.shape[0])

    def in_bounds(self, x: int, y: int) -> bool:
        """Whether ``(x, y)`` is a cell of the grid (beyond it are walls)."""
        return 0 <= x < self.width and 0 <= y < self.height

    def kind(self, x: int, y: int) -> CellKind:
        """The kind of a cell; cells beyond the grid are walls, i.e. ``RUBBLE``."""
        if not self.in_bounds(x, y):
            return CellKind.RUBBLE
        return CellKind(int(self.grid[y, x]))

    def cell_centre(self, x: float, y: float) -> tuple[float, float]:
        """World ``(X, Y)`` in metres of a cell's centre (see ``sim.geometry``)."""
        return (x + 0.5) * self.cell_m, (self.height - y - 0.5) * self.cell_m

    # -- what a benchmark measures ---------------------------------------------------------
    @property
    def reachable(self) -> np.ndarray:
        """Boolean mask of cells that are open or climbable and 4-connected to a start."""
        return self._reachable

    def reachable_from(self, pose: Pose) -> np.ndarray:
        """Boolean mask of the passable cells 4-connected to ``pose``'s cell."""
        return self._flood((pose,))

    @property
    def border(self) -> np.ndarray:
        """Boolean mask of the cells that are not reachable but 4-border a reachable cell.

        These are what the robot must classify (face from a neighbour) or identify as a
        victim before the scene counts as fully explored; the reachable cells themselves are
        known by visiting them.
        """
        r = self._reachable
        near = np.zeros_like(r)
        near[1:, :] |= r[:-1, :]
        near[:-1, :] |= r[1:, :]
        near[:, 1:] |= r[:, :-1]
        near[:, :-1] |= r[:, 1:]
        return near & ~r

    @property
    def victims(self) -> tuple[tuple[int, int], ...]:
        """``(x, y)`` of every victim, visible or buried, in reading order."""
        ys, xs = np.nonzero(_VICTIM[self.grid])
        return tuple((int(x), int(y)) for x, y in zip(xs, ys, strict=True))

    def counts(self) -> dict[CellKind, int]:
        """How many cells of each kind the grid holds."""
        values = np.bincount(self.grid.ravel(), minlength=len(CellKind))
        return {k: int(values[k]) for k in CellKind}

    def _flood(self, poses: tuple[Pose, ...]) -> np.ndarray:
        passable = _PASSABLE[self.grid]
        seen = np.zeros(self.grid.shape, dtype=bool)
        queue: deque[tuple[int, int]] = deque()
        for p in poses:
            if self.in_bounds(p.x, p.y) and passable[p.y, p.x] and not seen[p.y, p.x]:
                seen[p.y, p.x] = True
                queue.append((p.x, p.y))
        h, w = self.grid.shape
        while queue:
            x, y = queue.popleft()
            for d in Heading:
                nx, ny = x + d.dx, y + d.dy
                if 0 <= nx < w and 0 <= ny < h and passable[ny, nx] and not seen[ny, nx]:
                    seen[ny, nx] = True
                    queue.append((nx, ny))
        return seen

    # -- value semantics ---------------------------------------------------------------
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scene):
            return NotImplemented
        return (
            self.name == other.name
            and self.cell_m == other.cell_m
            and self.starts == other.starts
            and self.seed == other.seed
            and self.thermal == other.thermal
            and np.array_equal(self.grid, other.grid)
        )

    def __hash__(self) -> int:
        return hash(
            (self.name, self.cell_m, self.starts, self.seed, self.thermal, self.grid.tobytes())
        )

    def rows(self) -> list[str]:
        """The grid as scene-file text rows."""
        return ["".join(_CHARS[CellKind(v)] for v in row) for row in self.grid]
