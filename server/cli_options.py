"""Options that several commands share, defined once so that their names and help agree:
where the units of ``train``, ``evaluate`` and ``sweep`` run (``server.lab.executor``)."""

from __future__ import annotations

from typing import Annotated

import typer

__all__ = ["ExecutorOption", "RayAddressOption"]

ExecutorOption = Annotated[
    str, typer.Option(help="local (this machine's processes) or ray (a Ray cluster).")
]
RayAddressOption = Annotated[
    str | None,
    typer.Option(
        help="ray: auto (this machine's cluster) or ray://HOST:10001 (default: "
        "a new Ray instance on this machine)."
    ),
]
