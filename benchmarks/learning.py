"""Learning: MAXQ against flat Q-learning over the same state variables and rewards.

Trains both on the same freshly generated scenes (a new layout every trial) and prints
each learner's table size and the trial at which its moving-average reward first covers
95 % of the rise to its final level (a 10-trial moving average). Flat Q is the baseline,
measured in the same run.
Targets (issue 3): MAXQ stores at most 4,288 values (the paper's figure), flat Q far more,
and MAXQ converges in at most half the trials flat Q needs. With ``--from-csv`` it reports
on the curves ``hri-console train`` wrote (``policy-curves.csv``) instead of training again.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from _common import report

from server.deliberation.training import (
    TrainingConfig,
    convergence_trial,
    train,
)

PAPER_MAXQ_VALUES = 4288
WINDOW = 10


def summarise(learner: str, rewards: list[float], steps: list[int], stored: int) -> dict:
    """The figures of one learner's curve."""
    conv = convergence_trial(rewards, window=WINDOW)
    tail = max(1, len(rewards) // 10)
    return {
        "stored_values": stored,
        "convergence_trial": conv + 1 if conv < len(rewards) else None,
        "final_reward": sum(rewards[-tail:]) / tail,
        "final_steps": sum(steps[-tail:]) / tail,
        "trials": len(rewards),
        "learner": learner,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=300, help="training trials per learner")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--from-csv", metavar="PATH", help="curves written by `train`")
    parser.add_argument("--json", metavar="PATH", help="write the results as JSON")
    args = parser.parse_args()

    if args.from_csv:
        from server.deliberation.baselines.flat_q import FlatQTable
        from server.deliberation.maxq.learner import MaxQTables

        stored = {"maxq": MaxQTables().stored_values, "flat": FlatQTable().stored_values}
        with Path(args.from_csv).open() as f:
            rows_in = list(csv.DictReader(f))
        learners = {}
        for name in ("maxq", "flat"):
            mine = [r for r in rows_in if r["learner"] == name]
            learners[name] = summarise(
                name,
                [float(r["reward"]) for r in mine],
                [int(r["steps"]) for r in mine],
                stored[name],
            )
    else:
        config = TrainingConfig(trials=args.trials, seed=args.seed)
        learners = {}
        for name in ("maxq", "flat"):
            run = train(name, config)  # type: ignore[arg-type]
            learners[name] = summarise(
                name,
                [r.reward for r in run.records],
                [r.steps for r in run.records],
                run.stored_values,
            )
    maxq, flat = learners["maxq"], learners["flat"]
    m_conv = maxq["convergence_trial"] or float("inf")
    f_conv = flat["convergence_trial"] or float("inf")
    rows = [
        ("MAXQ stored values", maxq["stored_values"], "values", f"target ≤ {PAPER_MAXQ_VALUES:,}"),
        ("flat Q stored values", flat["stored_values"], "values", "baseline: far more"),
        ("MAXQ trials to 95 %", m_conv, "trials", "target ≤ half of flat Q's"),
        ("flat Q trials to 95 %", f_conv, "trials", "baseline"),
        ("MAXQ final reward", maxq["final_reward"], "per trial", "mean of the last 10 %"),
        ("flat Q final reward", flat["final_reward"], "per trial", "mean of the last 10 %"),
        ("MAXQ final steps", maxq["final_steps"], "steps", "per 20 × 20 trial"),
        ("flat Q final steps", flat["final_steps"], "steps", "per 20 × 20 trial"),
    ]
    ok_size = maxq["stored_values"] <= PAPER_MAXQ_VALUES < flat["stored_values"]
    ok_speed = m_conv <= f_conv / 2
    report(
        "learning",
        rows,
        figures={
            "maxq": maxq,
            "flat": flat,
            "targets": {"maxq_values_max": PAPER_MAXQ_VALUES, "convergence_ratio_max": 0.5},
            "met": {"table_size": ok_size, "convergence": ok_speed},
        },
        baseline={"flat": flat},
        json_path=args.json,
    )
    for what, ok in (("table size", ok_size), ("convergence", ok_speed)):
        print(f"{what}: {'met' if ok else 'MISSED'}")
    return 0 if ok_size and ok_speed else 1


if __name__ == "__main__":
    raise SystemExit(main())
