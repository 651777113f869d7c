"""The packages' layering, read from the source with ``ast`` (every import, function-local ones too).

Layers, lowest first: ``dem`` < ``shake_env`` < ``agents`` < ``studies`` < ``shake_cli``. A module
imports its own package or lower ones only, never another package's private names, and the module
graph (relative imports resolved, imports inside functions and ``TYPE_CHECKING`` blocks counted) has
no cycle. ``from pkg.sub import x`` is an edge to ``pkg.sub``, ``from pkg import x`` an edge to ``pkg``
(its ``__init__``) unless ``x`` is a submodule; so a package's ``__init__`` may re-export its submodules
as long as they import from each other, not from the package.
"""

from __future__ import annotations

import ast
import graphlib
import itertools
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("dem", "shake_env", "agents", "studies", "shake_cli")
RANK = {name: i for i, name in enumerate(LAYERS)}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _sources() -> dict[str, Path]:
    out = {}
    for pkg in LAYERS:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            out[_module_name(path)] = path
    return out


SOURCES = _sources()


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _imports(module: str, path: Path) -> list[tuple[int, str, str | None]]:
    """``(line, imported module, imported name or None)`` for every import statement of a module."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_pkg = path.name == "__init__.py"
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.extend((node.lineno, alias.name, None) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".") if is_pkg else module.split(".")[:-1]
                base = base[:len(base) - (node.level - 1)]
                target = ".".join([*base, node.module] if node.module else base)
            else:
                target = node.module or ""
            out.extend((node.lineno, target, alias.name) for alias in node.names)
    return out


def _edges() -> dict[str, list[tuple[int, str, str | None]]]:
    """Per module, its imports of the project's own modules: ``(line, module imported, name)``."""
    out = {}
    for module, path in SOURCES.items():
        edges = []
        for line, target, name in _imports(module, path):
            if target.split(".")[0] not in RANK:
                continue
            if name is not None and f"{target}.{name}" in SOURCES:
                target = f"{target}.{name}"
            else:
                # ``import a.b.c`` or ``from a.b import name``: the deepest module of the project named
                while target not in SOURCES and "." in target:
                    target = target.rsplit(".", 1)[0]
            edges.append((line, target, name))
        out[module] = edges
    return out


EDGES = _edges()


def test_sources_found():
    for pkg in LAYERS:
        assert pkg in SOURCES, f"package {pkg} not found under {ROOT}"


def test_layer_order():
    """A module imports its own package or lower layers only."""
    bad = []
    for module, edges in EDGES.items():
        own = module.split(".")[0]
        for line, target, _ in edges:
            if RANK[target.split(".")[0]] > RANK[own]:
                bad.append(f"{SOURCES[module].relative_to(ROOT)}:{line}: {module} imports {target}")
    assert not bad, "imports that reach up a layer:\n" + "\n".join(dict.fromkeys(bad))


def test_dem_bench_imports_dem_only():
    bad = [f"{module} imports {target}" for module, edges in EDGES.items() if module.startswith("dem.bench")
           for _, target, _ in edges if not target.startswith("dem")]
    assert not bad, "\n".join(bad)


def test_no_private_names_across_packages():
    """No ``from other import _x``, no ``other._x`` and no import of another package's private module."""
    bad = []
    for module, path in SOURCES.items():
        own = module.split(".")[0]
        where = f"{path.relative_to(ROOT)}"
        foreign_names = set()  # names bound to another package's modules by ``import``
        for line, target, name in _imports(module, path):
            top = target.split(".")[0]
            if top not in RANK or top == own:
                continue
            dotted = target.split(".")[1:] + ([name] if name else [])
            private = [p for p in dotted if _is_private(p)]
            if private:
                bad.append(f"{where}:{line}: {module} imports {target}{'.' + name if name else ''}")
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.split(".")[0] in RANK and alias.name.split(".")[0] != own:
                        foreign_names.add(alias.asname or alias.name.split(".")[0])
            elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
                if node.module.split(".")[0] in RANK and node.module.split(".")[0] != own:
                    foreign_names.update(alias.asname or alias.name for alias in node.names)
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and _is_private(node.attr):
                base = node.value
                while isinstance(base, ast.Attribute):
                    base = base.value
                if isinstance(base, ast.Name) and base.id in foreign_names:
                    bad.append(f"{where}:{node.lineno}: {module} uses {ast.unparse(node)}")
    assert not bad, "private names used across packages:\n" + "\n".join(dict.fromkeys(bad))


def test_module_graph_is_acyclic():
    graph = {module: {target for _, target, _ in edges if target != module}
             for module, edges in EDGES.items()}
    cycles = []
    for _ in range(100):  # report every cycle: break each one found at its last edge and look again
        try:
            graphlib.TopologicalSorter(graph).prepare()
            break
        except graphlib.CycleError as exc:
            cycle = list(exc.args[1])  # first and last are the same module
        if cycle[1] not in graph[cycle[0]]:
            cycle.reverse()
        steps = []
        for a, b in itertools.pairwise(cycle):
            line = next(ln for ln, t, _ in EDGES[a] if t == b)
            steps.append(f"  {a} ({SOURCES[a].relative_to(ROOT)}:{line}) imports {b}")
        cycles.append("\n".join(steps))
        graph[cycle[-2]].discard(cycle[-1])
    assert not cycles, "import cycles:\n" + "\n\n".join(cycles)
