"""The security tests reuse the browser tests' fixtures: headless Chromium, in-process and
``hri-console serve`` consoles."""

from tests.hri_web.conftest import (  # noqa: F401  (pytest finds fixtures by name)
    browser,
    in_process_factory,
    page,
    playwright,
    served,
)
