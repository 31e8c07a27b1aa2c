"""BehaviorTree.CPP v4 XML (the format Groot2 edits): load, validate, export, render.

Loading is safe: the text is parsed by defusedxml with DTDs (and so entities, internal or
external) forbidden, nothing in it is executed or imported, and size, element count,
nesting depth and SubTree expansion are bounded. Every mistake is a `TreeError` whose
message is one sentence: "<file>: line <n>: <what is wrong>".

Supported: `<root BTCPP_format="4" main_tree_to_execute="...">`, any number of
`<BehaviorTree ID="...">`, one `<TreeNodesModel>` (its SubTree port lists are used to
check SubTree instances; node models are informative, the registry is authoritative),
compact (`<Sequence>`) and explicit (`<Control ID="Sequence">`) node forms, `name`,
`_description`, SubTree remapping with `{key}`, `{=}`, literals and `_autoremap`.
Rejected with a clear message: `<include>`, BT.CPP scripting attributes (`_skipIf`,
`_successIf`, `_failureIf`, `_while`, `_onSuccess`, `_onFailure`, `_onHalted`, `_post`).
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.etree.ElementTree import ParseError
from xml.sax.saxutils import escape

from defusedxml import DefusedXmlException
from defusedxml.ElementTree import DefusedXMLParser
from py_trees.behaviour import Behaviour
from py_trees.common import Status

from behaviours.base import (Port, PortError, PortsMixin, check_value, convert_literal, format_value, is_reference,
                             reference_key, type_name, unknown_port_message)
from mission.bt import Parallel, SubTree
from mission.registry import NodeRegistry, NodeSpec

__all__ = ["TreeError", "TreeDocument", "TreeDefinition", "XmlElement", "parse_document", "build_tree", "load_tree",
           "export_tree", "tree_nodes_model", "to_dot", "render_tree", "count_nodes",
           "MAX_BYTES", "MAX_ELEMENTS", "MAX_DEPTH", "MAX_NODES"]

MAX_BYTES = 1_000_000      # a mission tree is a few kB; this is generous
MAX_ELEMENTS = 20_000      # elements in the file
MAX_DEPTH = 64             # element nesting in the file
MAX_NODES = 10_000         # nodes after expanding every SubTree
MAX_TREE_DEPTH = 128       # node nesting after expanding every SubTree (py_trees ticks recursively)

SCRIPT_ATTRIBUTES = ("_skipIf", "_successIf", "_failureIf", "_while", "_onSuccess", "_onFailure", "_onHalted",
                     "_post")
EXPLICIT_TAGS = ("Action", "Condition", "Control", "Decorator")
RESERVED_TREE_TAGS = ("root", "BehaviorTree", "TreeNodesModel", "include")
DEFAULT_TREE_ID = "MainTree"
_KEY_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_POSITION = re.compile(r":\s*line \d+, column \d+\s*$")
INDENT = "    "


class TreeError(ValueError):
    """A behaviour-tree file is wrong; the message is one sentence with file and line."""


# --- parsing --------------------------------------------------------------------------


@dataclass
class XmlElement:
    """One element with the line it starts on."""

    tag: str
    attrs: dict[str, str]
    line: int
    children: list["XmlElement"] = field(default_factory=list)
    text: str = ""


class _Target:
    """A parser target that keeps line numbers and enforces the size limits."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.stack: list[XmlElement] = []
        self.root: XmlElement | None = None
        self.count = 0
        self.expat: Any = None

    def start(self, tag: str, attrs: dict[str, str]) -> None:
        line = self.expat.CurrentLineNumber
        self.count += 1
        if self.count > MAX_ELEMENTS:
            raise TreeError(f"{self.source}: line {line}: the file has more than {MAX_ELEMENTS} elements")
        if len(self.stack) >= MAX_DEPTH:
            raise TreeError(f"{self.source}: line {line}: elements are nested more than {MAX_DEPTH} deep")
        element = XmlElement(tag, dict(attrs), line)
        if self.stack:
            self.stack[-1].children.append(element)
        else:
            self.root = element
        self.stack.append(element)

    def end(self, tag: str) -> None:
        self.stack.pop()

    def data(self, text: str) -> None:
        if self.stack:
            self.stack[-1].text += text

    def close(self) -> XmlElement | None:
        return self.root


def _read(path_or_text: str | Path, source: str | None = None) -> tuple[str, str | bytes]:
    """(source name, content) for a path or XML text; with `source`, always text (bytes or
    str) named so, never a path (XML from a log must not name a file to read)."""
    if source is not None or isinstance(path_or_text, str) and path_or_text.lstrip().startswith("<"):
        name = source or "<string>"
        if not isinstance(path_or_text, (str, bytes)):
            raise TypeError(f"expected XML text for {name}, got {type(path_or_text).__name__}")
        size = len(path_or_text) if isinstance(path_or_text, bytes) else len(path_or_text.encode("utf-8", "replace"))
        if size > MAX_BYTES:
            raise TreeError(f"{name}: line 1: the XML is larger than the {MAX_BYTES} byte limit")
        return name, path_or_text
    path = Path(path_or_text)
    source = str(path)
    try:
        size = path.stat().st_size
        if size > MAX_BYTES:
            raise TreeError(f"{source}: line 1: the file is {size} bytes, larger than the {MAX_BYTES} byte limit")
        with path.open("rb") as handle:
            data = handle.read(MAX_BYTES + 1)
    except OSError as exc:
        raise TreeError(f"{source}: cannot read the file ({exc.strerror or exc})") from None
    if len(data) > MAX_BYTES:
        raise TreeError(f"{source}: line 1: the file is larger than the {MAX_BYTES} byte limit")
    return source, data


def _parse_xml(source: str, content: str | bytes) -> XmlElement:
    target = _Target(source)
    parser = DefusedXMLParser(target=target, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    target.expat = parser.parser
    try:
        parser.feed(content)
        root = parser.close()
    except DefusedXmlException:
        line = parser.parser.CurrentLineNumber
        raise TreeError(f"{source}: line {line}: DTDs and entity declarations are not allowed in a behaviour-tree "
                        f"file") from None
    except ParseError as exc:
        line = exc.position[0] if getattr(exc, "position", None) else parser.parser.CurrentLineNumber
        reason = _POSITION.sub("", str(exc))
        raise TreeError(f"{source}: line {line}: malformed XML ({reason})") from None
    if root is None:
        raise TreeError(f"{source}: line 1: the file has no XML element")
    return root


# --- the document model ---------------------------------------------------------------


@dataclass
class TreeDefinition:
    """One `<BehaviorTree ID=...>`."""

    id: str
    line: int
    root: XmlElement


@dataclass
class SubTreeModel:
    """A `<SubTree ID=...>` entry of the TreeNodesModel: its ports and their defaults."""

    id: str
    line: int
    ports: dict[str, str | None]


@dataclass
class TreeDocument:
    """A parsed and validated file: its trees, which one to run, and SubTree models."""

    source: str
    line: int
    trees: dict[str, TreeDefinition]
    main_tree_to_execute: str | None
    subtree_models: dict[str, SubTreeModel]

    def main_tree(self, override: str | None = None) -> str:
        """The ID of the tree to run: `override`, main_tree_to_execute or the only tree."""
        wanted = override or self.main_tree_to_execute
        if wanted is None:
            if len(self.trees) == 1:
                return next(iter(self.trees))
            raise TreeError(f"{self.source}: line {self.line}: the file has {len(self.trees)} BehaviorTrees and no "
                            f"main_tree_to_execute, so say which one to run")
        if wanted not in self.trees:
            raise TreeError(f"{self.source}: line {self.line}: main tree {wanted!r} is not defined"
                            f"{_suggest(wanted, list(self.trees))}")
        return wanted


def _suggest(name: str, known: list[str]) -> str:
    """"; did you mean 'X'?" for the nearest known name (ignoring case), or ""."""
    by_lower = {k.lower(): k for k in reversed(known)}
    close = difflib.get_close_matches(name.lower(), list(by_lower), n=1)
    return f"; did you mean {by_lower[close[0]]!r}?" if close else ""


class _Checker:
    """Validates a parsed document against a registry, one TreeError per mistake."""

    def __init__(self, source: str, registry: NodeRegistry) -> None:
        self.source = source
        self.registry = registry
        self.declared: set[str] = set()

    def error(self, element: XmlElement | int, message: str) -> TreeError:
        line = element if isinstance(element, int) else element.line
        return TreeError(f"{self.source}: line {line}: {message}")

    def document(self, root: XmlElement) -> TreeDocument:
        if root.tag != "root":
            raise self.error(root, f"the top element must be <root BTCPP_format=\"4\">, not <{root.tag}>")
        version = root.attrs.get("BTCPP_format")
        if version is None:
            raise self.error(root, 'the <root> element needs BTCPP_format="4" (BehaviorTree.CPP v4 format)')
        if version != "4":
            raise self.error(root, f'BTCPP_format="{version}" is not supported; this loader reads version 4')
        for name in root.attrs:
            if name not in ("BTCPP_format", "main_tree_to_execute") and not name.startswith("{"):
                raise self.error(root, f"unknown attribute {name!r} on <root>")
        trees: dict[str, TreeDefinition] = {}
        models: dict[str, SubTreeModel] = {}
        definitions = [c for c in root.children if c.tag == "BehaviorTree"]
        seen_model = False
        for child in root.children:
            if child.tag == "include":
                raise self.error(child, "<include> is not supported; put every BehaviorTree in this one file")
            if child.tag == "TreeNodesModel":
                if seen_model:
                    raise self.error(child, "only one <TreeNodesModel> is allowed")
                seen_model = True
                models = self.models(child)
            elif child.tag == "BehaviorTree":
                definition = self.definition(child, len(definitions))
                if definition.id in trees:
                    raise self.error(child, f"BehaviorTree {definition.id!r} is defined twice "
                                            f"(first on line {trees[definition.id].line})")
                trees[definition.id] = definition
            else:
                raise self.error(child, f"unexpected <{child.tag}> in <root>; expected <BehaviorTree> or "
                                        f"<TreeNodesModel>")
        if not trees:
            raise self.error(root, "the file defines no <BehaviorTree>")
        document = TreeDocument(self.source, root.line, trees, root.attrs.get("main_tree_to_execute"), models)
        for definition in trees.values():
            self.node(definition.root, document)
        self.check_subtree_graph(document)
        return document

    def models(self, element: XmlElement) -> dict[str, SubTreeModel]:
        models: dict[str, SubTreeModel] = {}
        for entry in element.children:
            node_id = entry.attrs.get("ID")
            if entry.tag not in (*EXPLICIT_TAGS, "SubTree"):
                raise self.error(entry, f"unexpected <{entry.tag}> in <TreeNodesModel>")
            if not node_id:
                raise self.error(entry, f"<{entry.tag}> in <TreeNodesModel> needs an ID")
            self.declared.add(node_id)
            if entry.tag == "SubTree":
                ports: dict[str, str | None] = {}
                for port in entry.children:
                    if port.tag in ("input_port", "output_port", "inout_port"):
                        name = port.attrs.get("name")
                        if not name:
                            raise self.error(port, f"<{port.tag}> of SubTree {node_id!r} needs a name")
                        ports[name] = port.attrs.get("default")
                models[node_id] = SubTreeModel(node_id, entry.line, ports)
        return models

    def definition(self, element: XmlElement, count: int) -> TreeDefinition:
        tree_id = element.attrs.get("ID")
        if tree_id is None:
            if count > 1:
                raise self.error(element, "a <BehaviorTree> needs an ID when the file has more than one")
            tree_id = DEFAULT_TREE_ID
        if not tree_id:
            raise self.error(element, "the ID of a <BehaviorTree> must not be empty")
        if tree_id in self.registry:
            raise self.error(element, f"BehaviorTree ID {tree_id!r} is the name of a registered node; rename the tree")
        for name in element.attrs:
            if name not in ("ID", "_description"):
                raise self.error(element, f"unknown attribute {name!r} on <BehaviorTree>")
        if len(element.children) != 1:
            raise self.error(element, f"BehaviorTree {tree_id!r} must have exactly one child node, "
                                      f"it has {len(element.children)}")
        self.no_text(element)
        return TreeDefinition(tree_id, element.line, element.children[0])

    def no_text(self, element: XmlElement) -> None:
        if element.text.strip():
            raise self.error(element, f"unexpected text {element.text.strip()[:40]!r} inside <{element.tag}>")

    def resolve(self, element: XmlElement) -> tuple[str, NodeSpec | None]:
        """(node ID, spec) of an element; spec is None for a SubTree."""
        if element.tag in RESERVED_TREE_TAGS:
            raise self.error(element, f"<{element.tag}> is not allowed inside a BehaviorTree")
        if element.tag in (*EXPLICIT_TAGS, "SubTree"):
            node_id = element.attrs.get("ID")
            if not node_id:
                raise self.error(element, f"<{element.tag}> needs an ID attribute naming the node")
            if element.tag == "SubTree":
                return node_id, None
        else:
            node_id = element.tag
            if "ID" in element.attrs:
                raise self.error(element, f"<{node_id}> must not have an ID attribute (only <Action ID=...>, "
                                          f"<Control ID=...> and the like do)")
        if node_id == "SubTree":
            raise self.error(element, '<SubTree> is written <SubTree ID="TreeName"/>')
        if node_id not in self.registry:
            candidates = [*self.registry.names(), "SubTree"]
            hint = _suggest(node_id, candidates)
            if not hint and node_id in self.declared:
                hint = " (it is declared in the TreeNodesModel but cosearch has no such node)"
            elif not hint:
                hint = "; `cosearch tree nodes` lists the registered nodes"
            raise self.error(element, f"unknown node {node_id!r}{hint}")
        spec = self.registry.get(node_id)
        if element.tag in EXPLICIT_TAGS and element.tag != spec.kind:
            raise self.error(element, f"{node_id} is a {spec.kind}, not a <{element.tag}>")
        return node_id, spec

    def node(self, element: XmlElement, document: TreeDocument) -> None:
        node_id, spec = self.resolve(element)
        self.no_text(element)
        if spec is None:
            self.subtree(element, node_id, document)
            return
        count = len(element.children)
        if not spec.accepts(count):
            if spec.children == "0":
                message = f"{node_id} is {_article(spec.kind)} {spec.kind} and must not have child nodes, it has {count}"
            elif spec.children == "1":
                message = f"{node_id} is a Decorator and must have exactly one child node, it has {count}"
            else:
                message = f"{node_id} is a Control and must have at least one child node"
            raise self.error(element, message)
        self.ports(element, node_id, spec)
        for child in element.children:
            self.node(child, document)

    def ports(self, element: XmlElement, node_id: str, spec: NodeSpec) -> dict[str, Any]:
        label = node_id if element.attrs.get("name", node_id) == node_id else f"{node_id} {element.attrs['name']!r}"
        values: dict[str, Any] = {}
        for name, value in element.attrs.items():
            if name in ("name", "_description") or (name == "ID" and element.tag in EXPLICIT_TAGS):
                continue
            self.reserved_attribute(element, label, name)
            port = spec.port(name)
            if port is None:
                raise self.error(element, unknown_port_message(label, name, [p.name for p in spec.ports]))
            try:
                values[name] = check_value(port, value)
            except ValueError as exc:
                raise self.error(element, f"{label}: port {name!r} {exc}") from None
        for port in spec.ports:
            if port.required and port.name not in element.attrs:
                raise self.error(element, f"{label}: port {port.name!r} is required but not set")
        if spec.cls is Parallel:
            children = len(element.children)
            for name in ("success_count", "failure_count"):
                value = values.get(name, spec.port(name).default)  # type: ignore[union-attr]
                if isinstance(value, int) and Parallel.threshold(value, children) > children:
                    raise self.error(element, f"{label}: {name} {value} needs at least "
                                              f"{Parallel.threshold(value, children)} children, it has {children}")
        return values

    def reserved_attribute(self, element: XmlElement, label: str, name: str) -> None:
        if name in SCRIPT_ATTRIBUTES:
            raise self.error(element, f"{label}: attribute {name!r} is BT.CPP scripting (a pre- or post-condition), "
                                      f"which cosearch does not support")
        if name.startswith("_") or name.startswith("{") or name == "ID":
            raise self.error(element, f"{label}: unknown attribute {name!r}")

    def subtree(self, element: XmlElement, tree_id: str, document: TreeDocument) -> None:
        if element.children:
            raise self.error(element, f'<SubTree ID="{tree_id}"> must not have child nodes; its nodes are in '
                                      f'<BehaviorTree ID="{tree_id}">')
        if tree_id not in document.trees:
            raise self.error(element, f"unknown subtree {tree_id!r}{_suggest(tree_id, list(document.trees))}")
        label = f"SubTree {tree_id!r}"
        autoremap = False
        remaps: list[str] = []
        for name, value in element.attrs.items():
            if name in ("ID", "name", "_description"):
                continue
            if name == "_autoremap":
                try:
                    autoremap = convert_literal(value, bool)
                except ValueError as exc:
                    raise self.error(element, f"{label}: _autoremap {exc}") from None
                continue
            self.reserved_attribute(element, label, name)
            if not _KEY_NAME.match(name):
                raise self.error(element, f"{label}: {name!r} is not a valid blackboard key name")
            if is_reference(value) and value != "{=}":
                try:
                    reference_key(value)
                except ValueError as exc:
                    raise self.error(element, f"{label}: port {name!r}: {exc}") from None
            remaps.append(name)
        model = document.subtree_models.get(tree_id)
        if model is not None:
            for name in remaps:
                if name not in model.ports:
                    raise self.error(element, unknown_port_message(label, name, list(model.ports)))
            for name, default in model.ports.items():
                if name not in remaps and default is None and not autoremap:
                    raise self.error(element, f"{label}: port {name!r} is declared in the TreeNodesModel without "
                                              f"a default, so it must be remapped")

    def check_subtree_graph(self, document: TreeDocument) -> None:
        """No SubTree may include itself, directly or not."""
        uses: dict[str, list[XmlElement]] = {tree_id: [] for tree_id in document.trees}
        for tree_id, definition in document.trees.items():
            for element in _walk(definition.root):
                if element.tag == "SubTree":
                    uses[tree_id].append(element)
        state: dict[str, int] = {}   # 1 = on the current path, 2 = done

        def visit(tree_id: str, path: list[str]) -> None:
            state[tree_id] = 1
            for element in uses[tree_id]:
                target = element.attrs["ID"]
                if state.get(target) == 1:
                    cycle = " -> ".join([*path[path.index(target):], target])
                    raise self.error(element, f"SubTree {target!r} includes itself ({cycle})")
                if state.get(target) is None:
                    visit(target, [*path, target])
            state[tree_id] = 2

        for tree_id in document.trees:
            if tree_id not in state:
                visit(tree_id, [tree_id])


def _article(word: str) -> str:
    return "an" if word[0] in "AEIOU" else "a"


def _walk(element: XmlElement) -> Iterator[XmlElement]:
    stack = [element]
    while stack:
        current = stack.pop()
        yield current
        stack.extend(reversed(current.children))


def parse_document(path_or_text: str | Path | bytes, registry: NodeRegistry, source: str | None = None
                   ) -> TreeDocument:
    """Read, parse and validate a BT.CPP v4 file (or XML text) without building it.
    With `source`, `path_or_text` is the XML itself (str or bytes) and errors name `source`."""
    source, content = _read(path_or_text, source)
    root = _parse_xml(source, content)
    return _Checker(source, registry).document(root)


# --- building -------------------------------------------------------------------------


def _expanded_size(document: TreeDocument, tree_id: str, memo: dict[str, tuple[int, int]]) -> tuple[int, int]:
    """(nodes, depth) of `tree_id` with every SubTree expanded, without building it."""
    if tree_id in memo:
        return memo[tree_id]

    def measure(element: XmlElement) -> tuple[int, int]:
        if element.tag == "SubTree":
            nodes, depth = _expanded_size(document, element.attrs["ID"], memo)
            return nodes + 1, depth + 1
        nodes, depth = 1, 0
        for child in element.children:
            n, d = measure(child)
            nodes, depth = nodes + n, max(depth, d)
        return nodes, depth + 1

    memo[tree_id] = measure(document.trees[tree_id].root)
    return memo[tree_id]


def build_tree(document: TreeDocument, registry: NodeRegistry, main_tree: str | None = None) -> Behaviour:
    """Build the py_trees tree of a validated document; returns its root behaviour."""
    main = document.main_tree(main_tree)
    nodes, depth = _expanded_size(document, main, {})
    line = document.trees[main].line
    if nodes > MAX_NODES:
        raise TreeError(f"{document.source}: line {line}: tree {main!r} expands to {nodes} nodes, more than the "
                        f"limit of {MAX_NODES}")
    if depth > MAX_TREE_DEPTH:
        raise TreeError(f"{document.source}: line {line}: tree {main!r} nests {depth} nodes deep, more than the "
                        f"limit of {MAX_TREE_DEPTH}")
    checker = _Checker(document.source, registry)

    def build(element: XmlElement) -> Behaviour:
        node_id, spec = checker.resolve(element)
        name = element.attrs.get("name")
        if spec is None:
            model = document.subtree_models.get(node_id)
            remapping = {k: v for k, v in element.attrs.items() if not k.startswith("_") and k not in ("ID", "name")}
            autoremap = convert_literal(element.attrs.get("_autoremap", "false"), bool)
            if model is not None and not autoremap:
                # BT.CPP: a model port the instance does not remap takes the model's default
                for port, default in model.ports.items():
                    if port not in remapping and default is not None:
                        remapping[port] = default
            node: Behaviour = SubTree(node_id, build(document.trees[node_id].root), name=name,
                                      autoremap=autoremap, remapping=remapping)
            problem = _constant_problem(node)
            if problem is not None:
                raise checker.error(element, problem)
        else:
            ports = {k: v for k, v in element.attrs.items() if k not in ("name", "ID", "_description")}
            children = [build(child) for child in element.children]
            try:
                node = spec.build(name if name is not None else node_id, children, ports)
            except PortError as exc:
                raise checker.error(element, str(exc)) from None
        if "_description" in element.attrs:
            node.bt_description = element.attrs["_description"]  # type: ignore[attr-defined]
        return node

    root = build(document.trees[main].root)
    root.bt_tree_id = main  # type: ignore[attr-defined]  # export_tree keeps the tree's ID
    return root


def _constant_problem(subtree: SubTree) -> str | None:
    """A literal SubTree port that a leaf of the subtree reads through `{key}` is checked
    against that leaf's typed port (type and bounds) when the tree loads, as a literal
    written on the leaf itself would be: a bad value fails here, in one sentence, rather
    than mid-mission. Nested SubTrees check their own."""
    constants = {k: v for k, v in subtree.remapping.items() if not is_reference(v)}
    stack = list(subtree.decorated.iterate()) if constants else []
    for node in stack:
        if isinstance(node, SubTree) or not isinstance(node, PortsMixin):
            continue
        for port in node.PORTS:
            raw = node.port_values().get(port.name)
            if not is_reference(raw) or raw == "{=}":
                continue
            key = reference_key(raw)
            if key in constants:
                try:
                    check_value(port, constants[key])
                except ValueError as exc:
                    return (f"SubTree {subtree.tree_id!r} port {key!r} = {constants[key]!r}: {node.name}'s port "
                            f"{port.name!r} {exc}")
    return None


def load_tree(path_or_text: str | Path | bytes, registry: NodeRegistry, main_tree: str | None = None,
              source: str | None = None) -> Behaviour:
    """Load a BT.CPP v4 file (a path, or XML text starting with '<') into a py_trees tree;
    with `source`, `path_or_text` is XML text (str or bytes) named `source` in errors.

    Raises TreeError (one sentence with file and line) for anything wrong in the file."""
    return build_tree(parse_document(path_or_text, registry, source), registry, main_tree)


# --- export ---------------------------------------------------------------------------


def _attr(name: str, value: Any) -> str:
    text = escape(format_value(value), {'"': "&quot;", "\n": "&#10;", "\r": "&#13;", "\t": "&#9;"})
    return f' {name}="{text}"'


def _text(value: str) -> str:
    return escape(value)


class _Exporter:
    def __init__(self, registry: NodeRegistry) -> None:
        self.registry = registry
        self.trees: dict[str, list[str] | None] = {}
        self.used: dict[str, NodeSpec] = {}
        self.subtree_keys: dict[str, list[tuple[str, ...]]] = {}
        self.first: dict[str, Behaviour] = {}   # the first instance's subtree root per ID

    def node_id(self, node: Behaviour) -> str:
        node_id = self.registry.id_of(node)
        if node_id is None:
            raise ValueError(f"cannot export {type(node).__name__} {node.name!r}: its class is not registered")
        return node_id

    def tree(self, tree_id: str, root: Behaviour) -> None:
        if tree_id in self.registry:
            raise ValueError(f"cannot export tree {tree_id!r}: a registered node has that name")
        self.trees[tree_id] = None  # on the path: a SubTree with this ID inside it is a cycle
        lines: list[str] = []
        self.node(root, 2, lines)
        self.trees[tree_id] = lines

    def node(self, node: Behaviour, depth: int, out: list[str]) -> None:
        pad = INDENT * depth
        node_id = self.node_id(node)
        description = getattr(node, "bt_description", None)
        if isinstance(node, SubTree):
            attrs = _attr("ID", node.tree_id)
            if node.name != node.tree_id:
                attrs += _attr("name", node.name)
            for key, value in node.remapping.items():
                attrs += _attr(key, value)
            if node.autoremap:
                attrs += _attr("_autoremap", True)
            if description is not None:
                attrs += _attr("_description", description)
            out.append(f"{pad}<SubTree{attrs}/>")
            self.subtree_keys.setdefault(node.tree_id, []).append(tuple(node.remapping))
            self.subtree(node)
            return
        spec = self.registry.get(node_id)
        if not spec.builtin:
            self.used[node_id] = spec
        attrs = _attr("name", node.name) if node.name != node_id else ""
        values = node.port_values() if isinstance(node, PortsMixin) else {}
        for port in spec.ports:
            if port.name in values:
                attrs += _attr(port.name, values[port.name])
        if description is not None:
            attrs += _attr("_description", description)
        children = list(node.children)
        if not children:
            out.append(f"{pad}<{node_id}{attrs}/>")
            return
        out.append(f"{pad}<{node_id}{attrs}>")
        for child in children:
            self.node(child, depth + 1, out)
        out.append(f"{pad}</{node_id}>")

    def subtree(self, node: SubTree) -> None:
        tree_id = node.tree_id
        if tree_id not in self.trees:
            self.first[tree_id] = node.decorated
            self.tree(tree_id, node.decorated)
        elif self.trees[tree_id] is None:
            raise ValueError(f"cannot export SubTree {tree_id!r}: it contains itself")
        elif node.decorated is not self.first[tree_id] and (
                self.standalone(tree_id, node.decorated) != self.standalone(tree_id, self.first[tree_id])):
            raise ValueError(f"cannot export: two SubTree nodes with ID {tree_id!r} hold different trees")

    def standalone(self, tree_id: str, root: Behaviour) -> dict[str, list[str] | None]:
        probe = _Exporter(self.registry)
        probe.tree(tree_id, root)
        return probe.trees

    def model(self) -> list[str]:
        lines = [f"{INDENT}<TreeNodesModel>"]
        for node_id in sorted(self.used):
            lines.extend(_model_entry(self.used[node_id], 2))
        for tree_id, key_sets in self.subtree_keys.items():
            # Only when every instance remaps the same ports: a model makes them mandatory.
            if key_sets[0] and all(set(keys) == set(key_sets[0]) for keys in key_sets):
                lines.append(f"{INDENT * 2}<SubTree{_attr('ID', tree_id)}>")
                lines.extend(f"{INDENT * 3}<input_port{_attr('name', key)}/>" for key in key_sets[0])
                lines.append(f"{INDENT * 2}</SubTree>")
        lines.append(f"{INDENT}</TreeNodesModel>")
        return lines


def _model_entry(spec: NodeSpec, depth: int) -> list[str]:
    pad = INDENT * depth
    lines = [f"{pad}<{spec.kind}{_attr('ID', spec.id)}>"]
    for port in spec.ports:
        lines.append(_port_entry(port, depth + 1))
    if spec.description:
        lines.append(f"{INDENT * (depth + 1)}<description>{_text(spec.description)}</description>")
    if len(lines) == 1:
        return [lines[0][:-1] + "/>"]
    lines.append(f"{pad}</{spec.kind}>")
    return lines


def _port_entry(port: Port, depth: int) -> str:
    tag = "input_port" if port.direction == "input" else "output_port"
    attrs = _attr("name", port.name) + _attr("type", type_name(port.type))
    if not port.required:
        attrs += _attr("default", port.default)
    if port.description:
        return f"{INDENT * depth}<{tag}{attrs}>{_text(port.description)}</{tag}>"
    return f"{INDENT * depth}<{tag}{attrs}/>"


def export_tree(root: Behaviour, registry: NodeRegistry, tree_id: str | None = None) -> str:
    """The BT.CPP v4 XML of a tree (loaded or built in Python from registered classes),
    with every SubTree as its own BehaviorTree and a TreeNodesModel of the non-built-in
    nodes, so Groot2 can open it. Raises ValueError for a tree that cannot be written."""
    main = tree_id or getattr(root, "bt_tree_id", None) or DEFAULT_TREE_ID
    exporter = _Exporter(registry)
    exporter.tree(main, root)
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', f'<root BTCPP_format="4"{_attr("main_tree_to_execute", main)}>']
    for tree, body in exporter.trees.items():
        lines.append(f"{INDENT}<BehaviorTree{_attr('ID', tree)}>")
        lines.extend(body or [])
        lines.append(f"{INDENT}</BehaviorTree>")
    lines.extend(exporter.model())
    lines.append("</root>")
    return "\n".join(lines) + "\n"


def tree_nodes_model(registry: NodeRegistry) -> str:
    """A v4 file holding only the TreeNodesModel of every registered non-built-in node
    (the palette to import into Groot2)."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', '<root BTCPP_format="4">', f"{INDENT}<TreeNodesModel>"]
    for spec in sorted((s for s in registry if not s.builtin), key=lambda s: s.id):
        lines.extend(_model_entry(spec, 2))
    lines += [f"{INDENT}</TreeNodesModel>", "</root>"]
    return "\n".join(lines) + "\n"


# --- looking at a tree ----------------------------------------------------------------


def _display_id(node: Behaviour, registry: NodeRegistry | None) -> str:
    if isinstance(node, SubTree):
        return "SubTree"
    if registry is not None and (node_id := registry.id_of(node)) is not None:
        return node_id
    return getattr(type(node), "BT_ID", "") or type(node).__name__


def _port_text(node: Behaviour) -> list[str]:
    if isinstance(node, SubTree):
        parts = [f"ID={node.tree_id}"]
        parts += [f"{k}={format_value(v)}" for k, v in node.remapping.items()]
        if node.autoremap:
            parts.append("_autoremap=true")
        return parts
    if isinstance(node, PortsMixin):
        return [f"{k}={format_value(v)}" for k, v in node.port_values().items()]
    return []


_STATUS_MARK = {Status.SUCCESS: "✔", Status.FAILURE: "✘", Status.RUNNING: "…", Status.INVALID: "-"}


def render_tree(root: Behaviour, registry: NodeRegistry | None = None, show_status: bool = False) -> str:
    """A unicode drawing of the tree with each node's ID, name and port values."""
    lines: list[str] = []

    def label(node: Behaviour) -> str:
        node_id = _display_id(node, registry)
        text = node_id
        if node.name != node_id and not (isinstance(node, SubTree) and node.name == node.tree_id):
            text += f' "{node.name}"'
        ports = _port_text(node)
        if ports:
            text += "  " + " ".join(ports)
        if show_status:
            text = f"[{_STATUS_MARK[node.status]}] {text}"
        return text

    def walk(node: Behaviour, prefix: str, last: bool, top: bool) -> None:
        if top:
            lines.append(label(node))
            child_prefix = ""
        else:
            lines.append(f"{prefix}{'└── ' if last else '├── '}{label(node)}")
            child_prefix = prefix + ("    " if last else "│   ")
        for index, child in enumerate(node.children):
            walk(child, child_prefix, index == len(node.children) - 1, False)

    walk(root, "", True, True)
    return "\n".join(lines) + "\n"


def _dot_text(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')


_DOT_SHAPES = {"Control": "box", "Decorator": "octagon", "SubTree": "box3d", "Condition": "ellipse",
               "Action": "box"}


def to_dot(root: Behaviour, registry: NodeRegistry | None = None) -> str:
    """Graphviz DOT of the tree: one node per behaviour, labelled with ID, name and ports."""
    lines = ["digraph behaviour_tree {", '    graph [rankdir=TB, fontname="Helvetica"];',
             '    node [fontname="Helvetica", fontsize=11];']
    counter = 0

    def emit(node: Behaviour) -> str:
        nonlocal counter
        ident = f"n{counter}"
        counter += 1
        node_id = _display_id(node, registry)
        parts = [node_id]
        if node.name != node_id and not (isinstance(node, SubTree) and node.name == node.tree_id):
            parts.append(f'"{node.name}"')
        parts += _port_text(node)
        label = "\\n".join(_dot_text(p) for p in parts)
        kind = "SubTree" if isinstance(node, SubTree) else getattr(node, "KIND", "Action")
        style = ', style="rounded"' if kind == "Action" else ""
        lines.append(f'    {ident} [label="{label}", shape={_DOT_SHAPES.get(kind, "box")}{style}];')
        for child in node.children:
            lines.append(f"    {ident} -> {emit(child)};")
        return ident

    emit(root)
    lines.append("}")
    return "\n".join(lines) + "\n"


def count_nodes(root: Behaviour) -> int:
    """Number of behaviours in the tree."""
    return sum(1 for _ in root.iterate())
