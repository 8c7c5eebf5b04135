"""The simulator's one error hierarchy: every error says what, where, and what to do."""

from __future__ import annotations

from pathlib import Path

__all__ = ["SceneFormatError", "SceneGenerationError", "SimError", "WorldError"]


class SimError(Exception):
    """Base of every error the simulator raises."""


class SceneFormatError(SimError, ValueError):
    """A scene file breaks the format of SCENES.md.

    Carries the file, the 1-based line and column of the offending text, and a message
    that names the bad character or key and says how to fix it.
    """

    def __init__(
        self,
        message: str,
        *,
        path: str | Path | None = None,
        line: int | None = None,
        column: int | None = None,
    ) -> None:
        self.path = str(path) if path is not None else "<scene>"
        self.line = line
        self.column = column
        self.message = message
        where = self.path
        if line is not None:
            where += f":{line}"
            if column is not None:
                where += f":{column}"
        super().__init__(f"{where}: {message}")


class WorldError(SimError):
    """A request the simulated world cannot carry out (an unknown move, a bad start)."""


class SceneGenerationError(SimError, RuntimeError):
    """No random draw met every guarantee of the generator within its allowed attempts."""
