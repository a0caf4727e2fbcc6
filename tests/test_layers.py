"""The package's import graph: each part imports only from the layers below it, so no circle."""

import ast
from collections import defaultdict
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "litevla"
LAYERS = (
    ("actions", "cache", "config", "figures", "hardware", "runs"),
    ("data", "model", "policy"),
    ("control", "shipped"),
    ("policy_spec",),
    ("edge",),
    ("runtime",),
    ("sim",),
    ("ros", "training"),
    ("recipe",),
    ("demo",),
    ("cli",),
)
"""Bottom up: the action language and plain helpers, then data and models, control and the
shipped checkpoints (which assemble a model), the policy's own facts, export, backends,
simulation, the robot and training, recipes, the demo and the command line."""


def imports() -> dict[str, set[str]]:
    """Every part (subpackage or top-level module) and the other parts it imports, at any
    depth of its code (function-level imports included)."""
    graph: dict[str, set[str]] = defaultdict(set)
    for path in PACKAGE.rglob("*.py"):
        part = path.relative_to(PACKAGE).with_suffix("").parts[0]
        if part == "__init__":
            continue
        graph[part]
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for name in names:
                if name.startswith("litevla.") and name.split(".")[1] != part:
                    graph[part].add(name.split(".")[1])
    return graph


def test_every_part_has_a_layer_and_imports_only_from_the_layers_below():
    layer = {part: level for level, parts in enumerate(LAYERS) for part in parts}
    graph = imports()
    assert set(graph) == set(layer), f"parts without a layer: {sorted(set(graph) - set(layer))}"
    upward = [
        f"{part} -> {other}"
        for part, others in sorted(graph.items())
        for other in sorted(others)
        if layer[other] >= layer[part]
    ]
    assert not upward, f"imports that do not go down a layer: {upward}"
