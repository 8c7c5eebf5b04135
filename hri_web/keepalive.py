"""The keep-alive of an admitted viser tab: a worker of the page that sends ``alive`` to the
gate's ``KEEPALIVE_PATH`` while the tab lives, so the deadman stops a step that a frozen or
closed tab drives (``hri_web.gate`` hears it, ``hri_web.session`` starts it)."""

from __future__ import annotations

__all__ = ["KEEPALIVE_JS", "KEEPALIVE_PATH"]

KEEPALIVE_PATH = "/hri-keepalive"

KEEPALIVE_JS = """(() => {
  const url = (location.protocol === "https:" ? "wss://" : "ws://") + location.host +
    "%(path)s?nonce=" + encodeURIComponent(%(nonce)s);
  const code = `const url = ${JSON.stringify(url)}, every = %(every_ms)d;
    let socket = null;
    const open = () => {
      socket = new WebSocket(url);
      socket.onclose = () => setTimeout(open, every);
    };
    open();
    setInterval(() => { if (socket && socket.readyState === 1) socket.send("alive"); }, every);`;
  const script = URL.createObjectURL(new Blob([code], { type: "text/javascript" }));
  window.__hriKeepalive = new Worker(script);
})();"""
"""Run in an admitted tab's page (viser's ``RunJavascriptMessage``): a keep-alive from a
worker of the page, so it stops when the tab's process is frozen, suspended or gone (and the
page's rendering, which can hold its main thread for seconds without a GPU, does not delay
it). A main thread hung in a loop while its process runs is not caught: viser's own
connection lives in a worker too. ``%`` placeholders: ``nonce`` (a JSON string),
``every_ms``, ``path``."""
