"""Looking at a built tree: a unicode drawing (optionally with statuses), Graphviz DOT, and
a node count."""

from __future__ import annotations

from py_trees.behaviour import Behaviour
from py_trees.common import Status

from behaviours.base import PortsMixin, format_value
from mission.bt import SubTree, conditions_of
from mission.registry import NodeRegistry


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
        conditions = conditions_of(node)
        if conditions is not None:
            parts += [f"{k}={v!r}" for k, v in conditions.sources.items()]
        return parts
    parts = []
    if isinstance(node, PortsMixin):
        parts = [f"{k}={format_value(v)}" for k, v in node.port_values().items()]
    conditions = conditions_of(node)
    if conditions is not None:
        parts += [f"{k}={v!r}" for k, v in conditions.sources.items()]
    return parts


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
