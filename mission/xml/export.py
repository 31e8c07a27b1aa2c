"""Writing a py_trees tree back as BT.CPP v4 XML (every SubTree its own <BehaviorTree>, a
TreeNodesModel of the non-built-in nodes), and the palette file of a registry for Groot2."""

from __future__ import annotations

from typing import Any
from xml.sax.saxutils import escape

from py_trees.behaviour import Behaviour

from behaviours.base import Port, PortsMixin, format_value, type_name
from mission.bt import SubTree, conditions_of
from mission.registry import NodeRegistry, NodeSpec
from mission.xml.check import DEFAULT_TREE_ID

INDENT = "    "


def attribute(name: str, value: Any) -> str:
    """` name="value"`, the value as the XML writes a port value, escaped."""
    return _attr(name, value)


def element(out: list[str], pad: str, tag: str, attrs: str, children: list, write_child) -> None:
    """One element into `out`: `<tag attrs/>` when it has no children, else its opening
    line, each child written by `write_child(child)`, and its closing line."""
    if not children:
        out.append(f"{pad}<{tag}{attrs}/>")
        return
    out.append(f"{pad}<{tag}{attrs}>")
    for child in children:
        write_child(child)
    out.append(f"{pad}</{tag}>")


def _attr(name: str, value: Any) -> str:
    text = escape(format_value(value), {'"': "&quot;", "\n": "&#10;", "\r": "&#13;", "\t": "&#9;"})
    return f' {name}="{text}"'


def _text(value: str) -> str:
    return escape(value)


def _condition_attrs(node: Behaviour) -> str:
    conditions = conditions_of(node)
    return "".join(_attr(name, source) for name, source in conditions.sources.items()) if conditions else ""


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
            attrs += _condition_attrs(node)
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
        attrs += _condition_attrs(node)
        if description is not None:
            attrs += _attr("_description", description)
        element(out, pad, node_id, attrs, list(node.children), lambda child: self.node(child, depth + 1, out))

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


def tree_nodes_model(registry: NodeRegistry, include_builtin: bool = False) -> str:
    """A v4 file holding only the TreeNodesModel of every registered non-built-in node
    (the palette to import into Groot2); with `include_builtin`, BT.CPP's built-ins too,
    as BT.CPP's writeTreeNodesModelXMLToString(factory, true) writes them."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', '<root BTCPP_format="4">', f"{INDENT}<TreeNodesModel>"]
    for spec in sorted((s for s in registry if include_builtin or not s.builtin), key=lambda s: s.id):
        lines.extend(_model_entry(spec, 2))
    lines += [f"{INDENT}</TreeNodesModel>", "</root>"]
    return "\n".join(lines) + "\n"

