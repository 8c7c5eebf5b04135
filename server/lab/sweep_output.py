"""A sweep's JSON file, kept up to date while the sweep runs (issue 17).

The file is always valid JSON with ``evaluate``'s layout, ``{"runs": [...], "summary":
{...}}``: while the sweep runs (or after it was interrupted) the summary says ``"partial":
true`` with the runs done so far and the units that failed; at the end it holds the
statistics (``sweep_run.summarize_sweep``). It is rewritten whole, atomically (a temporary
file, then a rename), at most every ``every`` seconds of the given clock, so that a sweep
killed at any moment leaves the last good file behind. ``resume`` reads such a file back:
the runs in it are not run again (failed units are), provided the file was written by the
same sweep (``identity``: the grid, the scenes, the policies' contents).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from server.lab.errors import LabError
from server.lab.evaluation import RunRecord
from server.lab.evaluation_stats import strict_json
from server.lab.executor import Outcome
from server.lab.sweep_run import (
    RECORD_FIELDS,
    RunKey,
    SweepPlan,
    SweepUnit,
    run_key,
    summarize_sweep,
)

__all__ = ["ResumeError", "SweepOutput"]


class ResumeError(LabError, ValueError):
    """The file given to ``--resume`` is not a partial result of this sweep."""


class SweepOutput:
    """The runs and failures of a sweep so far, and the JSON file they go to."""

    def __init__(
        self,
        path: Path,
        plan: SweepPlan,
        identity: Mapping[str, Any],
        *,
        about: Mapping[str, Any] | None = None,
        every: float = 2.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.path = path
        self.plan = plan
        self.identity = dict(identity)
        self.about = dict(about or {})
        self.every = every
        self.clock = clock
        self.runs: dict[RunKey, dict[str, Any]] = {}
        self.failed: dict[RunKey, dict[str, Any]] = {}
        self.resumed = 0
        self._written_at: float | None = None
        self._write_cost = 0.0

    def resume(self) -> set[RunKey]:
        """Take the runs of the file at ``path`` (if there is one) as done; their keys.
        ``ResumeError`` if it is not this sweep's."""
        if not self.path.exists():
            return set()
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
            runs = data["runs"]
            config = data["summary"]["config"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ResumeError(
                f"--resume {self.path}: not a sweep's JSON ({type(exc).__name__}: {exc}); "
                "give the --json file of an earlier run of this sweep, or another --json"
            ) from None
        theirs = {key: config.get(key) for key in self.identity}
        ours = strict_json(self.identity)
        if theirs != ours:
            differs = ", ".join(k for k in ours if theirs.get(k) != ours[k])
            raise ResumeError(
                f"--resume {self.path}: written by another sweep (its {differs} differ); "
                "resume with the same sweep file, scenes and policies, or give another --json"
            )
        planned = {self.plan.key(u) for u in self.plan.units}
        for run in runs:
            missing = [name for name in RECORD_FIELDS if name not in run]
            if missing:
                raise ResumeError(
                    f"--resume {self.path}: its runs lack {', '.join(missing)}, so an older "
                    "console wrote them and this one's runs may differ; give another --json"
                )
            key = run_key(run)
            if key not in planned:
                raise ResumeError(f"--resume {self.path}: run {key} is not in this sweep")
            self.runs[key] = run
        self.resumed = len(self.runs)
        return set(self.runs)

    def add(self, unit: SweepUnit, outcome: Outcome[Any, RunRecord]) -> None:
        """Keep a unit's run, or its failure; rewrite the file when it is time."""
        key = self.plan.key(unit)
        if outcome.ok and outcome.result is not None:
            self.runs[key] = self.plan.run_dict(unit, outcome.result)
            self.failed.pop(key, None)
        else:
            group = self.plan.groups[unit.group]
            self.failed[key] = {
                "controller": group.controller,
                "policy": group.policy,
                "base_seed": group.seed,
                "scene": unit.spec.scene,
                "start": unit.spec.start,
                "case": unit.spec.case,
                "repeat": unit.spec.repeat,
                "seed": unit.spec.seed,
                "attempts": outcome.attempts,
                "error": outcome.error,
            }
        now = self.clock()
        if self._written_at is None or now - self._written_at >= max(
            self.every, 5 * self._write_cost
        ):
            self.write()

    def ordered_runs(self) -> list[dict[str, Any]]:
        """The runs in the plan's order."""
        keys = (self.plan.key(u) for u in self.plan.units)
        return [self.runs[key] for key in keys if key in self.runs]

    def write(self, summary: Mapping[str, Any] | None = None) -> None:
        """Write the file: partial (no ``summary``) or final."""
        start = time.perf_counter()
        config = {**self.identity, **self.about}
        if summary is None:
            body: dict[str, Any] = {
                "partial": True,
                "done": len(self.runs),
                "planned": len(self.plan.units),
                "failed": list(self.failed.values()),
                "config": config,
            }
        else:
            body = {**summary, "partial": False, "config": config}
        data = {"runs": self.ordered_runs(), "summary": body}
        text = json.dumps(strict_json(data), indent=1, allow_nan=False) + "\n"
        temporary = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        temporary.write_text(text, encoding="utf-8")
        os.replace(temporary, self.path)
        self._written_at = self.clock()
        self._write_cost = time.perf_counter() - start

    def finish(self) -> dict[str, Any]:
        """The summary of every run; the final file written."""
        runs = self.ordered_runs()
        summary = summarize_sweep(self.plan, runs, list(self.failed.values()))
        self.write(summary)
        return summary
