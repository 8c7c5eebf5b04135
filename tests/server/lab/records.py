"""Hand-made run records for the statistics' tests: only the steps and the run's place
(scene, start, case, repeat, controller) matter to them."""

from __future__ import annotations

from server.lab.evaluation import RunRecord

__all__ = ["record"]


def record(
    steps: float,
    *,
    scene: str = "S",
    start: int = 0,
    case: str = "equal",
    repeat: int = 0,
    controller: str = "frontier",
) -> RunRecord:
    """A run of ``steps`` steps that explored everything and found both victims."""
    return RunRecord(
        scene=scene,
        start=start,
        case=case,
        repeat=repeat,
        controller=controller,
        seed=repeat,
        max_steps=3000,
        steps=int(steps),
        fully_explored=True,
        coverage=1.0,
        collisions={},
        victims_found=2,
        victims_total=2,
        false_tags=0,
        hc_requests=1,
        operator_moves=0,
        exited=True,
        fell=False,
        reward=0.0,
    )
