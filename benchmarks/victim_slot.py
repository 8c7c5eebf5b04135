"""Learning that matters (issue 16, point 2): the victim-call slot, learned against hand rules.

The product controller (MAXQ over the shipped policy, semi-autonomous, the fallible
``ConsoleOperator``) calls each possible victim from its best view: tag, dismiss, or ask the
operator (``server.deliberation.slot_victim``). Stages, each writing ``OUT/STAGE.json`` and
skipped when that file exists (so an interrupted run goes on where it stopped):

``train``: ``--train-scenes`` generated mixed-heat 20 × 20 scenes (generator seeds
``--train-seed`` …, none of them a test scene) × every start, with a uniform random call
(``ExploringSlot``); the bandit table (``OUT/slot.json``, for ``evaluate --victim-slot``)
and each hand rule's value on those calls (inverse propensity: ``rule_value``) — the best
of them on the training scenes is the "best hand rule".

``test``: every hand rule and the learned table on ``--scenes`` (e.g. 30 unseen generated
scenes: ``hri-console scene generate --count 30 --seed 91000 --heat mixed --out DIR``), one
run per scene × start, case ``equal``, the same seeds for every slot (``evaluate``'s plan).

``test`` also runs the ablation ``learned-p-only``: the same table pooled by ``p``'s band
alone (``LearnedSlot.p_only``), the bandit without the shape of the warm region.

``compare``: the objective (victims found − false tags − 0.05 × operator seconds) and its
parts per slot, and the learned slot against the best hand rule, paired by scene × start
cluster, n beside p (``server.lab.slot_compare``).

    python benchmarks/victim_slot.py --scenes DIR --out OUT --jobs 2
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from server.app import load_policy, load_scenes
from server.deliberation.exploration import WEIGHTING_CASES
from server.deliberation.slot_victim import HAND_RULES, LearnedSlot, VictimSlot
from server.lab.evaluation import EvaluationConfig, RunRecord, evaluate
from server.lab.slot_compare import as_dict, compare_slots, markdown
from server.lab.slot_training import (
    OBJECTIVE,
    TRAIN_SEED,
    mixed_scenes,
    rule_value,
    slot_samples,
    train_slot,
)


def _stage(out: Path, name: str, work: Any) -> Any:
    path = out / f"{name}.json"
    if path.exists():
        print(f"{name}: {path} exists, kept")
        return json.loads(path.read_text("utf-8"))
    start = time.monotonic()
    data = work()
    data["seconds"] = round(time.monotonic() - start, 1)
    path.write_text(json.dumps(data, indent=1, allow_nan=False) + "\n", "utf-8")
    print(f"{name}: {data['seconds']} s, wrote {path}")
    return data


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenes", required=True, help="the unseen test scenes (a directory)")
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--train-scenes", type=int, default=40)
    parser.add_argument("--train-seed", type=int, default=TRAIN_SEED)
    parser.add_argument("--min-count", type=int, default=5)
    parser.add_argument("--jobs", type=int, default=1)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    policy, _ = load_policy(None)

    def train() -> dict[str, Any]:
        scenes = mixed_scenes(args.train_scenes, args.train_seed)
        samples = slot_samples(scenes, policy, jobs=args.jobs)
        learned = train_slot(samples, min_count=args.min_count)
        (args.out / "slot.json").write_text(json.dumps(learned.as_dict(), indent=1) + "\n")
        values = {name: rule_value(samples, rule) for name, rule in HAND_RULES.items()}
        values["learned"] = rule_value(samples, learned)  # in-sample: for reference only
        return {
            "train_seeds": [args.train_seed, args.train_seed + args.train_scenes - 1],
            "calls": len(samples),
            "value_per_call_on_training": values,
            "best_rule": max(HAND_RULES, key=lambda n: values[n]),
        }

    trained = _stage(args.out, "train", train)
    learned = LearnedSlot.from_dict(json.loads((args.out / "slot.json").read_text("utf-8")))
    # The ablation: the same table pooled by p's band alone (no shape of the warm region).
    slots: dict[str, VictimSlot] = {
        **HAND_RULES,
        "learned": learned,
        "learned-p-only": learned.p_only(),
    }
    scene_list = [s for s, _ in load_scenes([args.scenes])]

    def test(name: str, slot: VictimSlot) -> dict[str, Any]:
        config = EvaluationConfig(
            controller="maxq",
            cases=(("equal", WEIGHTING_CASES["equal"]),),
            repeats=1,
            victim_slot=slot,
        )
        runs = evaluate(scene_list, config, policy=policy, jobs=args.jobs)
        return {"slot": name, "runs": [r.as_dict() for r in runs]}

    best = str(trained["best_rule"])
    # The learned slot and the best rule first: the comparison that matters is done soonest.
    order = ["learned", best, *(n for n in HAND_RULES if n != best), "learned-p-only"]
    records: dict[str, list[RunRecord]] = {}
    for name in order:
        slot = slots[name]
        data = _stage(args.out, f"test-{name}", lambda n=name, s=slot: test(n, s))
        records[name] = [
            RunRecord(
                **{k: v for k, v in r.items() if k not in ("collision_total", "missed_victims")}
            )
            for r in data["runs"]
        ]
    rows = compare_slots(records, best_rule=best)
    table = markdown(rows, best_rule=best)
    print(f"objective: {OBJECTIVE}; best hand rule on the training scenes: {best}")
    print(table)
    (args.out / "compare.json").write_text(
        json.dumps(
            {"objective": OBJECTIVE, "best_rule": best, "rows": as_dict(rows), "markdown": table},
            indent=1,
            allow_nan=False,
        )
        + "\n"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
