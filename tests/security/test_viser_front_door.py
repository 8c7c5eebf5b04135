"""Issue 11, points 8 and 9 on the viser port: it checks what the HTTP port checks.

Before: the gate in front of viser checked the ``Origin``, frame sizes and connection counts,
but not the ``Host`` (a DNS-rebinding page could reach it), counted no wrong token (the
token prompt and ``?token=`` answered every guess), carried the token in the console's URL
on every load, and spoke no TLS (``test_tls.py`` covers that).
"""

from __future__ import annotations

import asyncio
from typing import Any

import httpx
import pytest
import viser
import websockets
from playwright.sync_api import Page, expect
from websockets.exceptions import InvalidStatus
from websockets.typing import Subprotocol

from hri_web.upstream import GATE_HEADER, viser_behind_gate
from server.api.cookies import TOKEN_COOKIE
from tests.hri_web.conftest import OPERATOR, Served
from tests.hri_web.test_console import LOAD_MS, button
from tests.server.console_helpers import make_console

PROTOCOL = Subprotocol(f"viser-v{viser.__version__}")
UPGRADE = {
    "Upgrade": "websocket",
    "Connection": "Upgrade",
    "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ==",
    "Sec-WebSocket-Version": "13",
    "Sec-WebSocket-Protocol": PROTOCOL,
}


def _viser(served: Served) -> str:
    return f"http://127.0.0.1:{served.viser_port}"


async def _handshake(served: Served, token: str | None = None, **kwargs: Any) -> Any:
    query = f"?token={token}" if token else ""
    url = f"ws://127.0.0.1:{served.viser_port}/{query}"
    return await websockets.connect(url, subprotocols=[PROTOCOL], max_size=None, **kwargs)


def test_the_viser_port_refuses_a_host_that_is_not_the_consoles(in_process_factory: Any) -> None:
    served: Served = in_process_factory(make_console())
    with httpx.Client(base_url=_viser(served), timeout=10) as http:
        for headers in ({}, UPGRADE):  # the page and the WebSocket handshake
            refused = http.get("/", headers={"Host": "rebound.example", **headers})
            assert refused.status_code == 400, refused.text
            assert "rebound.example" in refused.text and "--allowed-hosts" in refused.text
        # By its address, the page is served.
        assert http.get("/").status_code == 200


def test_wrong_tokens_on_either_port_count_together_and_then_even_the_right_one_waits(
    in_process_factory: Any,
) -> None:
    served: Served = in_process_factory(make_console(), auth_max_failures=3)

    async def main() -> None:
        wrong = await _handshake(served, "guess-1")  # let in to the prompt, but counted
        await wrong.close()
        async with httpx.AsyncClient(timeout=10) as http:
            page = await http.get(f"{_viser(served)}/?token=guess-2")
            assert page.status_code == 200 and "set-cookie" not in page.headers
            rest = await http.get(
                f"http://127.0.0.1:{served.http_port}/api/status",
                headers={"Authorization": "Bearer guess-3"},
            )
            assert rest.status_code == 401
            # Three wrong: the address waits, whatever it presents, on both ports.
            with pytest.raises(InvalidStatus) as held:
                await _handshake(served, OPERATOR)
            response = held.value.response
            assert response.status_code == 429 and int(response.headers["Retry-After"]) > 0
            assert b"too many wrong tokens" in response.body
            page = await http.get(f"{_viser(served)}/?token={OPERATOR}")
            assert page.status_code == 429 and "Retry-After" in page.headers
            rest = await http.get(
                f"http://127.0.0.1:{served.http_port}/api/status",
                headers={"Authorization": f"Bearer {OPERATOR}"},
            )
            assert rest.status_code == 429
            # Behind a reverse proxy on loopback, each client counts as its own address.
            proxied = await _handshake(
                served, OPERATOR, additional_headers={"X-Forwarded-For": "10.0.0.9"}
            )
            await proxied.close()

    asyncio.run(main())


def test_the_console_page_moves_the_token_into_the_cookie(in_process_factory: Any) -> None:
    served: Served = in_process_factory(make_console())
    with httpx.Client(base_url=_viser(served), timeout=10) as http:
        login = http.get(f"/?token={OPERATOR}&websocket=x")
        assert login.status_code == 303 and login.headers["location"] == "/?websocket=x"
        cookie = login.headers["set-cookie"]
        assert cookie.startswith(f"{TOKEN_COOKIE}={OPERATOR}")
        assert "HttpOnly" in cookie and "SameSite=strict" in cookie and "Secure" not in cookie
        assert login.headers["cache-control"] == "no-store"
        # The page itself, with the cookie: served, the cookie kept.
        page = http.get("/")
        assert page.status_code == 200 and "set-cookie" not in page.headers
        assert page.headers["referrer-policy"] == "no-referrer"
    # A stale cookie (another run's token) is dropped.
    with httpx.Client(base_url=_viser(served), timeout=10) as http:
        http.cookies.set(TOKEN_COOKIE, "another-runs-token")
        page = http.get("/")
        assert page.status_code == 200
        assert page.headers["set-cookie"].startswith(f'{TOKEN_COOKIE}=""')
        assert "Max-Age=0" in page.headers["set-cookie"]


def test_viser_itself_answers_only_the_gate(capfd: pytest.CaptureFixture[str]) -> None:
    """A page in the operator's browser may open a WebSocket to any local port, so viser's
    own loopback port (which takes 50 MiB frames from anyone) refuses what lacks the gate's
    header, and prints no banner inviting anyone to open it."""
    server = viser_behind_gate("the-gates-secret", port=0, verbose=False)
    try:
        port = server.get_port()
        assert f":{port}" not in capfd.readouterr().out
        base = f"http://127.0.0.1:{port}"
        assert httpx.get(f"{base}/", timeout=10).status_code == 403
        gate = {GATE_HEADER: "the-gates-secret"}
        assert httpx.get(f"{base}/", headers=gate, timeout=10).status_code == 200

        async def main() -> None:
            url = f"ws://127.0.0.1:{port}/"
            for headers in ({}, {GATE_HEADER: "a-guess"}):
                with pytest.raises(InvalidStatus) as refused:
                    await websockets.connect(
                        url, subprotocols=[PROTOCOL], additional_headers=headers
                    )
                assert refused.value.response.status_code == 403
            async with websockets.connect(
                url, subprotocols=[PROTOCOL], additional_headers=gate
            ) as connection:
                assert await asyncio.wait_for(connection.recv(), 10)

        asyncio.run(main())
    finally:
        server.stop()


# The browser tests come last: Playwright keeps an event loop on this thread from the first
# one on, and asyncio.run() above must not find it.


def test_the_landing_pages_login_lets_the_console_in_with_no_token_in_any_url(
    page: Page, in_process_factory: Any
) -> None:
    served: Served = in_process_factory(make_console())
    page.goto(f"http://127.0.0.1:{served.http_port}/?token={OPERATOR}")
    expect(page.locator("#role")).to_contain_text("operator")
    link = page.locator("#console-link")
    href = link.get_attribute("href")
    assert href == f"http://127.0.0.1:{served.viser_port}/", href
    link.click()
    expect(button(page, "E-STOP")).to_be_visible(timeout=LOAD_MS)
    expect(button(page, "Take control")).to_be_visible()  # the operator's, from the cookie
    assert OPERATOR not in page.url
    # The teleop page frames the console's view-only tab the same way, with no token either.
    page.goto(f"http://127.0.0.1:{served.http_port}/teleop")
    frame = page.locator("iframe#console")
    expect(frame).to_have_attribute("src", f"http://127.0.0.1:{served.viser_port}/view")


def test_typed_tokens_count_against_the_browsers_address(
    page: Page, in_process_factory: Any
) -> None:
    served: Served = in_process_factory(make_console(), auth_max_failures=2)
    page.goto(f"{_viser(served)}/")
    expect(page.get_by_text("Token needed")).to_be_visible(timeout=LOAD_MS)
    field = page.get_by_role("textbox").first
    for guess in ("guess-1", "guess-2"):
        field.fill(guess)
        button(page, "Enter").click()
        expect(page.get_by_text("Wrong token").last).to_be_visible()
    field.fill(OPERATOR)  # right, but the browser's address is held back now
    button(page, "Enter").click()
    expect(page.get_by_text("Too many wrong tokens", exact=True)).to_be_visible()
    expect(button(page, "E-STOP")).to_have_count(0)
    # And the same address is held back on the HTTP port.
    status = httpx.get(
        f"http://127.0.0.1:{served.http_port}/api/status",
        headers={"Authorization": f"Bearer {OPERATOR}"},
        timeout=10,
    )
    assert status.status_code == 429
