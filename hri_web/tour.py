"""The operator's first five minutes, walked in a real browser: ``python -m hri_web.tour
--out docs/img``.

It starts a real ``hri-console serve`` on scene A (its own ports, tokens and recording, all
thrown away afterwards), opens the 3-D console in Debian's headless Chromium (Playwright)
and walks what a new operator does first: the robot waiting for Start, Start, watching the
robot explore, answering its questions until each kind came (tag a victim, pick a
direction; a stuck robot is taken over as the paper's HC branch means: Take control (you
drive), a turn, Hand back to robot; stuck again, it is let retry), taking over and handing
back by the mode when the robot asked for no take-over (Take control, mode teleop, a turn;
mode semi_auto), the e-stop and its reset, End and the summary. At each step it waits for
what the step must show (never for a fixed time) and saves a screenshot, at every
``--size`` (1600 × 1000 and 1280 × 760 by default), as ``tour-<step>-<width>x<height>.png``.
The operator guide's pictures are these (``docs/operator-guide.md``);
``tests/hri_web/test_tour.py`` walks the same steps.

Playwright is a test dependency (``make .venv/.installed-test``): it is imported only here.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from hri_web.tour_serve import ROOT, Serving, serving, wait_until

if TYPE_CHECKING:
    from playwright.sync_api import Locator, Page

__all__ = ["CHROMIUM", "CHROMIUM_ARGS", "SIZES", "Serving", "Walk", "main", "serving"]

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking")
SIZES = ((1600, 1000), (1280, 760))
QUESTIONS = {
    "victim": "Possible victim: tag or reject?",
    "direction": "Which way should the robot search?",
    "takeover": "The robot is stuck: take control?",
}


@dataclass
class Walk:
    """The walk's steps on one browser ``page`` of the console ``served``; ``shoot(name)``
    saves a screenshot. Each step waits for what it must show, up to ``timeout_s``."""

    page: Page
    served: Serving
    shoot: Callable[..., None]
    """``shoot(name)`` saves the console's page; ``shoot(name, page=other)`` another."""
    timeout_s: float = 120.0
    done: list[str] = field(default_factory=list)
    """The steps walked, in order."""
    question_kinds: int = 2
    """The walk answers questions until they were of this many kinds (3: a victim, a
    direction and a take-over each)."""
    took_over: bool = False
    """Whether the walk accepted the robot's take-over prompt (then it hands back with
    Hand back to robot, not with the mode)."""

    STEPS = (
        "open",
        "start",
        "watch",
        "answer_prompts",
        "take_over",
        "hand_back",
        "estop",
        "reset",
        "teleop_page",
        "end",
    )

    # -- helpers ------------------------------------------------------------------------------
    def shoot_page(self, page: Page, name: str) -> None:
        self.shoot(name, page=page)

    @property
    def _ms(self) -> float:
        return self.timeout_s * 1000

    def button(self, name: str) -> Locator:
        return self.page.get_by_role("button", name=name, exact=True)

    def banner(self) -> Locator:
        return self.page.locator("[data-driving]").first

    def expect_banner(self, text: str) -> None:
        from playwright.sync_api import expect

        expect(self.banner()).to_contain_text(text, timeout=self._ms)

    def row(self, label: str) -> Locator:
        """The row of the GUI input labelled ``label``."""
        return self.page.get_by_text(label, exact=True).locator(
            "xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]"
        )

    def choose_mode(self, mode: str) -> None:
        self.row("Mode").locator("input[role=combobox]").click(timeout=self._ms)
        self.page.get_by_role("option", name=mode, exact=True).click(timeout=self._ms)
        wait_until(f"mode {mode}", lambda: self.served.status()["mode"] == mode, self.timeout_s)

    def key(self, key: str) -> None:
        """A key into the 3-D view (the canvas has the focus after a click on it)."""
        canvas = max(
            self.page.locator("canvas").all(),
            key=lambda c: (lambda b: 0 if b is None else b["width"] * b["height"])(
                c.bounding_box()
            ),
        )
        box = canvas.bounding_box()
        assert box is not None
        # The view's top edge: nothing of the map is there, so a click sends nothing.
        self.page.mouse.click(box["x"] + box["width"] / 2, box["y"] + 8)
        self.page.keyboard.press(key)

    # -- the steps ------------------------------------------------------------------------------
    def run(self, steps: Sequence[str] = STEPS) -> list[str]:
        """Walk ``steps`` in order (all of them by default)."""
        for step in steps:
            getattr(self, step)()
            self.done.append(step)
        return self.done

    def open(self) -> None:
        """Open the console's link: the robot waits for Start."""
        from playwright.sync_api import expect

        self.page.goto(self.served.console("operator"))
        expect(self.button("E-STOP")).to_be_visible(timeout=self._ms)
        self.expect_banner("WAITING FOR START")
        expect(self.page.get_by_text("Hottest in view:")).to_contain_text("°C", timeout=self._ms)
        # viser's note that WebGL runs in software (no GPU here): read, and closed.
        note = self.page.get_by_role("alert").filter(has_text="Software WebGL rendering")
        if note.count():
            note.get_by_role("button").first.click(timeout=self._ms)
            expect(note).to_have_count(0, timeout=self._ms)
        self.shoot("waiting")

    def start(self) -> None:
        """Press Start trial: the robot drives itself (semi_auto)."""
        self.button("Start trial").click(timeout=self._ms)
        self.expect_banner("ROBOT DRIVING")

    def watch(self) -> None:
        """Follow the robot and watch it explore a few cells (or stop at its first question)."""
        from playwright.sync_api import expect

        follow = self.row("Follow robot").locator("input[type=checkbox]")
        follow.check(timeout=self._ms)
        expect(follow).to_be_checked(timeout=self._ms)
        self.page.mouse.move(2, 2)  # off the checkbox: its hint goes
        wait_until(
            "the robot's first moves",
            lambda: (
                self.served.status()["counts"]["moves"] >= 6
                or self.served.status()["pending_prompt"] is not None
            ),
            self.timeout_s,
        )
        self.shoot("watching")

    def answer_prompts(self, kinds: int | None = None, most: int = 20) -> None:
        """Answer the robot's questions as they come until they were of ``kinds`` kinds
        (``question_kinds`` by default; at most ``most`` questions): tag a victim, pick a
        direction, take over a stuck robot (a turn, then hand back). Each kind's first is
        shot (``prompt-<kind>``)."""
        kinds = self.question_kinds if kinds is None else kinds
        answered: set[int] = set()
        seen: list[str] = []
        while len(set(seen)) < kinds:
            if len(answered) >= most:
                raise AssertionError(f"{most} questions, only of the kinds {sorted(set(seen))}")
            prompt = wait_until(
                f"question {len(answered) + 1} from the robot",
                lambda: (lambda p: p if p is not None and p not in answered else None)(
                    self.served.status()["pending_prompt"]
                ),
                self.timeout_s,
            )
            kind = self._question_shown()
            if kind not in seen:
                self.shoot(f"prompt-{kind}")
            seen.append(kind)
            if kind == "victim":
                self.button("Tag victim").click(timeout=self._ms)
            elif kind == "direction":
                heading = next(
                    h for h in "NESW" if self.button(h).count() and self.button(h).is_enabled()
                )
                self.button(heading).click(timeout=self._ms)
            elif self.took_over:  # stuck again: once is the walk's take-over
                self.button("Let the robot retry").click(timeout=self._ms)
            else:  # stuck: take over, drive a turn, hand back
                self.button("Take control (you drive)").click(timeout=self._ms)
                self.took_over = True
                self._drive_a_turn()
                self._hand_back_after_takeover()
            answered.add(prompt)
            self._wait_closed(prompt)
        if self.took_over and self.served.status()["holder"] is not None:
            self._release()  # answering took control; the robot drives

    def _wait_closed(self, prompt: int) -> None:
        """Until question ``prompt`` closed (the next may be of the same kind and words)."""
        wait_until(
            f"question {prompt} to close",
            lambda: self.served.status()["pending_prompt"] != prompt,
            self.timeout_s,
        )

    def _question_shown(self) -> str:
        """Which question the console shows now."""

        def shown() -> str | None:
            for kind, text in QUESTIONS.items():
                if self.page.get_by_text(text).count():
                    return kind
            return None

        found: str = wait_until("the question in the console", shown, self.timeout_s)
        return found

    def take_over(self) -> None:
        """Drive yourself, a turn: done already if the robot asked for a take-over while
        the walk answered (it took over then); else Take control and the mode teleop."""
        if self.took_over:
            return
        if self.served.status()["holder"] is None:  # answering took it when it was free
            self.button("Take control").click(timeout=self._ms)
            wait_until("control", lambda: self.served.status()["holder"], self.timeout_s)
        self.choose_mode("teleop")
        self._drive_a_turn()

    def _drive_a_turn(self) -> None:
        """YOU ARE DRIVING: a turn with the keys (a turn never runs into anything)."""
        self.expect_banner("YOU ARE DRIVING")
        moves = self.served.status()["counts"]["operator_moves"]
        self.key("a")
        wait_until(
            "your turn of the robot",
            lambda: self.served.status()["counts"]["operator_moves"] > moves,
            self.timeout_s,
        )
        self.shoot("you-drive")

    def hand_back(self) -> None:
        """Give the driving back to the robot (done already after a take-over the robot
        asked for): the mode semi_auto, then Release control."""
        if self.took_over:
            return
        self.choose_mode("semi_auto")
        self._release()

    def _hand_back_after_takeover(self) -> None:
        """Hand back to robot, then Release control."""
        self.button("Hand back to robot").click(timeout=self._ms)
        self._release()

    def _release(self) -> None:
        self.button("Release control").click(timeout=self._ms)
        self.expect_banner("ROBOT DRIVING")
        wait_until("control free", lambda: self.served.status()["holder"] is None, self.timeout_s)

    def estop(self) -> None:
        """E-STOP: the red banner, every drive control off."""
        self.button("E-STOP").click(timeout=self._ms)
        self.expect_banner("E-STOPPED by Operator")
        self.shoot("estopped")

    def reset(self) -> None:
        """Reset e-stop: the robot drives itself again."""
        self.button("Reset e-stop").click(timeout=self._ms)
        self.expect_banner("ROBOT DRIVING")

    def teleop_page(self) -> None:
        """The teleop page, in a second tab of the same browser (its cookie lets it in): one
        client with its own Take control, the 3-D view beside it."""
        from playwright.sync_api import expect

        tab = self.page.context.new_page()
        try:
            tab.goto(self.served.page("/teleop"))
            expect(tab.locator("#driving")).to_contain_text("ROBOT DRIVING", timeout=self._ms)
            frame = tab.frame_locator("#console")
            expect(frame.get_by_text("View only")).to_be_visible(timeout=self._ms)
            expect(frame.get_by_text("Hottest in view:")).to_contain_text("°C", timeout=self._ms)
            note = frame.get_by_role("alert").filter(has_text="Software WebGL rendering")
            if note.count():
                note.get_by_role("button").first.click(timeout=self._ms)
            self.shoot_page(tab, "teleop")
        finally:
            tab.close()

    def end(self) -> None:
        """End trial: the robot stops and the summary is shown."""
        from playwright.sync_api import expect

        self.button("End trial").click(timeout=self._ms)
        self.expect_banner("TRIAL ENDED")
        # The summary, with the operator's moves of this walk.
        expect(self.page.get_by_text(re.compile(r"the operator's: [1-9]"))).to_be_visible(
            timeout=self._ms
        )
        wait_until("the trial ended", lambda: self.served.status()["trial_state"] == "ended", 30)
        self.shoot("summary")


def walk_at(
    served: Serving,
    size: tuple[int, int],
    out: Path,
    *,
    timeout_s: float = 180.0,
    question_kinds: int = 3,
) -> list[Path]:
    """The whole walk in a fresh browser at ``size``; the screenshots it saved in ``out``."""
    from playwright.sync_api import sync_playwright

    width, height = size
    saved: list[Path] = []
    with sync_playwright() as driver:
        browser = driver.chromium.launch(executable_path=CHROMIUM, args=list(CHROMIUM_ARGS))
        try:
            # A context of its own: the teleop page opens as a second tab of it.
            context = browser.new_context(viewport={"width": width, "height": height})
            page = context.new_page()

            def shoot(name: str, page: Page = page) -> None:
                path = out / f"tour-{name}-{width}x{height}.png"
                # A software-rendered WebGL page on a busy machine takes its time.
                page.screenshot(path=str(path), timeout=timeout_s * 1000)
                saved.append(path)

            Walk(page, served, shoot, timeout_s=timeout_s, question_kinds=question_kinds).run()
        finally:
            browser.close()
    return saved


def main(argv: Sequence[str] | None = None) -> int:
    """The command line (see the module's docstring)."""
    parser = argparse.ArgumentParser(prog="python -m hri_web.tour", description=__doc__)
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "img")
    parser.add_argument("--robot", default="sim://A?speed=4", help="as serve --robot takes")
    parser.add_argument(
        "--size",
        action="append",
        metavar="WxH",
        help="a browser viewport (repeatable; default 1600x1000 and 1280x760)",
    )
    args = parser.parse_args(argv)
    sizes: tuple[tuple[int, int], ...] = SIZES
    if args.size:
        try:
            sizes = tuple((int(w), int(h)) for w, h in (s.lower().split("x", 1) for s in args.size))
        except ValueError:
            parser.error(f"--size takes WIDTHxHEIGHT, e.g. 1600x1000 (got {args.size})")
    if not Path(CHROMIUM).exists():
        parser.error(f"the walk needs Debian's chromium at {CHROMIUM}: apt-get install chromium")
    args.out.mkdir(parents=True, exist_ok=True)
    for size in sizes:
        # A fresh console per size: every walk starts from a robot waiting for Start.
        with serving(args.robot) as served:
            for path in walk_at(served, size, args.out):
                print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
