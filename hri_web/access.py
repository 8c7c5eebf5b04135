"""Who may see the viser console: tokens, from the cookie, the page URL or a token panel.

viser has no authentication of its own. The console adds it: every element it shows is
client-scoped, and a browser shows nothing but the token prompt until it has presented one
of the console's tokens. The gate in front of viser (``hri_web.gate``) takes it from the
``hri_token`` cookie (set by the landing page, or by the console's own page opened with
``?token=``, which ``console_url`` makes), or from ``?token=`` on the WebSocket address
(``?websocket=ws://HOST:PORT/?token=…``, for programs), and hands it to viser on its own
connection, where the session reads it back. Or the operator types it into the token panel,
where a wrong one counts against the browser's address like any other.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from urllib.parse import parse_qs, urlsplit

import viser

from hri_web.upstream import CLIENT_ADDRESS_HEADER
from server.api.gate import FrontDoor
from server.api.protocol import CLIENT_NAME_PATTERN
from server.errors import AuthError, TooManyAttemptsError
from server.settings import Tokens

__all__ = [
    "TokenGate",
    "address_of_connection",
    "console_url",
    "console_urls",
    "path_of_connection",
    "token_of_connection",
]


def console_url(host: str, port: int, token: str | None = None, *, tls: bool = False) -> str:
    """The viser console's address (``https`` with TLS); with ``token``, one that logs the
    browser in (the console's page moves the token into the cookie and out of the URL)."""
    shown = "127.0.0.1" if host in ("0.0.0.0", "::", "") else host
    base = f"{'https' if tls else 'http'}://{shown}:{port}/"
    return base if token is None else f"{base}?token={token}"


def console_urls(
    host: str, http_port: int, viser_port: int | None, tokens: Tokens, *, tls: bool = False
) -> dict[str, str]:
    """The pages ``hri-console serve`` prints: landing, teleop and the 3-D console per role
    (the pages by ``https`` when the HTTP port speaks TLS)."""
    shown = "127.0.0.1" if host in ("0.0.0.0", "::", "") else host
    base = f"{'https' if tls else 'http'}://{shown}:{http_port}"
    urls = {
        "landing": f"{base}/?token={tokens.operator}",
        "teleop": f"{base}/teleop?token={tokens.operator}",
    }
    if viser_port:
        urls["console"] = console_url(host, viser_port, tokens.operator, tls=tls)
        urls["console-exp"] = console_url(host, viser_port, tokens.experimenter, tls=tls)
        urls["console-obs"] = console_url(host, viser_port, tokens.observer, tls=tls)
    return urls


def _handshake(server: viser.ViserServer, client: viser.ClientHandle) -> object | None:
    """The request ``client`` connected with: viser does not expose it; its connection table
    is read here (pinned by the console's browser tests, which log in through the gate)."""
    try:
        connection = server._websock_server._live_connections[client.client_id]
        return connection.request
    except (AttributeError, KeyError):
        return None


def token_of_connection(server: viser.ViserServer, client: viser.ClientHandle) -> str | None:
    """The token ``client`` presented (the gate puts it on viser's ``?token=``), if any."""
    request = _handshake(server, client)
    path = getattr(request, "path", None)
    if not isinstance(path, str):
        return None
    values = parse_qs(urlsplit(path).query).get("token")
    return values[0] if values else None


def path_of_connection(server: viser.ViserServer, client: viser.ClientHandle) -> str | None:
    """The path ``client``'s WebSocket opened (viser's page opens it on its own path: ``/``,
    or ``/view`` for the view-only console), if known."""
    path = getattr(_handshake(server, client), "path", None)
    return path if isinstance(path, str) else None


def address_of_connection(server: viser.ViserServer, client: viser.ClientHandle) -> str:
    """The browser's address, as the gate named it (``unknown`` if it did not)."""
    headers = getattr(_handshake(server, client), "headers", None)
    address = headers.get(CLIENT_ADDRESS_HEADER) if headers is not None else None
    return str(address) if address else "unknown"


class TokenGate:
    """The token prompt a browser sees until it is let in; ``admit(role)`` lets it in. A
    typed token is checked by ``door`` as the browser's (``address``): a wrong one counts,
    and a held-back address is told how long to wait."""

    def __init__(
        self,
        client: viser.ClientHandle,
        door: FrontDoor,
        address: str,
        admit: Callable[..., None],
        *,
        wrong: bool = False,
        ask_name: bool = False,
    ) -> None:
        self.client = client
        self.door = door
        self.address = address
        self._admit = admit
        gui = client.gui
        self.folder = gui.add_folder("Token needed")
        with self.folder:
            gui.add_markdown(
                "This console shows a rescue robot's sensors and controls to its operators "
                "only. Enter the **operator**, **experimenter** or **observer** token printed "
                "by `hri-console serve`, or open the console with the link it printed."
                + ("\n\n**The token in the link is not one of this console's.**" if wrong else "")
            )
            self.field = gui.add_text("Token", "")
            # The name the others see (else "Operator", "Observer 2"): admit(role, name).
            self.name = (
                gui.add_text("Your name (optional)", "", hint="shown to the others")
                if ask_name
                else None
            )
            self.enter = gui.add_button("Enter", color="blue")
        self.enter.on_click(self._entered)

    def _entered(self, _event: object) -> None:
        self.check(self.field.value)

    def check(self, token: str) -> bool:
        """Let the browser in if ``token`` is one of the console's."""
        try:
            role = self.door.authenticate(
                address=self.address, token=token.strip(), where="the viser token panel"
            )
        except TooManyAttemptsError as error:
            self._tell("Too many wrong tokens", f"{error}.")
            return False
        except AuthError:
            self._tell("Wrong token", "That is not one of this console's tokens.")
            return False
        if self.name is None:
            self.folder.remove()
            self._admit(role)
            return True
        name = self.name.value.strip()
        if name and not re.fullmatch(CLIENT_NAME_PATTERN, name):
            self._tell(
                "Name not allowed",
                "Use 1 to 40 letters, digits, spaces, '.', '_' or '-', starting with a "
                "letter or digit; or leave it empty.",
            )
            return False
        self.folder.remove()
        self._admit(role, name or None)
        return True

    def _tell(self, title: str, body: str) -> None:
        self.client.add_notification(title, body, color="red", auto_close_seconds=5.0)
