"""Learning: MAXQ against flat Q-learning over the same state variables and rewards.

Trains both on the same freshly generated scenes (a new layout every trial) and prints
each learner's table size and two convergence figures:

* training curve: the trial at which the epsilon-greedy training reward (10-trial moving
  average) first covers 95 % of the rise to its final level (``convergence_trial``) — under
  the paper's schedule this mostly tells when epsilon reached 0, for either learner;
* greedy evaluation curve: the number of trials after which the frozen greedy policy's mean
  reward on held-out scenes reaches, and from then on never falls below, 95 % of its final
  level (``settled_trial``; final: the mean of the checkpoints in the last tenth), with the
  same at 90 % and 99 % to show the figure does not hang on the choice of 95 %.

Targets (issue 3): MAXQ stores at most 4,288 values (the paper's figure), flat Q far more,
and MAXQ converges in at most half the trials flat Q needs — judged on the greedy evaluation
curve (what the learned policy does), the training curve's figure printed beside it. Flat Q
is the baseline, measured in the same run. With ``--from-csv`` it reports on the curves
``hri-console train`` wrote (``policy-curves.csv`` and, next to it, ``policy-eval.csv``)
instead of training again.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from _common import report

from server.lab.convergence import convergence_trial, settled_trial
from server.lab.training import EvaluationRecord, TrainingConfig, train

PAPER_MAXQ_VALUES = 4288
WINDOW = 10
SHARES = (0.90, 0.95, 0.99)


def summarise(
    learner: str,
    rewards: list[float],
    steps: list[int],
    stored: int,
    evaluations: list[EvaluationRecord],
) -> dict:
    """The figures of one learner's curves."""
    conv = convergence_trial(rewards, window=WINDOW)
    tail = max(1, len(rewards) // 10)
    out: dict = {
        "stored_values": stored,
        "convergence_trial": conv + 1 if conv < len(rewards) else None,
        "final_reward": sum(rewards[-tail:]) / tail,
        "final_steps": sum(steps[-tail:]) / tail,
        "trials": len(rewards),
        "learner": learner,
    }
    if evaluations:
        for share in SHARES:
            s = settled_trial(evaluations, len(rewards), share=share)
            out[f"eval_{round(share * 100)}"] = {
                "final": s.final,
                "threshold": s.threshold,
                "reached": s.reached,
                "settled": s.settled,
                "before": s.before,
            }
        last = evaluations[-1]
        out["eval_last"] = {
            "trial": last.trial,
            "reward": last.reward,
            "fully_explored": last.fully_explored,
            "scenes": last.scenes,
            "collisions": last.collisions,
            "steps": last.steps,
        }
    return out


def _read_evaluations(path: Path) -> dict[str, list[EvaluationRecord]]:
    out: dict[str, list[EvaluationRecord]] = {"maxq": [], "flat": []}
    if not path.exists():
        return out
    with path.open() as f:
        for r in csv.DictReader(f):
            out.setdefault(r["learner"], []).append(
                EvaluationRecord(
                    trial=int(r["trial"]),
                    learner=r["learner"],
                    scenes=int(r["scenes"]),
                    reward=float(r["reward"]),
                    reward_min=float(r["reward_min"]),
                    steps=float(r["steps"]),
                    coverage=float(r["coverage"]),
                    collisions=float(r["collisions"]),
                    fully_explored=int(r["fully_explored"]),
                    exited_early=int(r["exited_early"]),
                    victims_found=int(r["victims_found"]),
                    victims_total=int(r["victims_total"]),
                )
            )
    return out


def _inf(value: int | None) -> float:
    return float("inf") if value is None else float(value)


def _at_most_half(mine: float, baseline: float) -> bool:
    """MAXQ's trial count at most half the baseline's; a MAXQ that never converges never
    meets it (even against a baseline that never does either)."""
    return mine != float("inf") and mine <= baseline / 2


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=300, help="training trials per learner")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--from-csv", metavar="PATH", help="curves written by `train`")
    parser.add_argument(
        "--eval-csv", metavar="PATH", help="its evaluation curve (default: <stem>-eval.csv)"
    )
    parser.add_argument("--json", metavar="PATH", help="write the results as JSON")
    args = parser.parse_args()

    if args.from_csv:
        from server.deliberation.baselines.flat_q import FlatQTable
        from server.deliberation.maxq.learner import MaxQTables

        stored = {"maxq": MaxQTables().stored_values, "flat": FlatQTable().stored_values}
        curves = Path(args.from_csv)
        eval_path = (
            Path(args.eval_csv)
            if args.eval_csv
            else curves.with_name(curves.name.replace("-curves.csv", "-eval.csv"))
        )
        evaluations = _read_evaluations(eval_path)
        with curves.open() as f:
            rows_in = list(csv.DictReader(f))
        learners = {}
        for name in ("maxq", "flat"):
            mine = [r for r in rows_in if r["learner"] == name]
            learners[name] = summarise(
                name,
                [float(r["reward"]) for r in mine],
                [int(r["steps"]) for r in mine],
                stored[name],
                evaluations.get(name, []),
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
                run.evaluations,
            )
    maxq, flat = learners["maxq"], learners["flat"]
    m_conv = maxq["convergence_trial"] or float("inf")
    f_conv = flat["convergence_trial"] or float("inf")
    rows = [
        ("MAXQ stored values", maxq["stored_values"], "values", f"target ≤ {PAPER_MAXQ_VALUES:,}"),
        ("flat Q stored values", flat["stored_values"], "values", "baseline: far more"),
    ]
    evaluated = "eval_95" in maxq and "eval_95" in flat
    if evaluated:
        for share in SHARES:
            key = f"eval_{round(share * 100)}"
            for label, fig in (("MAXQ", maxq), ("flat Q", flat)):
                s = fig[key]
                note = "target ≤ half of flat Q's" if label == "MAXQ" else "baseline"
                sparse = s["before"] is not None and s["settled"] is not None
                if sparse and s["settled"] - s["before"] > 1:
                    note += f" (after {s['before']} not yet)"
                rows.append(
                    (
                        f"{label} greedy: {round(share * 100)} % reached and stays",
                        _inf(s["settled"]),
                        "trials",
                        note if share == 0.95 else "sensitivity",
                    )
                )
        for label, fig in (("MAXQ", maxq), ("flat Q", flat)):
            rows.append(
                (
                    f"{label} greedy: 95 % first reached",
                    _inf(fig["eval_95"]["reached"]),
                    "trials",
                    "may dip below after",
                )
            )
        for label, fig in (("MAXQ", maxq), ("flat Q", flat)):
            rows.append(
                (
                    f"{label} greedy final reward",
                    fig["eval_95"]["final"],
                    "per scene",
                    "checkpoints of the last 10 %",
                )
            )
    rows += [
        ("MAXQ training: trials to 95 %", m_conv, "trials", "training curve, as before"),
        ("flat Q training: trials to 95 %", f_conv, "trials", "training curve, as before"),
        ("MAXQ final reward", maxq["final_reward"], "per trial", "mean of the last 10 %"),
        ("flat Q final reward", flat["final_reward"], "per trial", "mean of the last 10 %"),
        ("MAXQ final steps", maxq["final_steps"], "steps", "per 20 × 20 trial"),
        ("flat Q final steps", flat["final_steps"], "steps", "per 20 × 20 trial"),
    ]
    ok_size = maxq["stored_values"] <= PAPER_MAXQ_VALUES < flat["stored_values"]
    ok_training = _at_most_half(m_conv, f_conv)
    met = {"table_size": ok_size, "convergence_training_curve": ok_training}
    if evaluated:
        m, f = maxq["eval_95"], flat["eval_95"]
        ok_speed = _at_most_half(_inf(m["settled"]), _inf(f["settled"]))
        # Where flat Q's checkpoints are sparse its true settling trial lies after its
        # preceding checkpoint: met "for sure" only if MAXQ's is at most half of that.
        lower = _inf(f["before"]) + 1 if f["settled"] is not None else float("inf")
        met["convergence"] = ok_speed
        met["convergence_whatever_flat_between_checkpoints"] = _at_most_half(
            _inf(m["settled"]), lower
        )
        met["convergence_at_90_and_99"] = all(
            _at_most_half(_inf(maxq[k]["settled"]), _inf(flat[k]["settled"]))
            for k in ("eval_90", "eval_99")
        )
    else:
        ok_speed = ok_training
        met["convergence"] = ok_speed
    report(
        "learning",
        rows,
        figures={
            "maxq": maxq,
            "flat": flat,
            "targets": {"maxq_values_max": PAPER_MAXQ_VALUES, "convergence_ratio_max": 0.5},
            "met": met,
        },
        baseline={"flat": flat},
        json_path=args.json,
    )
    for what, ok in met.items():
        print(f"{what.replace('_', ' ')}: {'met' if ok else 'MISSED'}")
    return 0 if ok_size and ok_speed else 1


if __name__ == "__main__":
    raise SystemExit(main())
