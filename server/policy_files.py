"""Policy files on disk, and the policy shipped inside the package.

``server.deliberation.policy`` turns policies into bytes and back; this module does the
reading and writing, so that the robot's mind stays free of I/O.
"""

from __future__ import annotations

import functools
import hashlib
import os
from importlib import resources
from pathlib import Path

from server.deliberation.policy import Policy, PolicyError
from server.deliberation.slot_victim import LearnedSlot

__all__ = [
    "SHIPPED_PAPER_POLICY",
    "SHIPPED_POLICY",
    "SHIPPED_VICTIM_SLOT",
    "policy_sha256",
    "read_policy",
    "read_victim_slot",
    "shipped_policy",
    "shipped_victim_slot",
    "write_policy",
]

SHIPPED_POLICY = "maxq-policy.npz"
"""The trained policy that ships in ``server/data/`` (made by `hri-console train`)."""
SHIPPED_VICTIM_SLOT = "victim-slot.json"
"""The trained victim-call table that ships in ``server/data/`` (made by
``benchmarks/victim_slot.py``; issue 16, point 2)."""
SHIPPED_PAPER_POLICY = "maxq-paper-policy.npz"
"""The paper-faithful MAXQ's tables (`hri-console train --learners maxq-paper`), shipped
beside the product's policy in a file of their own so that it stays as trained;
``shipped_policy`` adds them to it."""


def read_policy(path: str | os.PathLike[str]) -> Policy:
    """Read a policy file; ``PolicyError`` names the file and what is wrong with it."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise PolicyError(
            f"{path}: no such policy file; train one with `hri-console train --out {path}`"
        ) from None
    except IsADirectoryError:
        raise PolicyError(f"{path}: is a directory, not a policy file") from None
    except OSError as exc:
        raise PolicyError(f"{path}: cannot read the policy file ({exc.strerror})") from None
    return Policy.from_bytes(data, source=str(path))


def write_policy(path: str | os.PathLike[str], policy: Policy) -> Path:
    """Write ``policy`` to ``path`` (atomically: a partial file never replaces a good one)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(policy.to_bytes())
    tmp.replace(path)
    return path


def shipped_policy() -> Policy:
    """The trained MAXQ policy that ships with the console, with the paper-faithful MAXQ's
    tables (``SHIPPED_PAPER_POLICY``) when they ship too."""
    ref = resources.files("server") / "data" / SHIPPED_POLICY
    try:
        data = ref.read_bytes()
    except FileNotFoundError:
        raise PolicyError(
            f"the package has no shipped policy ({ref}); reinstall the console or pass "
            "--policy FILE"
        ) from None
    policy = Policy.from_bytes(data, source=f"shipped policy {SHIPPED_POLICY}")
    paper = resources.files("server") / "data" / SHIPPED_PAPER_POLICY
    if "maxq-paper" not in policy.tables and paper.is_file():
        extra = Policy.from_bytes(paper.read_bytes(), source=f"shipped {SHIPPED_PAPER_POLICY}")
        if "maxq-paper" in extra.tables:
            policy.tables["maxq-paper"] = extra.tables["maxq-paper"]
            policy.meta["maxq-paper"] = extra.meta
    return policy


def policy_sha256(path: str | os.PathLike[str] | None) -> str:
    """The SHA-256 of the policy file at ``path`` (``None``: the shipped one), as recorded
    with every session it drove."""
    if path is None:
        data = (resources.files("server") / "data" / SHIPPED_POLICY).read_bytes()
    else:
        data = Path(path).read_bytes()
    return hashlib.sha256(data).hexdigest()


def read_victim_slot(path: str | os.PathLike[str]) -> LearnedSlot:
    """Read a victim-call table (``LearnedSlot.as_dict`` as JSON); ``ValueError`` names the
    file and what is wrong with it."""
    import json

    path = Path(path)
    try:
        data = json.loads(path.read_text("utf-8"))
    except FileNotFoundError:
        raise ValueError(f"{path}: no such victim-call table") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the victim-call table ({exc})") from None
    return LearnedSlot.from_dict(data, source=str(path))


@functools.cache
def shipped_victim_slot() -> LearnedSlot:
    """The victim-call table shipped inside the package (read once: it is frozen)."""
    ref = resources.files("server") / "data" / SHIPPED_VICTIM_SLOT
    with resources.as_file(ref) as path:
        return read_victim_slot(path)
