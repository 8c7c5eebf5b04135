"""Shared test helpers: where the team's benchmark scenes live."""

from __future__ import annotations

from pathlib import Path

import pytest

SHARED_SCENES = Path(__file__).resolve().parents[2] / "shared" / "scenes"
"""The team's benchmark scenes (``../shared/scenes``); the package ships copies."""


@pytest.fixture(scope="session")
def shared_scenes() -> Path:
    """The directory of the shared benchmark scenes A, B, C."""
    if not SHARED_SCENES.is_dir():
        pytest.fail(f"the shared scenes are missing: expected them in {SHARED_SCENES}")
    return SHARED_SCENES
