"""Typed ports and BT.CPP-style blackboard scoping for cosearch behaviours.

A node declares its ports as a tuple of `Port`s; the values given in Python or in the XML
are kept raw (a literal, a string from the XML, or a `"{key}"` blackboard reference) and
are checked eagerly, so a wrong tree fails when it is built, not in flight. `port(name)`
gives the typed value for the current tick.

Blackboard scoping (BehaviorTree.CPP v4 semantics on py_trees' process-wide storage):

* The tree outside any SubTree uses the root scope: key `k` is the py_trees key `/k`.
* Each SubTree *instance* has its own scope with a namespace below its parent's:
  `/<name>/k`, where `<name>` is the SubTree's instance name (its ID unless `name=` is
  given) reduced to `[A-Za-z0-9_]`, with `_2`, `_3`, ... appended when two instances
  in the same parent scope share a name. Nested SubTrees nest: `/Search/Leg/k`.
* In a SubTree scope a key resolves, in this order, as BT.CPP's `Blackboard::getEntry`
  and `createEntry` do:
    1. `@k` always means the root scope's `k` (`/k`);
    2. a key given a literal on the SubTree element (`<SubTree ID="S" k="3"/>`) is local;
    3. a key remapped on the SubTree element (`k="{parent_key}"`) is the parent scope's
       `parent_key`, resolved again in the parent (so remaps chain);
    4. with `_autoremap="true"`, any key not starting with `_` is the parent's key of the
       same name;
    5. otherwise the key is local to the SubTree instance.
  Because that order never depends on which entries exist, keys are resolved once and
  cached; reads and writes go through a `py_trees.blackboard.Client` per node.
* `reset_blackboard()` clears py_trees' storage (values, key metadata and clients). Call it
  between missions, before the next tree's `setup()`.
"""

from __future__ import annotations

import difflib
import inspect
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import py_trees
from py_trees.common import Access, Status
from control.values import ValueProblem, number, whole
from robots.errors import CosearchError

__all__ = [
    "REQUIRED", "Port", "PortError", "PortsMixin", "Leaf", "Scope",
    "is_reference", "reference_key", "convert_literal", "format_value", "type_name",
    "scope_of", "reset_blackboard", "set_entry",
]


class _Required:
    """The sentinel default of a port that must be given."""

    _instance: ClassVar["_Required | None"] = None

    def __new__(cls) -> "_Required":
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "REQUIRED"

    def __reduce__(self) -> str:
        return "REQUIRED"


REQUIRED: Any = _Required()

PORT_TYPES: tuple[type, ...] = (str, int, float, bool)
# The names BT.CPP's demangle() gives these types; Groot2 shows them in the palette.
_CPP_TYPE_NAMES = {str: "std::string", int: "int", float: "double", bool: "bool"}
_TYPE_WORDS = {str: "a string", int: "an integer", float: "a number", bool: "true or false"}

_PORT_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
# Blackboard keys as BT.CPP allows them in ports ({goal.x}, {my-key}); '.' is stored as
# '%2E' because py_trees reads '.' as attribute access and '/' as its namespace separator.
_KEY = re.compile(r"@?[A-Za-z_][A-Za-z0-9_.\-]*\Z")
_TRUE = {"true", "True", "TRUE", "1"}
_FALSE = {"false", "False", "FALSE", "0"}


class PortError(CosearchError):
    """A port is missing, unknown, of the wrong type, or unreadable; one sentence."""


def type_name(port_type: type) -> str:
    """The C++ type name BT.CPP writes for `port_type` in a TreeNodesModel."""
    return _CPP_TYPE_NAMES[port_type]


def is_reference(value: Any) -> bool:
    """True for a blackboard reference `"{key}"` (BT.CPP: a string of 3+ chars in braces)."""
    return isinstance(value, str) and len(value) >= 3 and value[0] == "{" and value[-1] == "}"


def reference_key(value: str) -> str:
    """The key of a `"{key}"` reference; ValueError if the key is not a valid name."""
    key = value[1:-1]
    if not _KEY.match(key):
        raise ValueError(f"{value!r} is not a valid blackboard reference (keys are letters, digits, _, . and -, "
                         f"optionally starting with @ for the root blackboard)")
    return key


def convert_literal(value: Any, port_type: type) -> Any:
    """`value` (a Python literal or a string from the XML) as `port_type`.

    Strings are parsed as BT.CPP's convertFromString does (bool: true/false/1/0; int:
    decimal digits); numbers are checked by control.values (floats must be finite).
    Raises ValueError naming what was expected."""
    if port_type is str:
        if isinstance(value, str):
            return value
    elif port_type is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and (value in _TRUE or value in _FALSE):
            return value in _TRUE
    else:
        try:
            return whole(value, text=True) if port_type is int else number(value, text=True)
        except ValueProblem:
            pass
    expected = _TYPE_WORDS[port_type]
    if isinstance(value, str):
        raise ValueError(f"expects {expected}, got {value!r}")
    raise ValueError(f"expects {expected}, got {value!r} ({type(value).__name__})")


def format_value(value: Any) -> str:
    """A raw port value as the XML writes it (the inverse of `convert_literal`)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


@dataclass(frozen=True)
class Port:
    """One input or output of a node: its name, value type, default and description.

    `default` is `REQUIRED` for a port the tree must set; it may also be a `"{key}"`
    reference. An output port's value (or default) must be a reference: it names the key
    the node writes. `minimum` and `maximum` optionally bound numeric literals (checked on
    load), so a typo such as altitude="1e308" is an error, not a flight."""

    name: str
    type: type
    default: Any = REQUIRED
    description: str = ""
    direction: Literal["input", "output"] = "input"
    minimum: float | None = None
    maximum: float | None = None

    def __post_init__(self) -> None:
        if not _PORT_NAME.match(self.name):
            raise ValueError(f"port name {self.name!r} must start with a letter and use letters, digits and _")
        if self.type not in PORT_TYPES:
            raise ValueError(f"port {self.name!r}: type must be one of str, int, float, bool, got {self.type!r}")
        if self.direction not in ("input", "output"):
            raise ValueError(f"port {self.name!r}: direction must be 'input' or 'output', got {self.direction!r}")
        if self.default is not REQUIRED:
            check_value(self, self.default)

    @property
    def required(self) -> bool:
        return self.default is REQUIRED


def check_value(port: Port, value: Any) -> Any:
    """Check one raw value against `port`; return it typed (or the reference unchanged).

    Raises ValueError with a phrase like "expects a number, got 'high'"."""
    if is_reference(value):
        reference_key(value)
        return value
    if port.direction == "output":
        raise ValueError(f"is an output and expects a blackboard reference like {{{port.name}}}, got {value!r}")
    typed = convert_literal(value, port.type)
    if port.type in (int, float) and (port.minimum is not None or port.maximum is not None):
        try:
            number(typed, lo=port.minimum, hi=port.maximum)
        except ValueProblem as problem:
            raise ValueError(f"expects {problem.expected}, got {value!r}") from None
    return typed


def _first_paragraph(cls: type) -> str:
    doc = cls.__dict__.get("__doc__")
    if not doc:
        return ""
    return inspect.cleandoc(doc).split("\n\n")[0].replace("\n", " ").strip()


def _count_write(absolute: str) -> None:
    """Count a write of `absolute` (BT.CPP's entry sequence_id, read by WasEntryUpdated)."""
    metadata = py_trees.blackboard.Blackboard.metadata.setdefault(absolute, py_trees.blackboard.KeyMetaData())
    metadata.sequence_id = getattr(metadata, "sequence_id", 0) + 1  # type: ignore[attr-defined]


def set_entry(absolute: str, value: Any) -> None:
    """Write an absolute key from outside the tree (the runner's observation, @battery_low),
    counted like a node's write so WasEntryUpdated and SkipUnlessUpdated see it."""
    py_trees.blackboard.Blackboard.set(absolute, value)
    _count_write(absolute)


def reset_blackboard() -> None:
    """Forget every blackboard value, key registration and client (py_trees' storage is
    process-wide). Call between missions, before setting up the next tree."""
    py_trees.blackboard.Blackboard.clear()


class Scope:
    """One BT.CPP blackboard: the root, or one SubTree instance (see the module docstring)."""

    def __init__(self, namespace: str = "/", parent: "Scope | None" = None,
                 remapping: Mapping[str, str] | None = None, constants: Mapping[str, Any] | None = None,
                 autoremap: bool = False) -> None:
        self.namespace = namespace if namespace.endswith("/") else namespace + "/"
        self.parent = parent
        self.remapping = dict(remapping or {})   # internal key -> key in the parent scope
        self.constants = dict(constants or {})   # internal key -> literal value
        self.autoremap = autoremap
        self._segments: set[str] = set()

    @property
    def root(self) -> "Scope":
        scope = self
        while scope.parent is not None:
            scope = scope.parent
        return scope

    def resolve(self, key: str) -> str:
        """The absolute py_trees key that `key` means in this scope."""
        if key.startswith("@"):
            return self.root.namespace + key[1:].replace(".", "%2E")
        if key not in self.constants and self.parent is not None:
            if key in self.remapping:
                return self.parent.resolve(self.remapping[key])
            if self.autoremap and not key.startswith("_"):
                return self.parent.resolve(key)
        return self.namespace + key.replace(".", "%2E")

    def child_namespace(self, name: str) -> str:
        """A fresh namespace below this one for a SubTree instance called `name`."""
        base = re.sub(r"[^A-Za-z0-9_]", "_", name) or "SubTree"
        segment, n = base, 1
        while segment in self._segments:
            n += 1
            segment = f"{base}_{n}"
        self._segments.add(segment)
        return f"{self.namespace}{segment}/"


def scope_of(node: py_trees.behaviour.Behaviour) -> Scope:
    """The blackboard scope `node` reads and writes in: its nearest SubTree ancestor's, or
    the root scope (kept on the tree's top node)."""
    current = node.parent
    top = node
    while current is not None:
        owner = getattr(current, "child_scope", None)
        if callable(owner):
            return owner()
        top = current
        current = current.parent
    scope = top.__dict__.get("_cosearch_root_scope")
    if scope is None:
        scope = Scope()
        top.__dict__["_cosearch_root_scope"] = scope
    return scope


class PortsMixin:
    """Typed ports for any behaviour (leaves, controls, decorators).

    Subclasses set `PORTS`, `KIND` and call `_init_ports(ports)` after Behaviour.__init__.
    Raw values are kept for export; `port()` converts them per tick."""

    PORTS: ClassVar[tuple[Port, ...]] = ()
    KIND: ClassVar[str] = "Action"

    name: str
    parent: Any

    def _init_ports(self, ports: Mapping[str, Any]) -> None:
        specs = {p.name: p for p in self.PORTS}
        node = self._label()
        for key, value in ports.items():
            port = specs.get(key)
            if port is None:
                raise PortError(unknown_port_message(node, key, list(specs)))
            try:
                check_value(port, value)
            except ValueError as exc:
                raise PortError(f"{node}: port {key!r} {exc}") from None
        for port in self.PORTS:
            if port.required and port.name not in ports:
                raise PortError(f"{node}: port {port.name!r} ({_TYPE_WORDS[port.type]}) is required but not set")
        self._raw_ports: dict[str, Any] = dict(ports)
        self._keys: dict[str, str] = {}
        self._client: py_trees.blackboard.Client | None = None

    def _label(self) -> str:
        node_id = getattr(type(self), "BT_ID", None) or type(self).__name__
        name = getattr(self, "name", node_id)
        return node_id if name == node_id else f"{node_id} {name!r}"

    @classmethod
    def ports(cls) -> tuple[Port, ...]:
        return cls.PORTS

    @classmethod
    def description(cls) -> str:
        """The first paragraph of the class docstring (shown in Groot2's palette)."""
        return _first_paragraph(cls)

    def port_values(self) -> dict[str, Any]:
        """The raw values set on this node (not defaults), in the order given."""
        return dict(self._raw_ports)

    def raw_port(self, name: str) -> Any:
        """The raw value of `name` (the default when unset), without conversion."""
        spec = self._spec(name)
        return self._raw_ports.get(name, spec.default)

    def _spec(self, name: str) -> Port:
        for port in self.PORTS:
            if port.name == name:
                return port
        raise PortError(unknown_port_message(self._label(), name, [p.name for p in self.PORTS]))

    # --- blackboard -------------------------------------------------------------------

    def blackboard_scope(self) -> Scope:
        return scope_of(self)  # type: ignore[arg-type]

    def _bb(self) -> py_trees.blackboard.Client:
        if self._client is None:
            self._client = self.attach_blackboard_client(name=self.name)  # type: ignore[attr-defined]
        return self._client

    def _absolute(self, key: str, access: Access) -> str:
        absolute = self._keys.get(key)
        if absolute is None:
            absolute = self.blackboard_scope().resolve(key)
            self._keys[key] = absolute
        client = self._bb()
        if not client.is_registered(absolute, access) and not (
                access == Access.READ and client.is_registered(absolute, Access.WRITE)):
            client.register_key(absolute, access)
        return absolute

    def read_key(self, key: str, default: Any = REQUIRED) -> Any:
        """The blackboard value of `key` in this node's scope; `default` (or PortError) if unset."""
        absolute = self._absolute(key, Access.READ)
        try:
            return self._bb().get(absolute)
        except KeyError:
            if default is not REQUIRED:
                return default
            raise PortError(f"{self._label()}: blackboard key {key!r} ({absolute}) is not set") from None

    def write_key(self, key: str, value: Any) -> None:
        """Set `key` in this node's scope (counting the write, see `key_sequence`)."""
        absolute = self._absolute(key, Access.WRITE)
        self._bb().set(absolute, value)
        _count_write(absolute)

    def key_exists(self, key: str) -> bool:
        """Whether `key` holds a value in this node's scope."""
        return self._absolute(key, Access.READ) in py_trees.blackboard.Blackboard.storage

    def key_sequence(self, key: str) -> int | None:
        """How many times tree nodes wrote `key` (BT.CPP's entry sequence_id); None if unset."""
        absolute = self._absolute(key, Access.READ)
        if absolute not in py_trees.blackboard.Blackboard.storage:
            return None
        return getattr(py_trees.blackboard.Blackboard.metadata.get(absolute), "sequence_id", 0)

    def unset_key(self, key: str) -> None:
        """Remove `key` from this node's scope (nothing happens if it is not set)."""
        self._bb().unset(self._absolute(key, Access.WRITE))

    def port(self, name: str) -> Any:
        """The typed value of input port `name` for this tick."""
        spec = self._spec(name)
        if spec.direction != "input":
            raise PortError(f"{self._label()}: port {name!r} is an output; write it with set_output()")
        raw = self._raw_ports.get(name, spec.default)
        if not is_reference(raw):
            return convert_literal(raw, spec.type)
        key = reference_key(raw)
        value = self.read_key(key, default=_MISSING)
        if value is _MISSING:
            raise PortError(f"{self._label()}: port {name!r} reads {raw}, which is not set on the blackboard")
        if spec.type is str and isinstance(value, (bool, int, float)):
            return format_value(value)   # BT.CPP converts a number entry for a string port
        try:
            return check_value(spec, value) if not is_reference(value) else convert_literal(value, spec.type)
        except ValueError as exc:
            raise PortError(f"{self._label()}: port {name!r} reads {raw}, which {exc}") from None

    def set_output(self, name: str, value: Any) -> None:
        """Write output port `name`'s blackboard key."""
        spec = self._spec(name)
        if spec.direction != "output":
            raise PortError(f"{self._label()}: port {name!r} is an input, not an output")
        raw = self._raw_ports.get(name, spec.default)
        self.write_key(reference_key(raw), value)


_MISSING = object()


def unknown_port_message(node: str, port: str, known: list[str]) -> str:
    if not known:
        return f"{node}: unknown port {port!r}; it has no ports"
    close = difflib.get_close_matches(port, known, n=1)
    hint = f"did you mean {close[0]!r}?" if close else f"its ports are {', '.join(known)}"
    return f"{node}: unknown port {port!r}; {hint}"


class Leaf(PortsMixin, py_trees.behaviour.Behaviour):
    """Base of every cosearch leaf (Action or Condition) with typed ports.

    Subclasses set `PORTS` and `KIND`, give a docstring (its first paragraph is the node's
    description in Groot2), implement `update()` and, if they start something that must be
    stopped when interrupted, `halt()`. `__init__` does no I/O; `setup(**kwargs)` keeps
    `context` (the mission object) and `now_ns` (the mission clock, int ns) and
    subclasses calling `super().setup(**kwargs)` get them as `self.context`, `self.now_ns`.
    """

    def __init__(self, name: str | None = None, **ports: Any) -> None:
        py_trees.behaviour.Behaviour.__init__(self, name if name is not None else type(self).__name__)
        self._init_ports(ports)
        self.context: Any = None
        self.now_ns: Callable[[], int] | None = None

    def setup(self, **kwargs: Any) -> None:
        self.context = kwargs.get("context", self.context)
        self.now_ns = kwargs.get("now_ns", self.now_ns)

    def terminate(self, new_status: Status) -> None:
        # BT.CPP halt(): py_trees stops an interrupted behaviour with INVALID while its
        # status is still RUNNING; a completed one may also be reset to INVALID, which is
        # not a halt.
        if new_status == Status.INVALID and self.status == Status.RUNNING:
            self.halt()

    def halt(self) -> None:
        """Called when a parent interrupts this leaf while it is RUNNING."""
