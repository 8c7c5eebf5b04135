"""Victims that can be mistaken, for generated scenes (``GeneratorConfig.heat = "mixed"``).

Given a drawn layout, ``mix_heat`` writes heat options (``sim.heat``) into it:

- of its ``H`` cells, ``hot`` stay hot objects (360 K, outside the human band) and the rest
  become warm objects *inside* the band, a pipe, a radiator or embers in turn from a random
  start, each a few kelvin off its kind's temperature (± 1.5 K, uniform);
- each victim is cooled with chance ``cooled_share``: skin 299–304 K (uniform), from below
  the human band (303 K) to just inside it, as a person lying long in a cold ruin reads;
- buried victims (``v``) show 5–30 % of the body (uniform; the default patch is 10 %), and a
  third of the visible ones (``V``) are partly covered too, 30–80 % shown;
- the sensor is the ``mlx90640`` (NETD, fixed offsets, emissivities).

The draws come from their own stream, seeded by the scene's seed and size, so the layout is
the same draw as a ``"plain"`` scene with the same extra ``H`` cells.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from sim.heat import HEAT_KINDS, HeatSource, ThermalOptions, VictimHeat
from sim.scene import CellKind, Scene

__all__ = ["HEAT_MIXES", "WARM_KINDS", "mix_heat"]

HEAT_MIXES = ("plain", "mixed")
WARM_KINDS = ("pipe", "radiator", "embers")
"""The warm-object kinds a mixed scene draws, in turn."""


def mix_heat(scene: Scene, *, hot: int, cooled_share: float) -> Scene:
    """``scene`` with heat options drawn for its ``H`` cells and victims (module docstring)."""
    rng = np.random.default_rng([scene.seed or 0, scene.width, scene.height, 16])
    ys, xs = np.nonzero(scene.grid == CellKind.HOT)
    order = rng.permutation(len(xs)).tolist()
    first = int(rng.integers(len(WARM_KINDS)))
    sources = []
    for rank, i in enumerate(order[hot:]):
        kind = WARM_KINDS[(first + rank) % len(WARM_KINDS)]
        temp = round(HEAT_KINDS[kind].temp_k + float(rng.uniform(-1.5, 1.5)), 2)
        sources.append(HeatSource(int(xs[i]), int(ys[i]), kind, temp_k=temp))
    victims = []
    for x, y in scene.victims:
        skin = round(float(rng.uniform(299.0, 304.0)), 2) if rng.random() < cooled_share else None
        exposed = None
        if scene.kind(x, y) is CellKind.BURIED_VICTIM:
            exposed = round(float(rng.uniform(0.05, 0.30)), 3)
        elif rng.random() < 1 / 3:
            exposed = round(float(rng.uniform(0.30, 0.80)), 3)
        if skin is not None or exposed is not None:
            victims.append(VictimHeat(x, y, skin_k=skin, exposed=exposed))
    thermal = ThermalOptions(
        sensor="mlx90640",
        sources=tuple(sorted(sources, key=lambda s: (s.y, s.x))),
        victims=tuple(victims),
    )
    return dataclasses.replace(scene, thermal=thermal)
