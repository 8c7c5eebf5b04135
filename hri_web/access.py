"""Who may see the viser console: tokens, from the page URL or a token panel.

viser has no authentication of its own. The console adds it: every element it shows is
client-scoped, and a browser shows nothing but the token prompt until it has presented one
of the console's tokens. A token can come in the page URL: viser's page connects its
WebSocket to the address in its ``?websocket=`` parameter, so ``console_url`` puts the
token on that address (``ws://HOST:PORT/?token=…``), where the console reads it back from
the WebSocket handshake. Or the operator types it into the token panel.
"""

from __future__ import annotations

from collections.abc import Callable
from urllib.parse import parse_qs, urlsplit

import viser

from server.control import Role
from server.settings import Tokens

__all__ = ["TokenGate", "console_url", "console_urls", "token_of_connection"]


def console_url(host: str, port: int, token: str | None = None) -> str:
    """The viser console's address; with ``token``, one that logs the browser in."""
    shown = "127.0.0.1" if host in ("0.0.0.0", "::", "") else host
    base = f"http://{shown}:{port}/"
    if token is None:
        return base
    return f"{base}?websocket=ws://{shown}:{port}/?token={token}"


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
        urls["console"] = console_url(host, viser_port, tokens.operator)
        urls["console-exp"] = console_url(host, viser_port, tokens.experimenter)
        urls["console-obs"] = console_url(host, viser_port, tokens.observer)
    return urls


def token_of_connection(server: viser.ViserServer, client: viser.ClientHandle) -> str | None:
    """The ``?token=`` on the WebSocket address ``client`` connected to, if any.

    viser does not expose the handshake; its connection table is read here (pinned by the
    console's browser tests, which log in through the URL).
    """
    try:
        connection = server._websock_server._live_connections[client.client_id]
        request = connection.request
    except (AttributeError, KeyError):
        return None
    if request is None:
        return None
    path = request.path
    values = parse_qs(urlsplit(path).query).get("token")
    return values[0] if values else None


class TokenGate:
    """The token prompt a browser sees until it is let in; ``admit(role)`` lets it in."""

    def __init__(
        self,
        client: viser.ClientHandle,
        tokens: Tokens,
        admit: Callable[[Role], None],
        *,
        wrong: bool = False,
    ) -> None:
        self.client = client
        self.tokens = tokens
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
            self.enter = gui.add_button("Enter", color="blue")
        self.enter.on_click(self._entered)

    def _entered(self, _event: object) -> None:
        self.check(self.field.value)

    def check(self, token: str) -> bool:
        """Let the browser in if ``token`` is one of the console's."""
        role = self.tokens.role_of(token.strip())
        if role is None:
            self.client.add_notification(
                "Wrong token",
                "That is not one of this console's tokens.",
                color="red",
                auto_close_seconds=5.0,
            )
            return False
        self.folder.remove()
        self._admit(Role(role))
        return True
