"""A cosearch tree as BehaviorTree.CPP 4.10 instantiates it, for Groot2: every node's UID,
path and subtree instance, and the XML its Groot2 publisher sends (WriteTreeToXML with
metadata and built-in models).

The facts this follows (src/xml_parsing.cpp, src/bt_factory.cpp):

* UIDs count from 1 in creation order: depth first, pre-order, a SubTree's own tree
  created where the SubTree node is met (so a subtree's nodes take the UIDs right after
  its SubTree node's).
* Each subtree instance (the main tree first, then each SubTree in the order met) holds
  its own nodes in creation order; the status buffer lists the instances in that order.
* A node's path is its subtree's prefix plus its instance name (the `name` attribute, or
  its ID), with `::UID` added when the name is the ID. A subtree instance is named
  `parent/name`, or `parent/ID::UID` when its SubTree has no name; the main tree's is "".
* The XML: one `<BehaviorTree ID _fullpath>` per subtree instance (not per ID), each node
  with `name` (a SubTree with `ID` and `_fullpath` instead), `_uid`, its input ports as
  the tree gave them plus the defaults of the unset ones, its output ports, and its
  `_skipIf`... scripts; then a TreeNodesModel of every registered node.

BT.CPP keeps ports in hash maps, so its attribute order is an accident of libstdc++:
XML attribute order carries no meaning, and the tests compare the canonical form.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from xml.sax.saxutils import escape

from py_trees.behaviour import Behaviour

from behaviours.base import Port, PortsMixin, is_reference, type_name
from mission.bt import SubTree, conditions_of
from mission.registry import NodeRegistry
from mission.xml.check import DEFAULT_TREE_ID
from mission.xml.export import attribute, element

__all__ = ["GrootNode", "GrootSubtree", "GrootTree"]

_INDENT = "    "
# Where BT.CPP 4.10's own manifests say more than cosearch's registry: the SubTree model,
# the ports that are both input and output, and a node registered as an Action.
_SUBTREE_MODEL = ('<SubTree ID="SubTree">', '<input_port name="_autoremap" type="bool" default="false">'
                  'If true, all the ports with the same name will be remapped</input_port>', "</SubTree>")
_INOUT = {("LoopBool", "queue"), ("LoopDouble", "queue"), ("LoopInt", "queue"), ("LoopString", "queue"),
          ("SetBlackboard", "output_key")}
_KIND = {"WasEntryUpdated": "Action"}


@dataclass(frozen=True)
class GrootNode:
    """One node as BT.CPP numbers it."""

    uid: int
    node: Behaviour
    tag: str                  # the registration name: the XML element ("SubTree" for a SubTree)
    type_id: str              # the registration ID, or a SubTree's tree ID
    path: str                 # TreeNode::fullPath()
    parent: "GrootNode | None"
    subtree: str              # the instance name of the subtree instance it belongs to


@dataclass
class GrootSubtree:
    """One subtree instance (BT::Tree::Subtree): its tree ID, instance name and nodes."""

    tree_id: str
    instance_name: str
    nodes: list[GrootNode] = field(default_factory=list)

    @property
    def name(self) -> str:
        """The name Groot2 asks its blackboard by: the instance name, the tree ID for the main tree."""
        return self.instance_name or self.tree_id


class GrootTree:
    """UIDs, paths and the Groot2 XML of the tree under `root`.

    `registry` names each node's class (its XML ID) and holds the TreeNodesModel. Raises
    ValueError for a node whose class is not registered, as the XML export does."""

    def __init__(self, root: Behaviour, registry: NodeRegistry, tree_id: str | None = None) -> None:
        self.root = root
        self.registry = registry
        self.main_id = tree_id or getattr(root, "bt_tree_id", None) or DEFAULT_TREE_ID
        self.subtrees: list[GrootSubtree] = []
        self.nodes: list[GrootNode] = []            # by UID - 1
        self._by_object: dict[int, GrootNode] = {}
        self._create(self.main_id, "", "", root, None)

    # Creation order ----------------------------------------------------------------------
    def _create(self, tree_id: str, instance: str, prefix: str, root: Behaviour, parent: GrootNode | None) -> None:
        subtree = GrootSubtree(tree_id, instance)
        self.subtrees.append(subtree)
        self._step(root, subtree, prefix, parent)

    def _step(self, node: Behaviour, subtree: GrootSubtree, prefix: str, parent: GrootNode | None) -> None:
        uid = len(self.nodes) + 1
        if uid > 0xFFFF:
            raise ValueError("the tree has more than 65,535 nodes: Groot2's UIDs are 16-bit")
        if isinstance(node, SubTree):
            tag, type_id = "SubTree", node.tree_id
        else:
            tag = self.registry.id_of(node)
            if tag is None:
                raise ValueError(f"cannot show {type(node).__name__} {node.name!r} in Groot2: its class is not "
                                 "registered")
            type_id = tag
        path = prefix + node.name + (f"::{uid}" if node.name == type_id else "")
        entry = GrootNode(uid, node, tag, type_id, path, parent, subtree.instance_name)
        self.nodes.append(entry)
        self._by_object[id(node)] = entry
        subtree.nodes.append(entry)
        if isinstance(node, SubTree):
            own = node.name if node.named else f"{node.tree_id}::{uid}"
            instance = f"{subtree.instance_name}/{own}" if subtree.instance_name else own
            self._create(node.tree_id, instance, instance + "/", node.decorated, entry)
        else:
            for child in node.children:
                self._step(child, subtree, prefix, entry)

    # Look-ups ----------------------------------------------------------------------------
    def of(self, node: Behaviour) -> GrootNode | None:
        """The entry of a node of this tree (None for a node elsewhere: a chart's activity)."""
        return self._by_object.get(id(node))

    def uid(self, node: Behaviour) -> int:
        return self._by_object[id(node)].uid

    def by_uid(self, uid: int) -> GrootNode | None:
        return self.nodes[uid - 1] if 1 <= uid <= len(self.nodes) else None

    def status_order(self) -> Iterator[GrootNode]:
        """The nodes in the order of Groot2's status buffer: by subtree instance, then creation."""
        for subtree in self.subtrees:
            yield from subtree.nodes

    def subtree(self, name: str) -> GrootSubtree | None:
        """The subtree instance Groot2 names `name` (its instance name; the main tree's ID)."""
        return next((s for s in self.subtrees if s.name == name), None)

    def scope_node(self, subtree: GrootSubtree) -> Behaviour:
        """A node whose blackboard scope is the subtree instance's (its root)."""
        return subtree.nodes[0].node

    # XML ---------------------------------------------------------------------------------
    def xml(self) -> str:
        """WriteTreeToXML(tree, add_metadata=true, add_builtin_models=true)."""
        lines = ['<root BTCPP_format="4">']
        for subtree in self.subtrees:
            lines.append(f'{_INDENT}<BehaviorTree{attribute("ID", subtree.tree_id)}{attribute("_fullpath", subtree.instance_name)}>')
            self._write(subtree.nodes[0], 2, lines)
            lines.append(f"{_INDENT}</BehaviorTree>")
        lines.append(f"{_INDENT}<TreeNodesModel>")
        specs = {spec.id: spec for spec in self.registry}
        for node_id in sorted([*specs, "SubTree"], key=str.encode):
            if node_id == "SubTree":
                lines.append(f"{_INDENT * 2}{_SUBTREE_MODEL[0]}")
                lines.append(f"{_INDENT * 3}{_SUBTREE_MODEL[1]}")
                lines.append(f"{_INDENT * 2}{_SUBTREE_MODEL[2]}")
            else:
                spec = specs[node_id]
                lines.extend(_model(_KIND.get(node_id, spec.kind), node_id, spec.ports, 2))
        lines.append(f"{_INDENT}</TreeNodesModel>")
        lines.append("</root>")
        return "\n".join(lines) + "\n"

    def _write(self, entry: GrootNode, depth: int, out: list[str]) -> None:
        node = entry.node
        pad = _INDENT * depth
        if isinstance(node, SubTree):
            attrs = attribute("ID", node.tree_id) + attribute("_fullpath", entry.path) + attribute("_uid", entry.uid)
            attrs += "".join(attribute(k, v) for k, v in node.remapping.items())
        else:
            attrs = attribute("name", node.name) + attribute("_uid", entry.uid)
            attrs += "".join(attribute(k, v) for k, v in _ports(node, self.registry.get(entry.tag).ports))
        conditions = conditions_of(node)
        if conditions is not None:
            attrs += "".join(attribute(k, v) for k, v in conditions.sources.items())
        children = [] if isinstance(node, SubTree) else [self.of(c) for c in node.children]
        element(out, pad, entry.tag, attrs, children, lambda child: self._write(child, depth + 1, out))


def _ports(node: Behaviour, ports: tuple[Port, ...]) -> list[tuple[str, object]]:
    """The ports BT.CPP's config holds: the ones set, then each unset input's default (and
    an unset output's default when it is a reference)."""
    given = node.port_values() if isinstance(node, PortsMixin) else {}
    out = list(given.items())
    for port in ports:
        if port.name in given or port.required:
            continue
        if port.direction == "input" or is_reference(port.default):
            out.append((port.name, port.default))
    return out


def _model(kind: str, node_id: str, ports: tuple[Port, ...], depth: int) -> list[str]:
    pad = _INDENT * depth
    if not ports:
        return [f"{pad}<{kind}{attribute('ID', node_id)}/>"]
    lines = [f"{pad}<{kind}{attribute('ID', node_id)}>"]
    for port in ports:
        tag = "inout_port" if (node_id, port.name) in _INOUT else f"{port.direction}_port"
        attrs = attribute("name", port.name) + attribute("type", type_name(port.type))
        if not port.required:
            attrs += attribute("default", port.default)
        inner = escape(port.description)
        lines.append(f"{pad}{_INDENT}<{tag}{attrs}>{inner}</{tag}>" if inner else f"{pad}{_INDENT}<{tag}{attrs}/>")
    lines.append(f"{pad}</{kind}>")
    return lines
