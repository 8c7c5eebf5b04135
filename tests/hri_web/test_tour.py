"""The "first five minutes" walk (``python -m hri_web.tour``) cannot rot: its steps run here
on a real ``serve`` of scene A in Debian's Chromium (a small window, two screenshots), and
each step's outcome is checked against the console's own ``/api/status``."""

from __future__ import annotations

from pathlib import Path

import pytest
from playwright.sync_api import Browser, Page

from hri_web.tour import Walk, main, serving

pytestmark = pytest.mark.timeout(420)  # the whole walk, software WebGL on 2 shared cores


def test_the_walk_starts_answers_two_prompts_takes_over_hands_back_estops_and_ends(
    browser: Browser, tmp_path: Path
) -> None:
    with serving("sim://A?speed=max") as served:
        assert served.status()["trial_state"] == "waiting_for_start"
        page = browser.new_context(viewport={"width": 1280, "height": 760}).new_page()
        shots: list[str] = []

        def shoot(name: str, page: Page = page) -> None:
            if name in ("waiting", "teleop"):  # two of them: screenshots take long here
                page.screenshot(path=str(tmp_path / f"{name}.png"), timeout=120_000)
            shots.append(name)

        walk = Walk(page, served, shoot, timeout_s=120)
        assert walk.run() == list(Walk.STEPS)
        status = served.status()
        page.context.close()
    assert status["trial_state"] == "ended" and not status["estop"]
    assert status["counts"]["answers"] >= 2 and status["counts"]["operator_moves"] >= 1
    assert status["mode"] == "semi_auto" and status["holder"] is None
    assert shots[:2] == ["waiting", "watching"] and shots[-1] == "summary"
    prompts = [s for s in shots if s.startswith("prompt-")]
    assert len(prompts) == 2 and len(set(prompts)) == 2, prompts
    assert "estopped" in shots and "you-drive" in shots and "teleop" in shots
    assert (tmp_path / "waiting.png").stat().st_size > 10_000
    assert (tmp_path / "teleop.png").stat().st_size > 10_000


def test_the_command_line_refuses_a_bad_size_in_words(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stopped:
        main(["--size", "big", "--out", "/nonexistent-tour-out"])
    assert stopped.value.code == 2
    assert "--size takes WIDTHxHEIGHT, e.g. 1600x1000" in capsys.readouterr().err
