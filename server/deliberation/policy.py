"""Trained policies: MAXQ's value and completion tables and flat Q's table, in one small,
versioned file (a numpy ``.npz``).

Layout: ``format`` = ``"usar-hri-policy"``, ``version`` = 1, ``meta`` (JSON: how it was
trained), and one array per table named ``<learner>/<table>`` (``maxq/V.forward``,
``maxq/C.navigate``, ``flat/Q``, ``maxq-paper/V.forward``). A file may hold any of them.
Reading checks the format, the version, every table's name, shape and values, and says
what is wrong and where.

Bytes in, bytes out: the deliberation layer does no I/O (``server.policy_files`` reads and
writes files, and finds the policy shipped with the package).
"""

from __future__ import annotations

import io
import json
import zipfile
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from server.deliberation.baselines.flat_q import FlatQAgent, FlatQTable
from server.deliberation.errors import PolicyError
from server.deliberation.maxq.agent import MaxQAgent
from server.deliberation.maxq.learner import MaxQTables
from server.deliberation.maxq_paper import PaperMaxQAgent, PaperTables

# PolicyError lives with the package's other errors; it is named here too, where the
# policy's readers have always found it.
__all__ = ["FORMAT", "LEARNERS", "VERSION", "Policy", "PolicyError"]

FORMAT = "usar-hri-policy"
VERSION = 1
LEARNERS = ("maxq", "flat", "maxq-paper")
_TABLES: dict[str, type[MaxQTables | FlatQTable | PaperTables]] = {
    "maxq": MaxQTables,
    "flat": FlatQTable,
    "maxq-paper": PaperTables,
}


@dataclass(slots=True)
class Policy:
    """Learned tables by learner name, and how they were learned (``meta``)."""

    tables: dict[str, MaxQTables | FlatQTable | PaperTables]
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name, table in self.tables.items():
            expected = _TABLES.get(name)
            if expected is None:
                raise PolicyError(f"unknown learner {name!r}: expected one of {LEARNERS}")
            if not isinstance(table, expected):
                raise PolicyError(f"learner {name!r} needs {expected.__name__} tables")

    def maxq_tables(self) -> MaxQTables:
        """MAXQ's tables (``PolicyError`` if the policy has none)."""
        table = self.tables.get("maxq")
        if not isinstance(table, MaxQTables):
            raise PolicyError(
                f"this policy holds {sorted(self.tables)} but no MAXQ tables; "
                "train one with `hri-console train`"
            )
        return table

    def brain(
        self, learner: str = "maxq", *, learning: bool = False, seed: int = 0
    ) -> MaxQAgent | FlatQAgent | PaperMaxQAgent:
        """A greedy (or learning) agent over a copy-free view of the tables (a
        ``maxq-paper`` one still needs ``maxq_paper.bind`` to its controller)."""
        rng = np.random.default_rng(seed)
        if learner == "maxq-paper":
            paper = self.tables.get("maxq-paper")
            if not isinstance(paper, PaperTables):
                raise PolicyError(
                    f"this policy holds {sorted(self.tables)} but no maxq-paper tables; "
                    "train them with `hri-console train --learners maxq-paper`"
                )
            return PaperMaxQAgent(paper, learning=learning, rng=rng)
        if learner == "maxq":
            return MaxQAgent(self.maxq_tables(), learning=learning, rng=rng)
        if learner == "flat":
            table = self.tables.get("flat")
            if not isinstance(table, FlatQTable):
                raise PolicyError(
                    f"this policy holds {sorted(self.tables)} but no flat-Q table; "
                    "train one with `hri-console train`"
                )
            return FlatQAgent(table, learning=learning, rng=rng)
        raise PolicyError(f"unknown learner {learner!r}: expected one of {LEARNERS}")

    def to_bytes(self) -> bytes:
        """The ``.npz`` file's bytes."""
        arrays: dict[str, np.ndarray] = {
            "format": np.array(FORMAT),
            "version": np.array(VERSION),
            "meta": np.array(json.dumps(self.meta, sort_keys=True)),
        }
        for name, table in self.tables.items():
            for key, value in table.arrays().items():
                arrays[f"{name}/{key}"] = value
        buffer = io.BytesIO()
        np.savez_compressed(buffer, **arrays)  # type: ignore[arg-type]
        return buffer.getvalue()

    @classmethod
    def from_bytes(cls, data: bytes, *, source: str) -> Policy:
        """Read a policy; ``source`` names where the bytes came from, for errors."""
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as npz:
                arrays = {key: npz[key] for key in npz.files}
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
            raise PolicyError(
                f"{source}: not a policy file (not a readable .npz: {exc}); "
                "train one with `hri-console train --out FILE`"
            ) from None
        fmt = arrays.get("format")
        if fmt is None or str(fmt) != FORMAT:
            raise PolicyError(
                f"{source}: not a policy file (format {None if fmt is None else str(fmt)!r}, "
                f"expected {FORMAT!r})"
            )
        version = arrays.get("version")
        if version is None or int(version) != VERSION:
            raise PolicyError(
                f"{source}: policy version {None if version is None else int(version)}, "
                f"this console reads version {VERSION}; retrain with `hri-console train`"
            )
        try:
            meta = json.loads(str(arrays.get("meta", "{}")))
        except json.JSONDecodeError as exc:
            raise PolicyError(f"{source}: the policy's meta data is not JSON ({exc})") from None
        tables: dict[str, MaxQTables | FlatQTable | PaperTables] = {}
        for name in LEARNERS:
            prefix = f"{name}/"
            part = {k[len(prefix) :]: v for k, v in arrays.items() if k.startswith(prefix)}
            if not part:
                continue
            table: MaxQTables | FlatQTable | PaperTables = _TABLES[name]()
            try:
                table.load_arrays(part, source=source)
            except ValueError as exc:
                raise PolicyError(str(exc)) from None
            tables[name] = table
        unknown = sorted(k for k in arrays if "/" in k and k.split("/", 1)[0] not in LEARNERS)
        if unknown:
            raise PolicyError(f"{source}: unknown tables {unknown}")
        if not tables:
            raise PolicyError(f"{source}: the policy holds no tables")
        return cls(tables, meta if isinstance(meta, dict) else {})
