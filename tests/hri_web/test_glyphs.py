"""Nothing in the console renders as a box in Debian's Chromium, which has no emoji font: every
non-ASCII character the console shows (status, banners, IR panel, legend, map labels) and
every one written in ``hri_web``'s sources draws as a glyph of its own, not as the
"missing glyph" box."""

from __future__ import annotations

import pytest
from playwright.sync_api import Page, expect

from tests.hri_web.conftest import OPERATOR, ROOT, Served, shot
from tests.hri_web.test_console import button, open_console

pytestmark = pytest.mark.timeout(300)  # software WebGL on a shared 2-core machine
SLOW_MS = 120_000

# Draws each character with the page's own font and tells which come out exactly like a
# character no font has (U+0378 is unassigned): those are boxes (or nothing at all).
MISSING_GLYPHS_JS = """(chars) => {
  const canvas = document.createElement('canvas');
  canvas.width = 48; canvas.height = 48;
  const ctx = canvas.getContext('2d', {willReadFrequently: true});
  const family = getComputedStyle(document.body).fontFamily;
  const draw = (ch) => {
    ctx.clearRect(0, 0, 48, 48);
    ctx.font = `32px ${family}`;
    ctx.fillStyle = '#000';
    ctx.fillText(ch, 6, 36);
    return Array.from(ctx.getImageData(0, 0, 48, 48).data).join(',');
  };
  const box = draw('\\u0378'), blank = draw(' ');
  return {
    boxIsDrawn: box !== blank,
    missing: chars.filter((ch) => { const d = draw(ch); return d === box || d === blank; }),
  };
}"""


def non_ascii(text: str) -> list[str]:
    return sorted({ch for ch in text if ord(ch) > 127 and not ch.isspace()})


def source_characters() -> list[str]:
    """Every non-ASCII character in the console's sources (Python, page JS, HTML, CSS)."""
    found: set[str] = set()
    for pattern in ("*.py", "*.js", "*.html", "*.css"):
        for path in (ROOT / "hri_web").rglob(pattern):
            found |= set(non_ascii(path.read_text(encoding="utf-8")))
    return sorted(found)


def missing_glyphs(page: Page, chars: list[str]) -> list[str]:
    result = page.evaluate(MISSING_GLYPHS_JS, chars)
    # The check itself can fail: the browser draws a box for a character with no glyph, and
    # another unassigned character is found to be one.
    assert result["boxIsDrawn"], "the browser drew nothing for a missing glyph"
    assert "\u0379" in page.evaluate(MISSING_GLYPHS_JS, ["\u0379", "A"])["missing"]
    return list(result["missing"])


def test_no_character_the_console_shows_or_its_sources_hold_renders_as_a_box(
    served: Served, page: Page
) -> None:
    open_console(page, served.console(OPERATOR))
    estop = button(page, "E-STOP")
    expect(page.locator("#map-legend")).to_be_visible(timeout=30_000)
    expect(page.locator("#ir-proximity")).to_be_visible(timeout=30_000)
    # The red banner too: latched, by this tab.
    estop.click(timeout=SLOW_MS)
    expect(page.locator("[data-driving]").first).to_contain_text("E-STOPPED", timeout=SLOW_MS)
    shown = page.evaluate("document.body.innerText")
    assert "°C" in shown and "mm" in shown, "the thermal scale and the IR panel are shown"
    shot(page, "glyphs-console")
    assert missing_glyphs(page, non_ascii(shown)) == []
    assert missing_glyphs(page, source_characters()) == []
    button(page, "Reset e-stop").click(timeout=SLOW_MS)


def test_the_teleop_page_shows_no_box_either(served: Served, page: Page) -> None:
    page.goto(served.page(f"/teleop?token={OPERATOR}"))
    expect(page.locator("body")).to_contain_text("E-STOP", timeout=30_000)
    shown = page.evaluate("document.body.innerText")
    assert missing_glyphs(page, non_ascii(shown)) == []
