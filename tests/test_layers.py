"""The house's layers hold: sim ← robot_bridge ← server.deliberation ← server ← hri_web."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ["sim", "robot_bridge", "server.deliberation", "server", "hri_web"]
# What each layer may import besides the standard library and the layers below it.
THIRD_PARTY = {"sim": {"numpy", "gymnasium"}}


def layer_of(module: str) -> str | None:
    for layer in reversed(LAYERS):
        if module == layer or module.startswith(layer + "."):
            return layer
    return None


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
