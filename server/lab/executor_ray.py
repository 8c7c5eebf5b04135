"""The Ray executor (``--executor ray``): every unit one Ray task, on a cluster at
``--ray-address`` (``auto``: the cluster this machine belongs to; ``ray://host:10001``: a
remote head through Ray Client) or, with no address and no cluster joined yet, a new local
Ray instance. Ray is imported only here, only when chosen: ``pip install
'usar-hri-console[cluster]'`` (and the console itself on every node, docs/cluster.md).

The context goes into the object store once; each Ray worker runs ``setup`` on it once and
keeps the state for the batch's later tasks. Ray's own task retries are off: the executor
counts attempts itself, so that a dead worker costs a unit an attempt exactly as on the
local executor (``executor.py``'s module docstring).
"""

from __future__ import annotations

import uuid
from collections.abc import Sequence
from importlib import metadata
from typing import Any

from server.lab.executor import (
    ExecutorError,
    OnOutcome,
    Outcome,
    Setup,
    Work,
    _Books,
    _clocks,
    _error_text,
    _identity,
    _portable,
    _since,
)

__all__ = ["RayExecutor"]

_STATE: dict[str, Any] = {}
"""In a Ray worker: the state of the batch it last worked for."""

_IN_FLIGHT_PER_CPU = 2
"""Tasks submitted ahead per CPU of the cluster: enough to keep every CPU busy, few enough
that the units finish roughly in order and Ctrl-C has little to cancel."""


def _ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ExecutorError(
            "--executor ray needs Ray: pip install 'usar-hri-console[cluster]'"
        ) from None
    return ray


def _versions() -> dict[str, str]:
    """What a node runs: the console's and numpy's versions (the runs depend on both)."""
    import numpy

    try:
        console = metadata.version("usar-hri-console")
    except metadata.PackageNotFoundError:
        console = "not installed"
    return {"usar-hri-console": console, "numpy": numpy.__version__}


def _task(batch: str, box: list[Any], setup: Setup, work: Work, unit: Any) -> Any:
    """One unit in a Ray worker: ``(True, result, times)`` or ``(False, (text, exception),
    times)``, so that the unit's own exceptions are told apart from a dead worker."""
    import ray

    if batch not in _STATE:
        _STATE.clear()  # one batch's state at a time
        try:
            _STATE[batch] = (True, setup(ray.get(box[0])))
        except Exception as exc:
            _STATE[batch] = (False, exc)
    ready, state = _STATE[batch]
    clocks = _clocks()
    try:
        if not ready:
            raise state
        result = work(state, unit)
    except Exception as exc:
        return (False, _portable(exc), _since(clocks))
    return (True, result, _since(clocks))


class RayExecutor:
    """The units as Ray tasks of one CPU each; see the module's docstring."""

    name = "ray"

    def __init__(
        self, *, address: str | None = None, workers: int | None = None, retries: int = 1
    ) -> None:
        if workers is not None and (isinstance(workers, bool) or workers < 1):
            raise ValueError(f"workers = {workers!r}: must be a whole number, at least 1")
        if retries < 0:
            raise ValueError(f"retries = {retries!r}: must be at least 0")
        if address is not None and not (address == "auto" or address.startswith("ray://")):
            raise ValueError(
                f"--ray-address {address!r}: give 'auto' (the cluster this machine is part "
                "of) or ray://HOST:10001 (a cluster's head, through Ray Client)"
            )
        self.address = address
        self.workers = workers
        self.retries = retries
        self._checked = False

    def describe(self) -> str:
        ray = self._connect()
        cpus = int(ray.cluster_resources().get("CPU", 0))
        where = "a local Ray instance" if self.address is None else f"Ray at {self.address}"
        return f"{where} ({cpus} CPUs)"

    def _connect(self) -> Any:
        ray = _ray()
        if not ray.is_initialized():
            try:
                if self.address is None:
                    ray.init(include_dashboard=False, log_to_driver=False)
                else:
                    ray.init(address=self.address, log_to_driver=False)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise ExecutorError(
                    f"--ray-address {self.address}: cannot join the Ray cluster "
                    f"({_error_text(exc)}); start it with `ray start --head` (docs/cluster.md)"
                ) from None
        if not self._checked:
            self._check_nodes(ray)
            self._checked = True
        return ray

    @staticmethod
    def _check_nodes(ray: Any) -> None:
        """Refuse a cluster where a node's workers cannot import the console or run another
        version of it (their runs would differ from this machine's): one probe per node."""
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        probe = ray.remote(num_cpus=0, max_retries=0)(_versions)
        nodes = [n for n in ray.nodes() if n.get("Alive") and n["Resources"].get("CPU", 0) > 0]
        if not nodes:
            raise ExecutorError("the Ray cluster has no node with a CPU to run the units on")
        ours = _versions()
        refs = {
            node["NodeManagerAddress"]: probe.options(
                scheduling_strategy=NodeAffinitySchedulingStrategy(node["NodeID"], soft=False)
            ).remote()
            for node in nodes
        }
        for address, ref in refs.items():
            try:
                theirs = ray.get(ref, timeout=120)
            except Exception as exc:
                raise ExecutorError(
                    f"the Ray workers on node {address} cannot run the console's code "
                    f"({_error_text(exc).splitlines()[0]}): install usar-hri-console, the "
                    "same version as here, on every node (docs/cluster.md)"
                ) from None
            if theirs != ours:
                raise ExecutorError(
                    f"the Ray workers on node {address} run {theirs}, this machine {ours}: "
                    "install the same versions on every node, or the runs would differ "
                    "(docs/cluster.md)"
                )

    def run(
        self,
        work: Work,
        units: Sequence[Any],
        *,
        context: Any = None,
        setup: Setup | None = None,
        on_outcome: OnOutcome | None = None,
    ) -> list[Outcome[Any, Any]]:
        ray = self._connect()
        books = _Books(units, self.retries, on_outcome)
        if not units:
            return []
        errors = ray.exceptions
        task = ray.remote(_task).options(num_cpus=1, max_retries=0)
        batch = uuid.uuid4().hex
        box = [ray.put(context)]  # in a list: the tasks fetch it themselves, once per worker
        cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
        window = self.workers or _IN_FLIGHT_PER_CPU * cpus
        queue = list(range(len(units)))[::-1]
        pending: dict[Any, int] = {}
        try:
            while queue or pending:
                while queue and len(pending) < window:
                    index = queue.pop()
                    books.attempts[index] += 1
                    ref = task.remote(batch, box, setup or _identity, work, units[index])
                    pending[ref] = index
                ready, rest = ray.wait(list(pending), num_returns=1)
                if rest:
                    more, _ = ray.wait(rest, num_returns=len(rest), timeout=0)
                    ready += more
                for ref in ready:
                    index = pending.pop(ref)
                    try:
                        ok, value, times = ray.get(ref)
                    except errors.RayTaskError as exc:  # the task's wrapper itself failed
                        cause = exc.cause if isinstance(exc.cause, Exception) else exc
                        books.done(index, False, (_error_text(cause), None), (0.0, 0.0))
                        continue
                    except errors.RayError as exc:  # the worker or its node died
                        why = f"its Ray worker died ({type(exc).__name__})"
                        if books.lost(index, why):
                            queue.append(index)
                        continue
                    books.done(index, ok, value, times)
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
        return books.ordered()
