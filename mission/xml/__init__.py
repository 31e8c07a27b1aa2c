"""BehaviorTree.CPP v4 XML (the format Groot2 edits): load, validate, export, render.

Modules by job: `parse` (safe reading into elements), `check` (structure, node IDs,
ports, SubTrees), `build` (py_trees construction), `export` (XML and palette writing),
`render` (text and DOT drawings), `values` (what reaches each port through SubTrees and
`{key}`s, checked before flight), `flight` (the flight state each leaf needs, followed
from the ground through the built tree, checked before flight).

Loading is safe: the text is parsed by defusedxml with DTDs (and so entities, internal or
external) forbidden, nothing in it is executed or imported, and size, element count,
nesting depth and SubTree expansion are bounded. Every mistake is a `TreeError` whose
message is one sentence: "<file>: line <n>: <what is wrong>".

Supported: `<root BTCPP_format="4" main_tree_to_execute="...">` (without BTCPP_format: a
`TreeWarning`, as BT.CPP warns; other attributes of <root> and <BehaviorTree> are ignored,
as BT.CPP ignores them), any number of `<BehaviorTree ID="...">`, one `<TreeNodesModel>`
(its SubTree port lists are used to check SubTree instances; node models are informative,
the registry is authoritative), compact (`<Sequence>`) and explicit (`<Control
ID="Sequence">`) node forms, `name`, `_description`, the pre/post-condition scripts
(`_skipIf`, `_successIf`, `_failureIf`, `_while`, `_onSuccess`, `_onFailure`, `_onHalted`,
`_post`, parsed on load by mission.bt.script), SubTree remapping with `{key}`, `{=}`,
literals and `_autoremap`; `" {k} "` is the reference `{k}`. Rejected with a clear
message: `<include>` and BT.CPP 3's `SequenceStar`.
"""

from mission.xml.build import (MAX_NODES, MAX_TREE_DEPTH, build_tree, check_loops, checked_document, load_charts,
                               load_tree)
from mission.xml.check import TreeDefinition, TreeDocument, TreeWarning, parse_document
from mission.xml.export import export_tree, tree_nodes_model
from mission.xml.flight import check_flight_states
from mission.xml.parse import MAX_BYTES, MAX_DEPTH, MAX_ELEMENTS, TreeError, XmlElement
from mission.xml.render import count_nodes, render_tree, to_dot
from mission.xml.values import check_values

__all__ = ["TreeError", "TreeWarning", "TreeDocument", "TreeDefinition", "XmlElement", "parse_document", "build_tree", "check_loops", "load_tree", "load_charts",
           "check_values", "check_flight_states", "checked_document", "export_tree", "tree_nodes_model", "to_dot", "render_tree", "count_nodes",
           "MAX_BYTES", "MAX_ELEMENTS", "MAX_DEPTH", "MAX_NODES", "MAX_TREE_DEPTH"]
