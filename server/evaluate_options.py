"""What ``hri-console evaluate``'s options say, parsed and checked: the weights, the
exploration coefficients, the controllers, the victim call and the executor. Each bad value
is an ``InputError`` that names the option, the part at fault and what to write instead."""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

from server.errors import InputError

if TYPE_CHECKING:
    from server.deliberation.exploration import ExplorationCoefficients, ExplorationWeights
    from server.deliberation.slot_victim import VictimSlot

__all__ = [
    "parse_coefficients",
    "parse_controllers",
    "parse_victim_slot",
    "parse_weights",
    "runner_of",
]

_COEFFICIENT_COUNTS = {"l": 3, "p": 4, "q": 4, "d": 4}


def _numbers(text: str, what: str, example: str) -> tuple[float, ...]:
    values: list[float] = []
    for part in text.split(","):
        try:
            values.append(float(part))
        except ValueError:
            raise InputError(
                f"{what} {text!r}: {part.strip()!r} is not a number; write e.g. {example}"
            ) from None
    return tuple(values)


def parse_weights(text: str) -> ExplorationWeights:
    """``W_L,W_P,W_Q`` as ``ExplorationWeights`` (each a positive number)."""
    from server.deliberation.exploration import ExplorationWeights

    values = _numbers(text, "--weights", "1,1,20")
    if len(values) != 3:
        raise InputError(f"--weights {text!r}: give three numbers w_l,w_p,w_q, e.g. 1,1,20")
    try:
        return ExplorationWeights(*values)
    except ValueError as exc:
        raise InputError(f"--weights {text!r}: {exc}") from None


def parse_coefficients(text: str) -> ExplorationCoefficients:
    """``"l=4,3,2 p=5,4,3,2 q=5,4,3,2 d=3,6,12,24"`` (any of the four, separated by spaces
    or ``;``) as ``ExplorationCoefficients``; the others keep PAPER.md's values."""
    from server.deliberation.exploration import ExplorationCoefficients

    given: dict[str, tuple[float, ...]] = {}
    for item in re.split(r"[;\s]+", text.strip()):
        if not item:
            continue
        key, sep, values = item.partition("=")
        if not sep or key not in _COEFFICIENT_COUNTS:
            raise InputError(
                f"--coefficients {text!r}: {item!r} is not NAME=V1,V2,…; the names are "
                "l (3 values), p, q and d (4 values each), e.g. l=4,3,2"
            )
        if key in given:
            raise InputError(f"--coefficients {text!r}: {key} is given twice")
        given[key] = _numbers(values, f"--coefficients {key}=", "l=4,3,2")
    if not given:
        raise InputError("--coefficients '': give at least one of l=…, p=…, q=…, d=…")
    try:
        return ExplorationCoefficients(**given)  # type: ignore[arg-type]
    except ValueError as exc:
        raise InputError(f"--coefficients {text!r}: {exc}") from None


def runner_of(name: str, jobs: int | None, address: str | None) -> Any:
    """``--executor``: ``None`` for local processes (the evaluation starts them itself), else
    the executor; an ``InputError`` names a bad choice."""
    from server.lab.executor import make_executor

    try:
        if name == "local":
            make_executor("local", workers=jobs, address=address)  # refuses --ray-address
            return None
        return make_executor(name, workers=jobs, address=address)
    except ValueError as exc:
        raise InputError(str(exc)) from None


def parse_controllers(text: str) -> list[str]:
    """``--controller``: one name, a comma-separated list (repeats dropped) or
    ``attribution`` (``evaluation.ATTRIBUTION``: the hand rules and the learners)."""
    from server.lab.evaluation import ATTRIBUTION, CONTROLLERS

    if text.strip() == "attribution":
        return list(ATTRIBUTION)
    names = [part.strip() for part in text.split(",")]
    for name in names:
        if name not in CONTROLLERS:
            shown = "an empty name" if not name else repr(name)
            raise InputError(
                f"--controller {text!r}: {shown} is not a controller; give one of "
                + ", ".join(CONTROLLERS)
                + ", several of them comma-separated, or 'attribution'"
            )
    return list(dict.fromkeys(names))


def parse_victim_slot(text: str) -> VictimSlot:
    """``--victim-slot``: a hand rule's name (``slot_victim.HAND_RULES``) or a learned
    table's JSON file (``LearnedSlot.as_dict``)."""
    from server.deliberation.slot_victim import HAND_RULES
    from server.policy_files import read_victim_slot, shipped_victim_slot

    if text in HAND_RULES:
        return HAND_RULES[text]
    if text == "learned":
        return shipped_victim_slot()
    path = Path(text)
    if not path.is_file():
        raise InputError(
            f"--victim-slot {text!r}: neither a hand rule ({', '.join(HAND_RULES)}), "
            "'learned' (the shipped table) nor a file; give one of those or the slot.json "
            "that benchmarks/victim_slot.py wrote"
        )
    try:
        return read_victim_slot(path)
    except ValueError as exc:
        raise InputError(f"--victim-slot {text}: {exc}") from None
