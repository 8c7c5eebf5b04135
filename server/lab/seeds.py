"""Training on several seeds (issue 16, point 8): which seeds, and a figure over them.

One seed is one sample of a learning curve: its convergence trial and final reward say
little about the learner until other seeds say how far they spread. ``parse_seeds`` reads
``--seeds`` (``0-4``, ``0,3,7`` or both, ``0-2,9``); ``over_seeds`` gives a figure's mean ±
σ over the seeds, counting the seeds where it is undefined (a curve that never converged)
instead of hiding them. Pure arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["MAX_SEEDS", "OverSeeds", "over_seeds", "parse_seeds"]

MAX_SEEDS = 100
"""More seeds than this in one command is a typo (``0-1000``), not a plan."""


def parse_seeds(text: str) -> list[int]:
    """``"0-4"`` → [0, 1, 2, 3, 4]; ``"0,3,7"``; ``"0-2,9"``. Seeds are whole numbers ≥ 0,
    each once, in the order given. ``ValueError`` says what is wrong and how to write it."""
    seeds: list[int] = []
    for part in text.split(","):
        item = part.strip()
        low, dash, high = item.partition("-")
        try:
            first = int(low)
            last = int(high) if dash else first
        except ValueError:
            raise ValueError(
                f"--seeds {text!r}: {item!r} is not a seed or a range; write e.g. 0-4 or 0,3,7"
            ) from None
        if first < 0 or last < 0:
            raise ValueError(f"--seeds {text!r}: seeds are whole numbers ≥ 0")
        if last < first:
            raise ValueError(f"--seeds {text!r}: the range {item!r} runs backwards")
        for seed in range(first, last + 1):
            if seed in seeds:
                raise ValueError(f"--seeds {text!r}: seed {seed} is given twice")
            seeds.append(seed)
            if len(seeds) > MAX_SEEDS:
                raise ValueError(f"--seeds {text!r}: more than {MAX_SEEDS} seeds")
    return seeds


@dataclass(frozen=True, slots=True)
class OverSeeds:
    """A figure over ``seeds`` runs: mean and σ (ddof 1) of the ``defined`` ones."""

    seeds: int
    defined: int
    mean: float
    sd: float

    def text(self, spec: str = ".0f") -> str:
        """``"681 ± 12"``, ``"15 ± 3 (4 of 5 seeds; 1 never)"``, ``"never"``."""
        if not self.defined:
            return "never"
        shown = format(self.mean, spec)
        if not math.isnan(self.sd):
            shown += f" ± {format(self.sd, spec)}"
        if self.defined < self.seeds:
            shown += f" ({self.defined} of {self.seeds} seeds; {self.seeds - self.defined} never)"
        return shown


def over_seeds(values: Sequence[float | None]) -> OverSeeds:
    """Mean ± σ over the seeds of a figure; ``None`` marks a seed where it is undefined."""
    defined = np.array([v for v in values if v is not None], dtype=float)
    n = int(defined.size)
    mean = float(defined.mean()) if n else math.nan
    sd = float(defined.std(ddof=1)) if n > 1 else math.nan
    return OverSeeds(len(values), n, mean, sd)
