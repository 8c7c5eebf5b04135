"""The runtime's clients: who is connected, under which label, and what a disconnect stops.

A label is the name a client gave (typed at the token prompt, a participant's) or its
role's (``Operator``), made unique among the connected clients (``Operator 2``). A client
that goes away stops the step it drives at once and frees the control it held.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from server.control import Client, Role, role_title
from server.events import ControlChanged, StopReason

if TYPE_CHECKING:
    from server.runtime.runtime import Runtime

__all__ = ["ClientDesk"]


class ClientDesk:
    """Arrivals, names and departures of ``runtime.clients``."""

    def __init__(self, runtime: Runtime) -> None:
        self.runtime = runtime

    def connect(
        self, name: str | None, role: Role, *, keepalive: bool = True, video: bool = False
    ) -> Client:
        """A client arrived (``keepalive=False`` for a viser GUI: alive while connected;
        ``video`` for one that shows the cameras), labelled ``name`` or its role's title."""
        rt = self.runtime
        client = Client(
            name=self._free_name(name or role_title(role)),
            role=role,
            keepalive=keepalive,
            last_heard=rt.clock(),
            video=video,
        )
        rt.clients.append(client)
        return client

    def rename(self, client: Client, name: str) -> str:
        """``client`` gave its name (``hello``): its label from now on, made unique."""
        if name != client.name:
            client.name = self._free_name(name, but=client)
        return client.name

    def _free_name(self, name: str, *, but: Client | None = None) -> str:
        taken = {c.name for c in self.runtime.clients if c is not but}
        free, number = name, 2
        while free in taken:
            free, number = f"{name} {number}", number + 1
        return free

    async def disconnect(self, client: Client) -> None:
        """A client went away: a step it drives stops now; control it held is free."""
        rt = self.runtime
        client.connected = False
        if client in rt.clients:
            rt.clients.remove(client)
        if rt.deadman.client is client:
            await rt.deadman_stop(
                StopReason.DISCONNECTED, client, "the driving client disconnected"
            )
        if rt.control.drop(client):
            await rt.bus.publish(ControlChanged(None, None, client.label, "disconnected"))
            rt.state.snapshot_due = True
