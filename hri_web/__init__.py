"""The operator's view: the viser 3-D console, the landing and teleop pages."""

from hri_web import pages as pages
from hri_web.access import console_url as console_url
from hri_web.access import console_urls as console_urls
from hri_web.console import ConsoleRates as ConsoleRates
from hri_web.console import ViserConsole as ViserConsole

__all__ = ["ConsoleRates", "ViserConsole", "console_url", "console_urls", "pages"]
