"""The package's benchmark scenes are the team's (``../shared/scenes``), where that folder
exists: every test and benchmark reads the package's copies, and a user's clone has no
``../shared``, so this is the one place the two are compared."""

from __future__ import annotations

import pytest

from tests.conftest import SHARED_SCENES, SHIPPED_SCENES


@pytest.mark.parametrize("name", ["A", "B", "C"])
def test_the_shipped_scene_is_the_teams(name: str) -> None:
    shared = SHARED_SCENES / f"{name}.txt"
    if not shared.is_file():
        pytest.skip(f"no {shared} beside this clone (a user's clone has none)")
    shipped = SHIPPED_SCENES / f"{name}.txt"
    assert shipped.read_text(encoding="utf-8") == shared.read_text(encoding="utf-8")
