"""The package's layers: each module imports only from its own layer or the layers below, and no
import -- at the top of a module or inside a function -- closes a cycle.

The layer of every module is declared once, in :data:`LAYERS`, by module path prefix (so
``maglev_mj.validate`` covers a ``validate/`` package's modules too). A module that matches
no prefix fails the test: declare it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = "maglev_mj"
ROOT = Path(__file__).resolve().parent.parent / PACKAGE

#: bottom first (architecture.md "Layers"); a module may import from its own layer and those before it
LAYERS: dict[str, tuple[str, ...]] = {
    "data": ("errors", "params", "bundles", "channels", "metrics", "results", "atomic", "resources", "comfort"),
    "models": ("track", "track_elements", "irregularity", "model", "plant", "magnetics", "guideway", "drive", "sensing",
               "control", "vehicle_design", "guards", "lift_bound", "wind", "eddy_brake",
               "demagnetisation"),
    "run": ("sim", "engine", "test_stand", "reduced2d", "first_run", "train"),
    "presentation": ("plots", "trip_plots", "line_plots", "viewer", "render", "output", "terminal"),
    "studies": ("sweep", "validate", "modes", "faults", "pool", "guideway_study", "sections_study", "wind_study", "bench"),
    "interface": ("cli", "env", "gym_registry", "__main__"),
}
RANK = {layer: i for i, layer in enumerate(LAYERS)}
#: the package facade (maglev_mj/__init__.py) re-exports from every layer; what the modules read from
#: it are the constants it defines before importing any of them
FACADE_CONSTANTS = {"__version__", "ENGINE_DIGEST", "ENGINE_VERSION"}


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def layer_of(module: str) -> str:
    """The layer of ``maglev_mj.<name>[.<sub>...]``, by the longest declared prefix."""
    rest = module[len(PACKAGE) + 1:]
    best = None
    for layer, prefixes in LAYERS.items():
        for prefix in prefixes:
            if rest == prefix or rest.startswith(prefix + "."):
                if best is None or len(prefix) > len(best[1]):
                    best = (layer, prefix)
    if best is None:
        raise LookupError(f"{module}: no layer declared; add it to LAYERS in {Path(__file__).name}")
    return best[0]


def _resolve(module: str, node: ast.ImportFrom) -> str:
    """The absolute module a ``from ... import`` names (``from . import x`` relative to ``module``)."""
    if node.level == 0:
        return node.module or ""
    is_package = MODULES[module].name == "__init__.py"
    base = module.split(".")
    base = base if is_package else base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports_of(module: str) -> set[tuple[str, int]]:
    """The package modules ``module`` imports anywhere in its source (functions, TYPE_CHECKING
    blocks included), as (module, line); reads of the facade's constants are left out."""
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(module, node)
            targets = []
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                if sub in MODULES:  # from . import plots: the submodule
                    targets.append(sub)
                elif not (target == PACKAGE and alias.name in FACADE_CONSTANTS):
                    targets.append(target)
        else:
            continue
        for target in targets:
            while target and target not in MODULES and "." in target:
                target = target.rsplit(".", 1)[0]  # import maglev_mj.drive.lsm.x -> the module
            if target in MODULES and target != module:
                found.add((target, node.lineno))
    return found


GRAPH = {m: imports_of(m) for m in MODULES}


def test_every_module_has_a_layer():
    undeclared = []
    for module in MODULES:
        if module == PACKAGE:
            continue
        try:
            layer_of(module)
        except LookupError as exc:
            undeclared.append(str(exc))
    assert not undeclared, "\n".join(undeclared)


def test_imports_go_down_the_layers():
    bad = []
    for module, targets in GRAPH.items():
        if module == PACKAGE:
            continue  # the facade: may re-export anything
        for target, line in sorted(targets):
            if target == PACKAGE:
                bad.append(f"{module}:{line} imports the package facade for more than its constants")
            elif RANK[layer_of(target)] > RANK[layer_of(module)]:
                bad.append(f"{module}:{line} ({layer_of(module)}) imports {target} ({layer_of(target)})")
    assert not bad, "\n".join(bad)


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` (module -> modules it imports) as [a, b, ..., a], or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        path.pop()
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state:
            found = visit(start)
            if found:
                return found
    return None


def test_no_import_cycles():
    graph = {m: {t for t, _ in targets} for m, targets in GRAPH.items()}
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_checks_see_lazy_imports_and_cycles():
    # a function-level import is an edge (cli imports render only inside cmd_snapshot)
    assert "maglev_mj.render" in {t for t, _ in GRAPH["maglev_mj.cli"]}
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None
    assert layer_of("maglev_mj.validate.items") == "studies" and layer_of("maglev_mj.sweep") == "studies"
    with pytest.raises(LookupError):
        layer_of("maglev_mj.nowhere")
