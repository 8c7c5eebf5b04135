"""Victims that can be mistaken (issue 16, point 4): how ``p = f(h, s)`` and the robot, alone
and with an operator, do on generated scenes with warm objects inside the human band,
cooled and partly buried victims and a real 32 × 24 sensor (``GeneratorConfig(heat=...)``).

Candidates: every victim, warm or hot object and decoy of a scene, looked at from each open
cell one or two cells away in a straight line (every cell between reachable), facing it;
``frames`` noisy frames per look (other heat in view stays in view, as it would). A
candidate is positive when a person lies there. Figures: the ROC of ``p`` (true- against
false-positive rate over every threshold, and its area), precision and recall of the
robot's tag threshold (``p > 0.7``), of ``p ≥ 0.5`` and of "tag or ask" (``p ≥ 0.3``), and
``p`` per kind of candidate.

Runs: every scene × start, the nearest-frontier controller (no policy: the identification is
the same for every controller), three ways on the same seeds: the robot alone (autonomous:
an uncertain victim settled at ``p ≥ 0.5``), semi-autonomous with the lab's default
``ConsoleOperator`` (sees only the prompt and the map, errs), and with the oracle
(``--operator oracle``, the truth: for comparison). Figures: victims found, missed, false
tags, precision (found / all tags) and recall (found / victims).
"""

from __future__ import annotations

import itertools
from dataclasses import asdict
from typing import Any

import numpy as np

import sim
from server.deliberation.baselines.nearest_frontier import FrontierBrain
from server.deliberation.controller import Controller
from server.deliberation.decisions import Mode
from server.deliberation.exploration import WEIGHTING_CASES
from server.deliberation.targeting import NearestFrontierPicker
from server.deliberation.training_rules import TrainingRules
from server.deliberation.victims import estimate_victim
from server.lab.episode import run_episode
from server.lab.evaluation import EvaluationConfig, RunSpec, run_seed
from server.lab.operators import SceneJudge, make_operator
from sim import CellKind, Heading, Pose
from sim.sensors import Sensors

CASES = ("equal",)
THRESHOLDS = {
    "tag (p > 0.7)": (0.7, False),
    "p ≥ 0.5": (0.5, True),
    "tag or ask (p ≥ 0.3)": (0.3, True),
}
WAYS = ("robot alone", "robot + console operator", "robot + oracle operator")


def mixed_scenes(count: int, seed: int, heat: str) -> list[sim.Scene]:
    """``count`` generated 20 × 20 scenes, seeds ``seed`` … (the ``heat`` mix)."""
    config = sim.GeneratorConfig(heat=heat)
    return [
        sim.generate_scene(seed=seed + i, config=config, name=f"{heat}-{seed + i}")
        for i in range(count)
    ]


def case_of(scene: sim.Scene, x: int, y: int) -> str | None:
    """The kind of candidate at a cell (``None``: not a candidate)."""
    kind = scene.kind(x, y)
    if kind.is_victim:
        heat = scene.thermal.victim_at(x, y)
        if heat is not None and heat.skin_k is not None and heat.skin_k < 305.0:
            return "victim, cooled"
        if kind is CellKind.BURIED_VICTIM:
            return "victim, buried"
        return "victim, partly buried" if heat is not None else "victim, visible"
    if kind is CellKind.HOT:
        source = scene.thermal.source_at(x, y)
        return "hot object" if source is None or source.kind == "hot" else source.kind
    return "decoy" if kind is CellKind.DECOY else None


def looks(scene: sim.Scene, x: int, y: int) -> list[tuple[Pose, int]]:
    """Poses 1–2 cells away in a straight line, on reachable cells, facing ``(x, y)``."""
    out = []
    for heading in Heading:
        for d in (1, 2):
            px, py = x - heading.dx * d, y - heading.dy * d
            path = [(x - heading.dx * k, y - heading.dy * k) for k in range(1, d + 1)]
            if all(scene.in_bounds(cx, cy) and scene.reachable[cy, cx] for cx, cy in path):
                out.append((Pose(px, py, heading), d))
    return out


def frame_study(scenes: list[sim.Scene], frames: int) -> dict[str, Any]:
    """``p`` of every look at every candidate: ROC, precision/recall, ``p`` per kind."""
    ps: list[float] = []
    positive: list[bool] = []
    by_case: dict[str, list[float]] = {}
    for index, scene in enumerate(scenes):
        sensors = Sensors(scene, seed=20_000 + index)
        for y, x in itertools.product(range(scene.height), range(scene.width)):
            case = case_of(scene, x, y)
            if case is None:
                continue
            for pose, _ in looks(scene, x, y):
                for _ in range(frames):
                    p = estimate_victim(sensors.read(pose).thermal_k).p
                    ps.append(p)
                    positive.append(scene.kind(x, y).is_victim)
                    by_case.setdefault(case, []).append(p)
    p_arr, pos = np.array(ps), np.array(positive)
    cuts = {}
    for name, (threshold, inclusive) in THRESHOLDS.items():
        chosen = p_arr >= threshold if inclusive else p_arr > threshold
        cuts[name] = _pr(int((chosen & pos).sum()), int((chosen & ~pos).sum()), int(pos.sum()))
    return {
        "frames": len(ps),
        "positives": int(pos.sum()),
        "negatives": int((~pos).sum()),
        "roc": roc(p_arr, pos),
        "at": cuts,
        "p_by_case": {
            case: {
                "frames": len(v),
                "mean_p": float(np.mean(v)),
                "tag": float(np.mean(np.array(v) > 0.7)),
                "ask": float(np.mean((np.array(v) >= 0.3) & (np.array(v) <= 0.7))),
            }
            for case, v in sorted(by_case.items())
        },
    }


def roc(p: np.ndarray, positive: np.ndarray) -> dict[str, Any]:
    """True- and false-positive rates of ``p ≥ t`` over every distinct ``t`` (and ``t``
    above the largest), with the area under the curve (trapezoids)."""
    thresholds = np.concatenate([[np.inf], np.unique(p)[::-1]])
    n_pos, n_neg = max(int(positive.sum()), 1), max(int((~positive).sum()), 1)
    tpr = [float(((p >= t) & positive).sum() / n_pos) for t in thresholds]
    fpr = [float(((p >= t) & ~positive).sum() / n_neg) for t in thresholds]
    auc = float(np.trapezoid(tpr, fpr)) if hasattr(np, "trapezoid") else float(np.trapz(tpr, fpr))
    # A readable subset: about 25 points along the curve.
    keep = sorted(set(np.linspace(0, len(thresholds) - 1, 25).astype(int).tolist()))
    return {
        "auc": auc,
        "points": [
            {"p_at_least": float(thresholds[i]), "tpr": tpr[i], "fpr": fpr[i]} for i in keep
        ],
    }


def _pr(found: int, false: int, total: int) -> dict[str, float]:
    return {
        "true_positives": found,
        "false_positives": false,
        "positives": total,
        "precision": found / (found + false) if found + false else float("nan"),
        "recall": found / total if total else float("nan"),
    }


def _episode(scene: sim.Scene, spec: RunSpec, config: EvaluationConfig, mode: Mode) -> Any:
    """One run as ``evaluation.run_one`` makes it for the frontier controller (same brain,
    picker, rules, seed, step limit and ``config.operator``), in ``mode``; with its tags."""
    controller = Controller(
        scene.width,
        scene.height,
        cell_m=scene.cell_m,
        brain=FrontierBrain(),
        mode=mode,
        weights=config.weights_of(spec.case),
        picker=NearestFrontierPicker(),
        rules=TrainingRules(SceneJudge(scene), shield=True),
        seed=spec.seed,
    )
    result = run_episode(
        scene,
        spec.start,
        controller,
        seed=spec.seed,
        max_steps=config.step_limit(scene),
        operator=make_operator(config.operator, scene, seed=spec.seed),
    )
    if mode is Mode.AUTONOMOUS:
        assert result.hc_requests == 0, "an autonomous robot asked the operator"
    return result


def run_study(scenes: list[sim.Scene], progress: Any = None) -> dict[str, Any]:
    """Victims found, missed and false tags per way (robot alone, + console, + oracle),
    with the missed victims and the false tags by kind of cell."""
    cases = tuple((c, WEIGHTING_CASES[c]) for c in CASES)
    configs = {
        op: EvaluationConfig(controller="frontier", cases=cases, repeats=1, operator=op)
        for op in ("console", "oracle")
    }
    ways = (*WAYS, "robot's own tags")
    totals = {way: {"found": 0, "total": 0, "false": 0} for way in ways}
    missed: dict[str, dict[str, int]] = {way: {} for way in ways}
    false: dict[str, dict[str, int]] = {way: {} for way in ways}
    runs = []
    for scene in scenes:
        for start in range(len(scene.starts)):
            seed = run_seed(0, scene.name, start, CASES[0], 0)
            spec = RunSpec(scene.name, start, CASES[0], 0, seed)
            alone = _episode(scene, spec, configs["console"], Mode.AUTONOMOUS)
            console = _episode(scene, spec, configs["console"], Mode.SEMI_AUTO)
            oracle = _episode(scene, spec, configs["oracle"], Mode.SEMI_AUTO)
            tags = {
                WAYS[0]: set(alone.tags),
                WAYS[1]: set(console.tags),
                WAYS[2]: set(oracle.tags),
                "robot's own tags": set(console.own_tags),
            }
            row = {}
            for way, tagged in tags.items():
                found = [v for v in scene.victims if v in tagged]
                wrong = [c for c in tagged if not scene.kind(*c).is_victim]
                row[way] = _counts(len(found), len(scene.victims), len(wrong))
                for key in row[way]:
                    totals[way][key] += row[way][key]
                for cell in scene.victims:
                    if cell not in tagged:
                        _add(missed[way], case_of(scene, *cell) or "?")
                for cell in wrong:
                    _add(false[way], case_of(scene, *cell) or scene.kind(*cell).name.lower())
            runs.append(
                {
                    **asdict(spec),
                    **row,
                    "hc_requests": console.hc_requests,
                    "operator_s": console.operator_s,
                }
            )
            if progress is not None:
                progress()
    return {
        "ways": {
            way: {
                **t,
                "missed": t["total"] - t["found"],
                **{
                    k: v
                    for k, v in _pr(t["found"], t["false"], t["total"]).items()
                    if k in ("precision", "recall")
                },
                "missed_by_kind": dict(sorted(missed[way].items())),
                "false_tags_by_kind": dict(sorted(false[way].items())),
            }
            for way, t in totals.items()
        },
        "runs": runs,
    }


def _add(counter: dict[str, int], key: str) -> None:
    counter[key] = counter.get(key, 0) + 1


def _counts(found: int, total: int, false: int) -> dict[str, int]:
    return {"found": found, "total": total, "false": false}


def study(
    heats: tuple[str, ...], frame_scenes: int, frames: int, run_scenes: int, progress: Any
) -> dict[str, Any]:
    """The frame study and the run study on generated scenes of each heat mix (seeds
    5000 …: none the shipped policy was trained or tuned on)."""
    out = {}
    for heat in heats:
        task = progress.add_task(f"{heat} scenes: runs", total=run_scenes * 3)
        out[heat] = {
            "frame_scenes": frame_scenes,
            "run_scenes": run_scenes,
            "frames": frame_study(mixed_scenes(frame_scenes, 5000, heat), frames),
            "runs": run_study(
                mixed_scenes(run_scenes, 6000, heat), lambda t=task: progress.advance(t)
            ),
        }
    return out


def show(console: Any, results: dict[str, Any]) -> list[tuple[str, float, str, str]]:
    """Print the tables; the rows for the summary table."""
    from rich.table import Table

    rows: list[tuple[str, float, str, str]] = []
    for heat, r in results.items():
        frames = r["frames"]
        table = Table(
            title=f"p = f(h, s) over candidates, {heat} scenes "
            f"({frames['positives']:,} victim looks, {frames['negatives']:,} others)"
        )
        for column in ("candidate", "looks", "mean p", "tagged", "asked"):
            table.add_column(column, justify="left" if column == "candidate" else "right")
        for case, c in frames["p_by_case"].items():
            table.add_row(
                case,
                f"{c['frames']:,}",
                f"{c['mean_p']:.2f}",
                f"{100 * c['tag']:.0f} %",
                f"{100 * c['ask']:.0f} %",
            )
        console.print(table)
        table = Table(
            title=f"precision / recall of p, {heat} scenes (ROC area {frames['roc']['auc']:.3f})"
        )
        for column in ("rule", "precision", "recall"):
            table.add_column(column, justify="left" if column == "rule" else "right")
        for name, pr in frames["at"].items():
            table.add_row(name, f"{pr['precision']:.3f}", f"{pr['recall']:.3f}")
            rows.append((f"{heat}: frames, {name}: precision", 100 * pr["precision"], "%", ""))
            rows.append((f"{heat}: frames, {name}: recall", 100 * pr["recall"], "%", ""))
        console.print(table)
        table = Table(title=f"victims in runs, {heat} scenes ({r['run_scenes']} scenes × 3 starts)")
        for column in ("who", "found", "missed", "false tags", "precision", "recall"):
            table.add_column(column, justify="left" if column == "who" else "right")
        table.add_column("missed, by kind")
        table.add_column("false tags, by kind")
        for way, w in r["runs"]["ways"].items():
            table.add_row(
                way,
                f"{w['found']}/{w['total']}",
                str(w["missed"]),
                str(w["false"]),
                f"{w['precision']:.3f}",
                f"{w['recall']:.3f}",
                ", ".join(f"{k} {n}" for k, n in w["missed_by_kind"].items()),
                ", ".join(f"{k} {n}" for k, n in w["false_tags_by_kind"].items()),
            )
            rows.append((f"{heat}: runs, {way}: precision", 100 * w["precision"], "%", ""))
            rows.append((f"{heat}: runs, {way}: recall", 100 * w["recall"], "%", ""))
        console.print(table)
    return rows
