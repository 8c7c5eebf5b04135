"""The house's layers hold: sim ← robot_bridge ← server.deliberation ← server.lab ← server ←
hri_web; the robot's mind (``server.deliberation``) does no I/O and keeps no time."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ["sim", "robot_bridge", "server.deliberation", "server.lab", "server", "hri_web"]
# What each layer may import besides the standard library and the layers below it.
THIRD_PARTY = {"sim": {"numpy", "gymnasium"}}


def layer_of(module: str) -> str | None:
    """The layer ``module`` belongs to: the longest layer name it starts with (so
    ``server.lab.x`` is the lab's, not ``server``'s)."""
    matches = [layer for layer in LAYERS if module == layer or module.startswith(layer + ".")]
    return max(matches, key=len, default=None)


def test_layer_of_picks_the_innermost_layer():
    assert layer_of("server.lab.training") == "server.lab"
    assert layer_of("server.deliberation.controller") == "server.deliberation"
    assert layer_of("server.runtime") == "server"
    assert layer_of("serverless") is None


def imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
    return found


@pytest.mark.parametrize("package", ["sim", "robot_bridge", "server", "hri_web"])
def test_no_module_imports_a_higher_layer(package: str):
    for path in sorted((ROOT / package.replace(".", "/")).rglob("*.py")):
        module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        own = layer_of(module)
        if module == "server.cli":
            continue  # the composition root wires every layer together
        for name in imports(path):
            target = layer_of(name)
            if target is not None:
                assert LAYERS.index(target) <= LAYERS.index(own), f"{module} imports {name}"


def test_the_simulator_needs_numpy_only():
    import sys

    stdlib = sys.stdlib_module_names
    for path in sorted((ROOT / "sim").rglob("*.py")):
        for name in imports(path):
            top = name.split(".")[0]
            assert top in stdlib or top == "sim" or top in THIRD_PARTY["sim"], (path, name)
            if top == "gymnasium":
                assert path.name == "env.py", f"{path} imports gymnasium; only sim/env.py may"


# Process pools, files, sockets, threads and clocks: what the offline lab and the runtime
# may use, and the decisions they call may not.
NOT_IN_THE_MIND = {
    "asyncio", "concurrent", "datetime", "multiprocessing", "os", "pathlib", "selectors",
    "shutil", "signal", "socket", "subprocess", "tempfile", "threading", "time",
}  # fmt: skip


def test_the_deliberation_package_opens_nothing_and_reads_no_clock():
    for path in sorted((ROOT / "server" / "deliberation").rglob("*.py")):
        for name in imports(path):
            assert name.split(".")[0] not in NOT_IN_THE_MIND, f"{path} imports {name}"
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
                assert node.func.id != "open", f"{path}:{node.lineno} opens a file"


def test_the_lab_is_not_used_by_the_console():
    """Episodes, training and evaluation are offline: the runtime, the API and the viser
    console never import them (only the train, evaluate and sweep commands and what they
    print and write do)."""
    commands = {
        "server.cli",
        "server.train_cmd",
        "server.train_report",
        "server.train_curves",
        "server.evaluate_cmd",
        "server.evaluate_report",
        "server.evaluate_options",
        "server.sweep_cmd",
    }
    for package in ("server", "hri_web"):
        for path in sorted((ROOT / package).rglob("*.py")):
            module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
            if module in commands or layer_of(module) == "server.lab":
                continue
            for name in imports(path):
                assert layer_of(name) != "server.lab", f"{module} imports {name}"


def test_the_robots_mind_models_the_world_without_the_simulator():
    """The controller's world model is its own (a ``MapSpec`` and the robot's frames), never
    the simulator's scene: a real robot has none. Only ``robot_bridge`` and the offline lab
    (and the simulator-backed ground truth of the runtime) import ``sim``."""
    for path in sorted((ROOT / "server" / "deliberation").rglob("*.py")):
        for name in imports(path):
            assert layer_of(name) != "sim", f"{path} imports {name}"


# The wire-protocol types and the scene generator are long by nature (issue 12).
LONG_BY_NATURE = {"server/api/protocol.py", "robot_bridge/serial/messages.py", "sim/generator.py"}


@pytest.mark.parametrize("package", ["sim", "robot_bridge", "server", "hri_web"])
def test_no_module_is_over_400_lines(package: str):
    for path in sorted((ROOT / package).rglob("*.py")):
        name = path.relative_to(ROOT).as_posix()
        if name in LONG_BY_NATURE:
            continue
        lines = len(path.read_text(encoding="utf-8").splitlines())
        assert lines <= 400, f"{name} has {lines} lines: split it along a concept"
