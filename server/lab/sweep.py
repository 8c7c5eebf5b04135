"""A sweep file (issue 17): the grid of ``hri-console sweep``, as TOML.

    controllers = ["maxq", "frontier"]   # evaluate's names; default ["maxq"]
    policies = ["runs/p-seed0.npz", "runs/p-seed1.npz"]   # default ["shipped"]
    seeds = [0, 1, 2, 3, 4]              # base seeds (or "0-4"); default [0]
    scenes = ["A", "B", "scenes/"]       # files, directories, or A, B, C; default A, B, C
    cases = ["equal", "travel"]          # or "all" (the default)
    repeats = 6                          # default 6
    max_steps = 400                      # default: evaluate's (3000, or 4 per cell)

Every key may be left out and then takes ``hri-console evaluate``'s default. The grid is
controllers × policies × seeds × scenes × cases × repeats (× each scene's starts), but a
controller that uses no policy (the hand rules, ``maxq-untrained``) is run once per seed,
not once per policy. Paths are relative to the sweep file's folder. ``read_sweep`` refuses
a bad file with a ``SweepFileError`` naming the file, the line and the field.
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from server.deliberation.exploration import WEIGHTING_CASES
from server.lab.errors import LabError
from server.lab.evaluation import CONTROLLERS
from server.lab.seeds import MAX_SEEDS, parse_seeds

__all__ = ["KEYS", "SHIPPED", "SweepFileError", "SweepSpec", "read_sweep"]

KEYS = ("controllers", "policies", "seeds", "scenes", "cases", "repeats", "max_steps")
"""The keys a sweep file may have."""
SHIPPED = "shipped"
"""In ``policies``: the policy the package ships."""
_SHIPPED_SCENES = ("A", "B", "C")


class SweepFileError(LabError, ValueError):
    """A sweep file that cannot be run: the message names the file, line and field."""


@dataclass(frozen=True, slots=True)
class SweepSpec:
    """A sweep file, read and checked: paths made absolute (``None`` in ``policies``: the
    shipped policy), the cases by name, ``max_steps = None`` for evaluate's default."""

    source: str
    controllers: tuple[str, ...] = ("maxq",)
    policies: tuple[str | None, ...] = (None,)
    seeds: tuple[int, ...] = (0,)
    scenes: tuple[str, ...] = _SHIPPED_SCENES
    cases: tuple[str, ...] = tuple(WEIGHTING_CASES)
    repeats: int = 6
    max_steps: int | None = None

    def as_dict(self) -> dict[str, Any]:
        """The grid as plain values (a resumed sweep must have the same)."""
        return {
            "controllers": list(self.controllers),
            "policies": [SHIPPED if p is None else p for p in self.policies],
            "seeds": list(self.seeds),
            "scenes": list(self.scenes),
            "cases": list(self.cases),
            "repeats": self.repeats,
            "max_steps": self.max_steps,
        }


class _File:
    """The file's name and text, to say where a field is."""

    def __init__(self, path: Path, text: str) -> None:
        self.path = path
        self.lines = text.splitlines()

    def line_of(self, key: str) -> int:
        pattern = re.compile(rf"^\s*{re.escape(key)}\s*=")
        for number, line in enumerate(self.lines, 1):
            if pattern.match(line):
                return number
        return 1

    def error(self, key: str, problem: str) -> SweepFileError:
        return SweepFileError(f"{self.path}, line {self.line_of(key)}: {key}: {problem}")


def _strings(file: _File, data: dict[str, Any], key: str) -> list[str] | None:
    if key not in data:
        return None
    value = data[key]
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, str) and v.strip() for v in value):
        raise file.error(key, f'{value!r} is not a list of names, e.g. {key} = ["…", "…"]')
    if not value:
        raise file.error(key, "is empty; give at least one, or leave the key out")
    if len(set(value)) != len(value):
        raise file.error(key, f"{value!r} names one twice")
    return [v.strip() for v in value]


def _whole(file: _File, data: dict[str, Any], key: str, low: int) -> int | None:
    if key not in data:
        return None
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise file.error(key, f"{value!r}: must be a whole number, at least {low}")
    return value


def _seeds(file: _File, data: dict[str, Any]) -> tuple[int, ...] | None:
    if "seeds" not in data:
        return None
    value = data["seeds"]
    if isinstance(value, str):
        try:
            return tuple(parse_seeds(value))
        except ValueError as exc:
            raise file.error("seeds", str(exc).replace("--seeds ", "")) from None
    if isinstance(value, int) and not isinstance(value, bool):
        value = [value]
    if (
        not isinstance(value, list)
        or not value
        or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in value)
    ):
        raise file.error("seeds", f'{value!r}: give whole numbers ≥ 0, e.g. [0, 1, 2] or "0-4"')
    if len(set(value)) != len(value):
        raise file.error("seeds", f"{value!r} gives a seed twice")
    if len(value) > MAX_SEEDS:
        raise file.error("seeds", f"more than {MAX_SEEDS} seeds")
    return tuple(value)


def _cases(file: _File, data: dict[str, Any]) -> tuple[str, ...] | None:
    names = _strings(file, data, "cases")
    if names is None:
        return None
    if names == ["all"]:
        return tuple(WEIGHTING_CASES)
    for name in names:
        if name not in WEIGHTING_CASES:
            raise file.error(
                "cases",
                f'{name!r} is not a weighting case; give "all" or some of '
                + ", ".join(WEIGHTING_CASES),
            )
    return tuple(names)


def read_sweep(path: Path) -> SweepSpec:
    """The sweep file at ``path``, checked; ``SweepFileError`` says what is wrong and where
    (a TOML syntax error with its line and column)."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SweepFileError(f"{path}: cannot read the sweep file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise SweepFileError(f"{path}: not a text file (UTF-8); a sweep file is TOML") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepFileError(f"{path}: not valid TOML: {exc}") from None
    file = _File(path, text)
    for key in data:
        if key not in KEYS:
            raise file.error(key, f"is not a sweep key; the keys are {', '.join(KEYS)}")
    base = path.parent
    controllers = _strings(file, data, "controllers")
    for name in controllers or ():
        if name not in CONTROLLERS:
            raise file.error("controllers", f"{name!r}: expected some of {', '.join(CONTROLLERS)}")
    policies = _strings(file, data, "policies")
    resolved_policies: list[str | None] = []
    for policy in policies or ():
        if policy == SHIPPED:
            resolved_policies.append(None)
            continue
        where = base / policy
        if not where.is_file():
            raise file.error("policies", f"{policy!r}: no such file ({where})")
        resolved_policies.append(str(where))
    scenes = _strings(file, data, "scenes")
    resolved_scenes: list[str] = []
    for scene in scenes or ():
        where = base / scene
        if scene in _SHIPPED_SCENES and not where.exists():
            resolved_scenes.append(scene)
        elif where.exists():
            resolved_scenes.append(str(where))
        else:
            raise file.error(
                "scenes",
                f"{scene!r}: no such file or folder ({where}); give scene files, "
                "folders of them, or A, B, C",
            )
    spec = SweepSpec(source=str(path))
    return SweepSpec(
        source=str(path),
        controllers=tuple(controllers) if controllers else spec.controllers,
        policies=tuple(resolved_policies) if policies else spec.policies,
        seeds=_seeds(file, data) or spec.seeds,
        scenes=tuple(resolved_scenes) if scenes else spec.scenes,
        cases=_cases(file, data) or spec.cases,
        repeats=_whole(file, data, "repeats", 1) or spec.repeats,
        max_steps=_whole(file, data, "max_steps", 1),
    )
