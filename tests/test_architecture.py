"""The layering of docs/ARCHITECTURE.md, checked on every import (function-local ones too):
no import cycles, and imports point down the package order only: control and perception
import nothing of ours; robots imports control and perception.portable; behaviours and
logs import the packages above them; logs never imports mission."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("control", "perception", "robots", "behaviours", "logs", "mission")
ALLOWED = {
    "control": set(),
    "perception": set(),
    "robots": {"control", "perception.portable"},
    "behaviours": {"control", "perception", "robots"},
    "logs": {"control", "perception", "robots", "behaviours"},
    "mission": set(PACKAGES),
}


def _modules() -> dict[str, Path]:
    out = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


MODULES = _modules()


def _resolve(name: str) -> str | None:
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _imports(module: str) -> set[str]:
    """Every project module `module` imports, anywhere in its file."""
    found = set()
    for node in ast.walk(ast.parse(MODULES[module].read_text())):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [f"{node.module}.{a.name}" for a in node.names]
        for name in names:
            target = _resolve(name)
            if target is not None and target != module:
                found.add(target)
    return found


GRAPH = {module: _imports(module) for module in MODULES}


def test_imports_point_down_the_layers_only():
    wrong = []
    for module, targets in GRAPH.items():
        package = module.split(".")[0]
        for target in targets:
            top = target.split(".")[0]
            if top == package:
                continue
            if not any(target == a or target.startswith(a + ".") or top == a for a in ALLOWED[package]):
                wrong.append(f"{module} imports {target}")
    assert wrong == []


def test_there_is_no_import_cycle():
    """Tarjan's strongly connected components: none larger than one module."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for module in GRAPH:
        if module not in index:
            visit(module)
    assert cycles == []


def test_project_imports_are_at_module_top():
    """A project import inside a function hides the dependency graph from a reader (and
    once hid three cycles); every one of ours sits at the top of its module."""
    hidden = []
    for module, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for inner in ast.walk(node):
                names = ([a.name for a in inner.names] if isinstance(inner, ast.Import) else
                         [inner.module] if isinstance(inner, ast.ImportFrom) and inner.module and inner.level == 0
                         else [])
                if any(name.split(".")[0] in PACKAGES for name in names):
                    hidden.append(f"{module}:{inner.lineno}")
    assert sorted(set(hidden)) == []
