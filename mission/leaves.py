"""Your own leaves: loading a Python file of Leaf classes into a node registry (`--leaves`),
and naming the leaf modules a tree needs (name and SHA-256, recorded in its log) so a
replay can say which one is missing."""

from __future__ import annotations

import hashlib
import importlib.util
import inspect
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from types import ModuleType

from py_trees.behaviour import Behaviour

from behaviours.base import Leaf
from mission.registry import NodeRegistry
from robots.errors import CosearchError
from logs.reader import McapLog

# Modules of cosearch and py_trees: their nodes are part of the install, not a leaf module.
_OURS = ("behaviours", "mission", "control", "perception", "robots", "logs", "py_trees")


class LeafModuleError(CosearchError):
    """A leaves file that cannot be loaded; the message is one sentence naming the file."""


@dataclass(frozen=True)
class LeafModule:
    """One module of user leaves a tree needs: its import name, file name and SHA-256."""
    module: str
    file: str
    sha256: str
    nodes: tuple[str, ...]

    def to_dict(self) -> dict:
        return {**asdict(self), "nodes": list(self.nodes)}

    @classmethod
    def from_dict(cls, data: dict) -> "LeafModule":
        return cls(str(data.get("module", "")), str(data.get("file", "")), str(data.get("sha256", "")),
                   tuple(str(n) for n in data.get("nodes", ())))


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _import(path: Path) -> ModuleType:
    if path.suffix != ".py":
        raise LeafModuleError(f"{path}: expected a Python file (.py) of Leaf classes")
    if not path.is_file():
        raise LeafModuleError(f"{path}: no such file")
    name = path.stem
    if not name.isidentifier():
        raise LeafModuleError(f"{path}: the file name must be a Python identifier to import it as a module")
    loaded = sys.modules.get(name)
    if loaded is not None:
        if getattr(loaded, "__file__", None) and Path(loaded.__file__).resolve() == path.resolve():
            return loaded
        raise LeafModuleError(f"{path}: a module named {name!r} is already imported from elsewhere; "
                              "rename the file")
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:    # the user's code: report it in one sentence, never a traceback
        del sys.modules[name]
        line = next((f.lineno for f in reversed(inspect.trace()) if Path(f.filename) == path), None)
        at = f":{line}" if line else ""
        raise LeafModuleError(f"{path}{at}: importing it raised {type(exc).__name__}: {exc}") from None
    return module


def leaf_classes(module: ModuleType) -> list[type[Leaf]]:
    """The Leaf subclasses `module` defines itself (not ones it imports), in file order."""
    found = [obj for obj in vars(module).values()
             if isinstance(obj, type) and issubclass(obj, Leaf) and obj.__module__ == module.__name__]
    return sorted(found, key=lambda c: inspect.getsourcelines(c)[1])


def load_leaf_modules(paths: Iterable[str | Path], registry: NodeRegistry) -> list[LeafModule]:
    """Import each Python file and register every Leaf class it defines (under its BT_ID or
    class name); LeafModuleError names the file if one cannot be loaded."""
    loaded = []
    for raw in paths:
        path = Path(raw)
        module = _import(path)
        classes = leaf_classes(module)
        if not classes:
            raise LeafModuleError(f"{path}: defines no Leaf classes (subclass behaviours.MissionLeaf for a leaf "
                                  "that flies, behaviours.base.Leaf otherwise)")
        ids = []
        for cls in classes:
            try:
                registry.register(cls)
            except (TypeError, ValueError) as exc:
                raise LeafModuleError(f"{path}: {cls.__name__}: {exc}") from None
            ids.append(registry.id_of_class(cls))
        loaded.append(LeafModule(module.__name__, path.name, _sha256(path), tuple(ids)))
    return loaded


def tree_leaf_modules(root: Behaviour, registry: NodeRegistry) -> list[LeafModule]:
    """The modules outside cosearch whose nodes `root` uses, with their files' SHA-256."""
    by_module: dict[str, list[str]] = {}
    for node in root.iterate():
        cls = type(node)
        if cls.__module__.split(".")[0] in _OURS:
            continue
        node_id = registry.id_of(node) or cls.__name__
        names = by_module.setdefault(cls.__module__, [])
        if node_id not in names:
            names.append(node_id)
    modules = []
    for name, ids in by_module.items():
        source = getattr(sys.modules.get(name), "__file__", None)
        path = Path(source) if source else None
        modules.append(LeafModule(name, path.name if path else "", _sha256(path) if path and path.is_file() else "",
                                  tuple(ids)))
    return modules


def missing_leaf_modules(needed: Sequence[LeafModule], registry: NodeRegistry) -> list[LeafModule]:
    """Those of `needed` whose nodes `registry` does not have."""
    return [m for m in needed if not all(n in registry for n in m.nodes)]


def changed_leaf_modules(needed: Sequence[LeafModule]) -> list[LeafModule]:
    """Those of `needed` that are loaded from a file whose SHA-256 differs from the recorded one."""
    changed = []
    for m in needed:
        source = getattr(sys.modules.get(m.module), "__file__", None)
        if source and Path(source).is_file() and m.sha256 and _sha256(Path(source)) != m.sha256:
            changed.append(m)
    return changed


LOG_METADATA_KEY = "leaves"     # in the log's `cosearch.run` metadata: JSON list of LeafModule


def leaf_log_metadata(root: Behaviour, registry: NodeRegistry | None) -> dict[str, str]:
    """The `cosearch.run` metadata naming the leaf modules `root` needs (empty if none)."""
    import json

    modules = tree_leaf_modules(root, registry or NodeRegistry())
    return {LOG_METADATA_KEY: json.dumps([m.to_dict() for m in modules])} if modules else {}


def logged_leaf_modules(run_metadata: dict[str, str]) -> list[LeafModule]:
    """The leaf modules a log's `cosearch.run` metadata says its tree needs."""
    import json

    try:
        items = json.loads(run_metadata.get(LOG_METADATA_KEY, "[]"))
    except ValueError:
        return []
    return [LeafModule.from_dict(i) for i in items if isinstance(i, dict)] if isinstance(items, list) else []


def _give_options(missing: Sequence[LeafModule]) -> str:
    return " ".join(f"--leaves {m.file}" for m in missing)


def check_log_leaves(log_path: str | Path, registry: NodeRegistry,
                     give: Callable[[Sequence[LeafModule]], str] = _give_options) -> list[str]:
    """Before replaying a log: LeafModuleError naming each leaf module its tree needs that
    `registry` lacks, ending "give " + give(missing) (the CLI's `--leaves FILE.py`); notes
    for modules loaded from a file that changed since the log."""
    with McapLog(log_path) as log:
        needed = logged_leaf_modules(log.metadata().get("cosearch.run", {}))
    missing = missing_leaf_modules(needed, registry)
    if missing:
        names = "; ".join(f"{m.module} ({m.file}, sha256 {m.sha256[:12]}, nodes {', '.join(m.nodes)})"
                          for m in missing)
        raise LeafModuleError(f"{log_path}: its tree needs the leaf module{'s' if len(missing) > 1 else ''} "
                              f"{names}, not loaded; give {give(missing)}")
    return [f"leaf module {m.module} ({m.file}) differs from the one recorded (sha256 {m.sha256[:12]}); "
            "a divergence may come from that change" for m in changed_leaf_modules(needed)]


def leaf_files_beside(log_path: str | Path, registry: NodeRegistry) -> list[Path]:
    """The files, in the log's own folder, of the leaf modules its tree needs that `registry`
    lacks, found by the file name the log records (whatever their SHA-256 now: a changed one
    is noted by check_log_leaves). A recorded name with a folder in it is not looked for: a
    log says which file, not where to read one."""
    with McapLog(log_path) as log:
        needed = logged_leaf_modules(log.metadata().get("cosearch.run", {}))
    folder = Path(log_path).parent
    found = []
    for m in missing_leaf_modules(needed, registry):
        if m.file.endswith(".py") and Path(m.file).name == m.file and (folder / m.file).is_file():
            found.append(folder / m.file)
    return found
