"""Reading a study file: TOML → checked ``StudySpec`` → a ``Study`` ready to run.

``load_study(path)`` reads the file, parses it with ``tomllib``, validates it with the
pydantic models of ``server.study.spec`` and then checks what the models cannot: condition
names and modes, prompt policies, scenes that load and have the start asked for, a practice
condition the study has, questionnaires given at the right time, a design in which the scene
does not stand in for the condition, and (relocation on) victim layouts for every planned
participant. Every fault becomes a ``Problem`` with its field path and file line
(``server.study.toml_lines``); all of them are raised together as one ``StudyFileError``.
Warnings (a participant count that is not a multiple of the sequences, weights that do
nothing in teleop, a scene met twice with relocation off) do not stop a study.
"""

from __future__ import annotations

import hashlib
import tomllib
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import pydantic
from pydantic_core import ErrorDetails

from server.study.checks import check_study
from server.study.errors import Problem, StudyFileError
from server.study.spec import StudySpec, keys_at
from server.study.study import Study
from server.study.toml_lines import key_lines, line_of

__all__ = ["decode_study", "load_study", "parse_study"]


def decode_study(data: bytes, source: str) -> str:
    """A study file's bytes as text; ``StudyFileError`` naming the line that is not UTF-8."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        line = data[: error.start].count(b"\n") + 1
        raise StudyFileError(
            source, [Problem("", "is not UTF-8 text; save it as UTF-8", line=line)]
        ) from None


def load_study(path: str | Path) -> Study:
    """The study in the file at ``path``; ``StudyFileError`` lists every fault with its line.

    Scene files named in the study are found relative to the study file's directory.
    """
    path = Path(path)
    source = str(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise StudyFileError(
            source, [Problem("", "no such file; give the path of a study file (.toml)")]
        ) from None
    except IsADirectoryError:
        raise StudyFileError(source, [Problem("", "is a directory, not a study file")]) from None
    except OSError as error:
        raise StudyFileError(source, [Problem("", f"cannot read: {error.strerror}")]) from None
    return parse_study(
        decode_study(data, source),
        source=source,
        base_dir=path.parent,
        sha256=hashlib.sha256(data).hexdigest(),
    )


def parse_study(text: str, *, source: str, base_dir: Path, sha256: str | None = None) -> Study:
    """The study in ``text`` (a study file's content; ``source`` names it in errors,
    ``base_dir`` is where relative scene paths start, ``sha256`` the file's hash, by default
    that of ``text`` in UTF-8)."""
    if sha256 is None:
        sha256 = hashlib.sha256(text.encode("utf-8")).hexdigest()
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise StudyFileError(source, [_syntax_problem(error)]) from None
    lines = key_lines(text)
    try:
        spec = StudySpec.model_validate(document)
    except pydantic.ValidationError as error:
        problems = [_field_problem(e, lines) for e in error.errors()]
        raise StudyFileError(source, _in_file_order(problems)) from None
    study, problems, warnings = check_study(spec, source=source, base_dir=base_dir, sha256=sha256)
    located = [replace(p, line=p.line or line_of(lines, _path(p.field))) for p in problems]
    if located or study is None:
        raise StudyFileError(source, _in_file_order(located))
    return replace(study, warnings=tuple(warnings))


def _path(field: str) -> tuple[str | int, ...]:
    return tuple(int(part) if part.isdigit() else part for part in field.split(".") if part)


def _in_file_order(problems: Sequence[Problem]) -> list[Problem]:
    return sorted(problems, key=lambda p: (p.line or 0, p.field))


def _syntax_problem(error: tomllib.TOMLDecodeError) -> Problem:
    # tomllib's messages end in "(at line L, column C)" or "(at end of document)".
    message = str(error)
    line = column = None
    head, sep, tail = message.rpartition(" (at line ")
    if sep:
        numbers = tail.rstrip(")").split(", column ")
        if len(numbers) == 2 and all(n.isdigit() for n in numbers):
            line, column = int(numbers[0]), int(numbers[1])
            message = head
    return Problem("", f"TOML syntax: {message}", line=line, column=column)


def _field_problem(error: ErrorDetails, lines: dict[tuple[str | int, ...], int]) -> Problem:
    loc = tuple(error["loc"])
    field = ".".join(str(part) for part in loc)
    return Problem(field, _explain(error, loc), line=line_of(lines, loc))


_TYPES = {
    "int_type": "a whole number",
    "float_type": "a number",
    "bool_type": "true or false",
    "string_type": "a string in quotes",
    "model_type": "a table",
    "dict_type": "a table",
    "tuple_type": "an array [ … ]",
    "literal_error": "",
}


def _explain(error: ErrorDetails, loc: tuple[str | int, ...]) -> str:
    """pydantic's message in the study file's words, with the value that was given."""
    kind = error["type"]
    given = error.get("input")
    if kind == "missing":
        return "missing: this key is required here"
    if kind == "extra_forbidden":
        allowed = keys_at(loc[:-1])
        listed = f"; the keys here are {', '.join(allowed)}" if allowed else ""
        return f"unknown key{listed}"
    if kind == "literal_error" and loc == ("format",):
        return f"format {given!r} is not one this console reads: write format = 1"
    if kind == "too_short":
        least = (error.get("ctx") or {}).get("min_length")
        wanted: dict[tuple[str | int, ...], str] = {
            ("conditions",): "conditions: add a [conditions.NAME] table",
            ("scenes",): "scene: A, B, C or a scene file's path",
        }
        what = wanted.get(loc, "entries")
        return f"give at least {least} {what}"
    if kind == "literal_error":
        expected = (error.get("ctx") or {}).get("expected", "")
        return f"{given!r} is not one of {expected}"
    if kind in _TYPES:
        numeric = kind in ("int_type", "float_type", "bool_type")
        hint = (
            " (write numbers and true/false without quotes)"
            if numeric and isinstance(given, str)
            else ""
        )
        return f"{_show(given)} is not {_TYPES[kind]}{hint}"
    if kind == "string_pattern_mismatch" and loc == ("name",):
        return (
            f"{given!r} is not a usable study name: letters, digits, '.', '_' and '-' only "
            "(no spaces), at most 80, starting with a letter or digit"
        )
    message = error["msg"].replace("Input should be", "must be").replace("Value should", "must")
    return f"{message}, not {_show(given)}"


def _show(value: object) -> str:
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value)
