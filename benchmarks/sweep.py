"""Sweeps (issue 17): what a unit costs on the local executor and on Ray, and what the
five-seed, 50-scene sweep would take on 1, 8 and 64 workers.

Measured on this machine, each executor with ``--workers`` workers (2: a local pool of 2
processes, a local Ray instance of 2 CPUs):

* startup: the time to the first result of a batch of one empty unit (local: spawning the
  workers and importing the console in them; Ray: ``ray.init`` and the first task);
* overhead per unit: empty units (``operator.add``) through a running executor — a batch of
  ``--empty`` units minus a batch of one, per unit, times the workers: the time a worker's
  slot spends on a unit besides the unit's own work (sending it, the result back, Ray's
  scheduling);
* units per second and compute per unit on real units: runs of the evaluation protocol
  (``hri-console sweep``'s units: MAXQ and flat Q from the shipped policy on scenes A, B, C,
  every start, the case ``equal``, ``--repeats``), each run's wall-clock and CPU time inside
  its worker (the CPU time is what a unit costs a core of its own: the projection's figure,
  which holds on a loaded machine too).

The projection: the sweep of issue 17 — two learners (MAXQ, flat Q), five training seeds (a
policy each), 50 scenes of 20 × 20 with 3 starts, the 4 weighting cases, 6 repeats: 36,000
runs — on W workers takes startup + runs × (CPU per unit + overhead) / W, from the measured
per-unit figures (cores like this machine's, one per worker; perfect spreading, no
stragglers; for Ray the overhead measured on one node).

    python benchmarks/sweep.py [--workers 2] [--repeats 1] [--empty 200] [--json PATH]
"""

from __future__ import annotations

import argparse
import operator
import statistics
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import _one_core  # noqa: F401 — before numpy: one core per worker process
from _common import report

import sim
from server.lab.executor import Executor, LocalExecutor
from server.lab.sweep import SweepSpec
from server.lab.sweep_run import plan_sweep, run_sweep
from server.policy_files import shipped_policy

SWEEP = {"learners": 2, "seeds": 5, "scenes": 50, "starts": 3, "cases": 4, "repeats": 6}
WORKERS = (1, 8, 64)


def sweep_runs() -> int:
    """The runs of the projected sweep."""
    total = 1
    for value in SWEEP.values():
        total *= value
    return total


def timed_batch(executor: Executor, units: int) -> float:
    """Seconds for ``units`` empty units."""
    start = time.perf_counter()
    outcomes = executor.run(operator.add, list(range(units)), context=0)
    elapsed = time.perf_counter() - start
    assert all(o.ok for o in outcomes)
    return elapsed


def real_units(executor: Executor, repeats: int) -> dict[str, float]:
    """Runs of the protocol through ``executor``: wall time, units and in-worker compute."""
    scenes = [sim.resolve_scene(name) for name in ("A", "B", "C")]
    spec = SweepSpec(
        source="benchmark",
        controllers=("maxq", "flat"),
        scenes=("A", "B", "C"),
        cases=("equal",),
        repeats=repeats,
    )
    plan = plan_sweep(spec, scenes, ["shipped"])
    start = time.perf_counter()
    done = run_sweep(plan, scenes, [shipped_policy()], executor)
    wall = time.perf_counter() - start
    assert all(o.ok for _, o in done), [o.error for _, o in done if not o.ok]
    return {
        "wall_s": wall,
        "units": len(done),
        "compute_s": statistics.fmean(o.seconds for _, o in done),
        "cpu_s": statistics.fmean(o.cpu_seconds for _, o in done),
    }


def measure(executor: Executor, workers: int, empty: int, repeats: int) -> dict[str, Any]:
    """One executor's figures (see the module's docstring)."""
    startup = timed_batch(executor, 1)
    one = timed_batch(executor, 1)
    many = timed_batch(executor, empty + 1)
    overhead = max(0.0, (many - one) / empty * workers)
    real = real_units(executor, repeats)
    runs = sweep_runs()
    per_unit = real["cpu_s"] + overhead
    return {
        "workers": workers,
        "startup_s": startup,
        "batch_start_s": one,
        "empty_units_per_s": empty / max(1e-9, many - one),
        "overhead_per_unit_ms": 1000 * overhead,
        "units": real["units"],
        "units_per_s": real["units"] / real["wall_s"],
        "compute_per_unit_s": real["compute_s"],
        "cpu_per_unit_s": real["cpu_s"],
        "projected_hours": {str(w): (startup + runs * per_unit / w) / 3600 for w in WORKERS},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2, help="workers of each executor")
    parser.add_argument("--repeats", type=int, default=1, help="repeats of the real units")
    parser.add_argument("--empty", type=int, default=200, help="empty units for the overhead")
    parser.add_argument("--json", metavar="PATH", help="write the results as JSON")
    args = parser.parse_args()

    import ray

    from server.lab.executor_ray import RayExecutor

    figures: dict[str, Any] = {"sweep": {**SWEEP, "runs": sweep_runs()}}
    figures["local"] = measure(LocalExecutor(args.workers), args.workers, args.empty, args.repeats)
    start = time.perf_counter()
    ray.init(num_cpus=args.workers, include_dashboard=False, log_to_driver=False)
    init = time.perf_counter() - start
    try:
        on_ray = measure(RayExecutor(), args.workers, args.empty, args.repeats)
    finally:
        ray.shutdown()
    on_ray["startup_s"] += init
    on_ray["ray_init_s"] = init
    on_ray["projected_hours"] = {
        w: hours + init / 3600 for w, hours in on_ray["projected_hours"].items()
    }
    figures["ray"] = on_ray

    rows: list[tuple[str, float, str, str]] = []
    for name in ("local", "ray"):
        f = figures[name]
        rows += [
            (f"{name}: startup (first result)", f["startup_s"], "s", f"{f['workers']} workers"),
            (f"{name}: overhead per unit", f["overhead_per_unit_ms"], "ms", "empty units"),
            (f"{name}: empty units per second", f["empty_units_per_s"], "/s", ""),
            (f"{name}: real units per second", f["units_per_s"], "/s", f"{f['units']} runs"),
            (f"{name}: wall time per real unit", f["compute_per_unit_s"], "s", "in the worker"),
            (f"{name}: CPU time per real unit", f["cpu_per_unit_s"], "s", "in the worker"),
        ]
        for w in WORKERS:
            hours = f["projected_hours"][str(w)]
            rows.append((f"{name}: {sweep_runs():,} runs on {w} workers", hours, "h", "projected"))
    report("sweep", rows, figures, {"sweep": SWEEP}, args.json)


if __name__ == "__main__":
    main()
