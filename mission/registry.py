"""The node registry: BT.CPP node IDs -> builders, kinds, ports and child counts.

There is no module-level registry; `default_registry()` returns a fresh one holding the
BT.CPP built-ins, and the mission leaves are added by `register_mission_leaves(registry)`
in behaviours/ (or `registry.register(cls)` / `@registry.leaf`)."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar, overload

from py_trees.behaviour import Behaviour

from behaviours.base import Leaf, Port, PortsMixin
from mission import bt

KINDS = ("Action", "Condition", "Control", "Decorator", "SubTree")
# allowed child count per kind, as BT.CPP's VerifyXML checks it
CHILDREN = {"Action": "0", "Condition": "0", "Control": ">=1", "Decorator": "1", "SubTree": "0"}

T = TypeVar("T", bound=type)


@dataclass(frozen=True)
class NodeSpec:
    """What the registry knows about one node ID."""

    id: str
    cls: type
    kind: str
    ports: tuple[Port, ...]
    description: str
    builtin: bool

    @property
    def children(self) -> str:
        """Allowed number of children: "0", "1", ">=1", or a control's own "2..3", ">=2", "4"."""
        if self.kind == "Control":
            low, high = getattr(self.cls, "CHILD_COUNT", (1, None))
            return f">={low}" if high is None else str(low) if low == high else f"{low}..{high}"
        return CHILDREN[self.kind]

    def accepts(self, count: int) -> bool:
        if self.kind == "Control":
            low, high = getattr(self.cls, "CHILD_COUNT", (1, None))
            return count >= low and (high is None or count <= high)
        rule = self.children
        return count == 0 if rule == "0" else count == 1

    def port(self, name: str) -> Port | None:
        return next((p for p in self.ports if p.name == name), None)

    def build(self, name: str | None, children: Sequence[Behaviour], ports: dict[str, Any]) -> Behaviour:
        """An instance with `name`, `children` and raw port values (already validated)."""
        if self.kind == "Control":
            node = self.cls(list(children), name=name, **ports)
        elif self.kind == "Decorator":
            node = self.cls(children[0], name=name, **ports)
        elif self.kind == "SubTree":
            raise TypeError("SubTree nodes are built by mission.xml, which knows the subtree")
        else:
            node = self.cls(name=name, **ports)
        return node


class NodeRegistry:
    """BT.CPP node IDs and how to build them."""

    def __init__(self) -> None:
        self._specs: dict[str, NodeSpec] = {}
        self._ids: dict[type, str] = {}
        self.enums: dict[str, int] = {}

    def register_enums(self, values: dict[str, int]) -> None:
        """BT.CPP registerScriptingEnum: names scripts and Switch cases read as integers
        (e.g. {"LEFT": 0, "RIGHT": 1}). A name may not be registered with two values."""
        for name, value in values.items():
            if not (isinstance(name, str) and name.isidentifier()) or isinstance(value, bool) \
                    or not isinstance(value, int):
                raise ValueError(f"enum {name!r}: expected an identifier and an integer, got {value!r}")
            if self.enums.get(name, value) != value:
                raise ValueError(f"enum {name!r} is already registered with the value {self.enums[name]}")
            self.enums[name] = value

    def register(self, cls: T, name: str | None = None, *, builtin: bool = False) -> T:
        """Register a Leaf (or a PortsMixin control/decorator) class under `name` (default:
        its BT_ID or class name). Returns the class, so it works as a decorator too."""
        if not (isinstance(cls, type) and issubclass(cls, PortsMixin)):
            raise TypeError(f"register() expects a Leaf subclass, got {cls!r}")
        node_id = name or getattr(cls, "BT_ID", None) or cls.__name__
        kind = cls.KIND
        if kind not in KINDS:
            raise ValueError(f"{cls.__name__}.KIND must be one of {', '.join(KINDS)}, got {kind!r}")
        if issubclass(cls, Leaf) and kind not in ("Action", "Condition"):
            raise ValueError(f"{cls.__name__} is a Leaf, so its KIND must be Action or Condition, got {kind!r}")
        if node_id in self._specs:
            raise ValueError(f"node ID {node_id!r} is already registered (by {self._specs[node_id].cls.__name__})")
        if node_id in ("BehaviorTree", "TreeNodesModel", "root", "include", "Action", "Condition", "Control",
                       "Decorator"):
            raise ValueError(f"node ID {node_id!r} is reserved by the BT.CPP XML format")
        self._specs[node_id] = NodeSpec(node_id, cls, kind, tuple(cls.ports()), cls.description(), builtin)
        self._ids.setdefault(cls, node_id)
        return cls

    @overload
    def leaf(self, cls: T) -> T: ...
    @overload
    def leaf(self, cls: None = None, *, name: str | None = None) -> Callable[[T], T]: ...

    def leaf(self, cls: Any = None, *, name: str | None = None) -> Any:
        """Decorator form: `@registry.leaf` or `@registry.leaf(name="Id")`."""
        if cls is None:
            return lambda c: self.register(c, name)
        return self.register(cls, name)

    def __contains__(self, node_id: object) -> bool:
        return node_id in self._specs

    def __iter__(self) -> Iterator[NodeSpec]:
        return iter(self._specs.values())

    def get(self, node_id: str) -> NodeSpec:
        return self._specs[node_id]

    def names(self) -> list[str]:
        return list(self._specs)

    def id_of(self, node: Behaviour) -> str | None:
        """The registered ID of `node`'s class (the first one it was registered under)."""
        if isinstance(node, bt.SubTree):
            return "SubTree"
        return self._ids.get(type(node))


def register_builtins(registry: NodeRegistry) -> NodeRegistry:
    """Add BT.CPP's built-in controls, decorators and leaves (SubTree is handled by the XML)."""
    for cls in (*bt.CONTROLS, *bt.DECORATORS, *bt.ACTIONS):
        registry.register(cls, builtin=True)
    return registry


def default_registry() -> NodeRegistry:
    """A fresh registry with the BT.CPP built-ins."""
    return register_builtins(NodeRegistry())
