"""Checking the values that reach ports before anything flies: literals given to a SubTree
(or its TreeNodesModel defaults) that a node inside reads through `{key}`, blackboard keys
read before anything can have written them, and SubTree remappings nothing inside uses
(a misspelt port).

The tree is walked in tick order (depth first, children left to right), following the
scopes SubTree remapping creates exactly as mission.bt.SubTree and behaviours.base.Scope
resolve them at run time. A key counts as written once a node earlier in that order has
it on an output port or writes it (SetBlackboard's `blackboard_writes`, an assignment in
a Script or a post-condition script), or a SubTree binds it to a literal; the registry's `provided` keys (for missions, the ones the runner
writes every tick: behaviours.context.BLACKBOARD_KEYS) are written from the start. Each
mistake is one TreeError naming the file and line, worded like the literal port checks of
mission.xml.check."""

from __future__ import annotations

from dataclasses import dataclass, field

from behaviours.base import PortError, check_value, convert_literal, is_reference, reference_key
from mission.registry import NodeRegistry, NodeSpec
from mission.bt.script import ScriptError, parse_script
from mission.xml.check import SCRIPT_ATTRIBUTES, Checker, TreeDocument, suggest, walk_elements
from mission.xml.parse import XmlElement

_SKIP_ATTRIBUTES = ("ID", "name", "_description", "_autoremap")


@dataclass(frozen=True)
class _Literal:
    """A literal bound to a key: its text and where the user wrote it."""

    key: str         # the key the user bound, in the scope they bound it
    value: str
    line: int
    origin: str      # e.g. "SubTree 'Zigzag'" or "SetBlackboard"


@dataclass
class _Scope:
    """One blackboard during the walk: the root, or one SubTree instance."""

    ident: int
    parent: "_Scope | None" = None
    aliases: dict[str, str] = field(default_factory=dict)        # inner key -> parent key
    literals: dict[str, _Literal] = field(default_factory=dict)  # inner key -> literal
    autoremap: bool = False
    tree_id: str = ""
    line: int = 0                                                # the SubTree instance's line

    def slot(self, key: str) -> tuple[int, str] | _Literal:
        """Where `key` lives: (scope ident, key) of a blackboard entry, or a bound literal."""
        if key.startswith("@"):
            scope = self
            while scope.parent is not None:
                scope = scope.parent
            return (scope.ident, key[1:])
        if self.parent is not None:
            if key in self.literals:
                return self.literals[key]
            if key in self.aliases:
                return self.parent.slot(self.aliases[key])
            if self.autoremap and not key.startswith("_"):
                return self.parent.slot(key)
        return (self.ident, key)


class ValueChecker:
    """Walks one main tree of a checked document; `run()` raises the first TreeError."""

    def __init__(self, document: TreeDocument, registry: NodeRegistry) -> None:
        self.document = document
        self.registry = registry
        self.checker = Checker(document.source, registry)
        self.root = _Scope(0)
        self.scopes = 1
        self.written: set[tuple[int, str]] = {(0, key.lstrip("@")) for key in registry.provided}
        self.written_literals: dict[tuple[int, str], list[_Literal]] = {}
        self.unknown_writes = False      # a write whose key is only known in flight (output_key="{k}")

    def run(self, main: str) -> None:
        self.element(self.document.trees[main].root, self.root)

    # The walk ------------------------------------------------------------------------------
    def element(self, element: XmlElement, scope: _Scope) -> None:
        node_id, spec = self.checker.resolve(element)
        if spec is None:
            self.subtree(element, node_id, scope)
            return
        self.node(element, node_id, spec, scope)
        for child in element.children:
            self.element(child, scope)

    def node(self, element: XmlElement, node_id: str, spec: NodeSpec, scope: _Scope) -> None:
        label = node_id if element.attrs.get("name", node_id) == node_id else f"{node_id} {element.attrs['name']!r}"
        resolved: dict[str, str] = {}
        via: dict[str, _Literal] = {}
        names_entries = getattr(spec.cls, "ENTRY_PORTS", ())   # e.g. WasEntryUpdated: unset is an answer
        for port in spec.ports:
            if port.name in names_entries:
                continue
            raw = element.attrs.get(port.name, None if port.required else port.default)
            if raw is None or not is_reference(raw):
                if raw is not None and port.name in element.attrs:
                    resolved[port.name] = raw
                continue
            key = reference_key(raw)
            if port.direction == "output":
                self.write(scope, key)
                continue
            target = scope.slot(key)
            if isinstance(target, _Literal):
                self.check_literal(element, label, port, raw, target)
                resolved[port.name], via[port.name] = target.value, target
                continue
            if target not in self.written and not self.unknown_writes:
                raise self.checker.error(element, self.unwritten(label, port.name, raw, key, scope))
            for literal in self.written_literals.get(target, ()):
                self.check_literal(element, label, port, raw, literal)
        writes = getattr(spec.cls, "blackboard_writes", None)
        if writes is not None:
            keys = writes({k: v for k, v in element.attrs.items() if k not in _SKIP_ATTRIBUTES})
            if keys is None:
                self.unknown_writes = True
            for key, value in (keys or {}).items():
                slot = self.write(scope, key)
                if slot is not None and value is not None and not is_reference(value):
                    self.written_literals.setdefault(slot, []).append(_Literal(key, value, element.line, label))
        for key in script_keys(element, spec)[0]:
            self.write(scope, key)
        if via and spec.kind in ("Action", "Condition") and len(resolved) == len(
                [k for k in element.attrs if k not in _SKIP_ATTRIBUTES]):
            self.construct(element, label, spec, resolved, via)

    def write(self, scope: _Scope, key: str) -> tuple[int, str] | None:
        target = scope.slot(key)
        if isinstance(target, _Literal):
            return None       # a key bound to a literal stays that literal inside the SubTree
        self.written.add(target)
        return target

    def subtree(self, element: XmlElement, tree_id: str, scope: _Scope) -> None:
        model = self.document.subtree_models.get(tree_id)
        remapping = {k: v for k, v in element.attrs.items() if not k.startswith("_") and k not in ("ID", "name")}
        autoremap = convert_literal(element.attrs.get("_autoremap", "false"), bool)
        label = f"SubTree {tree_id!r}"
        if model is None:
            used = self.keys_used(tree_id, set())
            for name in remapping:
                if name not in used:
                    hint = suggest(name, sorted(used)) or (
                        f"; it uses {', '.join(sorted(used))}" if used else "; it reads no blackboard keys")
                    raise self.checker.error(element, f"{label}: port {name!r} is not used by BehaviorTree "
                                                      f"{tree_id!r}{hint}")
        elif not autoremap:
            for port, default in model.ports.items():     # BT.CPP: an unremapped port takes its default
                if port not in remapping and default is not None:
                    remapping[port] = default
        inner = _Scope(self.scopes, scope, autoremap=autoremap, tree_id=tree_id, line=element.line)
        self.scopes += 1
        for name, value in remapping.items():
            if value == "{=}":
                inner.aliases[name] = name
            elif is_reference(value):
                inner.aliases[name] = reference_key(value)
            else:
                inner.literals[name] = _Literal(name, value, element.line, label)
        self.element(self.document.trees[tree_id].root, inner)

    # Messages and checks -------------------------------------------------------------------
    def check_literal(self, element: XmlElement, label: str, port, raw: str, literal: _Literal) -> None:
        try:
            check_value(port, literal.value)
        except ValueError as exc:
            raise self.checker.error(literal.line, f"{literal.origin} sets {literal.key}={literal.value!r}, which "
                                                   f"reaches {label} port {port.name!r} (line {element.line}) "
                                                   f"and {exc}") from None

    def construct(self, element: XmlElement, label: str, spec: NodeSpec, resolved: dict[str, str],
                  via: dict[str, _Literal]) -> None:
        """Build the leaf with the literals it will read, so its own checks (FlyLeg: one of
        distance or duration) run now and not in flight."""
        try:
            spec.cls(name=element.attrs.get("name", spec.id), **resolved)
        except PortError as exc:
            literal = next(iter(via.values()))
            given = ", ".join(f"{v.key}={v.value!r}" for v in via.values())
            raise self.checker.error(literal.line, f"{exc} (with {given} from {literal.origin}, read on line "
                                                   f"{element.line})") from None

    def unwritten(self, label: str, port: str, raw: str, key: str, scope: _Scope) -> str:
        message = f"{label}: port {port!r} reads {raw}, which nothing writes before it"
        inner = scope
        while inner.parent is not None and not key.startswith("@"):
            if key in inner.aliases or key in inner.literals:
                break
            if not inner.autoremap or key.startswith("_"):
                return (f"{message}: SubTree {inner.tree_id!r} (line {inner.line}) does not remap {key!r}; give "
                        f'it as {key}="..." there or in the TreeNodesModel')
            inner = inner.parent
        return f"{message}; set it first (SetBlackboard, an output port, or SubTree remapping)"

    def keys_used(self, tree_id: str, seen: set[str]) -> set[str]:
        """The keys BehaviorTree `tree_id` refers to, with those of SubTrees that share its
        keys by _autoremap."""
        if tree_id in seen:
            return set()
        seen.add(tree_id)
        used: set[str] = set()
        for element in walk_elements(self.document.trees[tree_id].root):
            for name, value in element.attrs.items():
                if name in _SKIP_ATTRIBUTES:
                    continue
                if is_reference(value) and value != "{=}":
                    used.add(reference_key(value))
                elif value == "{=}":
                    used.add(name)
            if element.tag == "SubTree":
                if convert_literal(element.attrs.get("_autoremap", "false"), bool):
                    used |= self.keys_used(element.attrs["ID"], seen)
                continue
            _, spec = self.checker.resolve(element)
            if spec is None:
                continue
            for port in spec.ports:
                if port.name not in element.attrs and isinstance(port.default, str) and is_reference(port.default):
                    used.add(reference_key(port.default))
            writes = getattr(spec.cls, "blackboard_writes", None)
            if writes is not None:
                used |= set(writes({k: v for k, v in element.attrs.items() if k not in _SKIP_ATTRIBUTES}) or ())
            written, read = script_keys(element, spec)
            used |= written | read
        return {k for k in used if not k.startswith("@")}


def script_keys(element: XmlElement, spec: NodeSpec) -> tuple[frozenset[str], frozenset[str]]:
    """(keys written, names read) by the scripts of an element: a Script-like node's code
    ports and the pre- and post-condition attributes. A script that does not parse is the
    checker's to report; it counts for nothing here."""
    sources = [element.attrs[p] for p in getattr(spec.cls, "SCRIPT_PORTS", ()) if p in element.attrs]
    sources += [element.attrs[a] for a in SCRIPT_ATTRIBUTES if a in element.attrs]
    written: set[str] = set()
    read: set[str] = set()
    for source in sources:
        if is_reference(source):
            continue
        try:
            w, r = parse_script(source).keys()
        except ScriptError:
            continue
        written |= w
        read |= r
    return frozenset(written), frozenset(read)


def check_values(document: TreeDocument, registry: NodeRegistry, main: str) -> None:
    """Raise TreeError for the first value or blackboard key of tree `main` that would
    fail in flight (see the module docstring)."""
    ValueChecker(document, registry).run(main)
