"""Building the py_trees tree of a checked `TreeDocument`: SubTree expansion (bounded in
nodes and depth), SubTree remapping with the TreeNodesModel's defaults, and each node's
construction through its registry spec."""

from __future__ import annotations

from pathlib import Path

from py_trees.behaviour import Behaviour

from behaviours.base import PortError, convert_literal
from mission.bt import SubTree, attach_conditions
from mission.registry import NodeRegistry
from mission.xml.check import SCRIPT_ATTRIBUTES, Checker, TreeDocument, parse_document, port_text
from mission.xml.parse import TreeError, XmlElement
from mission.xml.values import check_values

MAX_NODES = 10_000         # nodes after expanding every SubTree
MAX_TREE_DEPTH = 128       # node nesting after expanding every SubTree (py_trees ticks recursively)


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


def check_size(document: TreeDocument, main: str) -> None:
    """TreeError if tree `main` expands (every SubTree inlined) beyond MAX_NODES nodes or
    MAX_TREE_DEPTH levels; measured without building anything."""
    nodes, depth = _expanded_size(document, main, {})
    line = document.trees[main].line
    if nodes > MAX_NODES:
        raise TreeError(f"{document.source}: line {line}: tree {main!r} expands to {nodes} nodes, more than the "
                        f"limit of {MAX_NODES}")
    if depth > MAX_TREE_DEPTH:
        raise TreeError(f"{document.source}: line {line}: tree {main!r} nests {depth} nodes deep, more than the "
                        f"limit of {MAX_TREE_DEPTH}")


def build_tree(document: TreeDocument, registry: NodeRegistry, main_tree: str | None = None) -> Behaviour:
    """Build the py_trees tree of a validated document; returns its root behaviour. The
    values reaching ports through SubTrees and `{key}`s are not checked here:
    `checked_document` and `load_tree` do that before building."""
    main = document.main_tree(main_tree)
    check_size(document, main)
    checker = Checker(document.source, registry)

    def build(element: XmlElement) -> Behaviour:
        node_id, spec = checker.resolve(element)
        name = element.attrs.get("name")
        if spec is None:
            model = document.subtree_models.get(node_id)
            remapping = {k: port_text(v) for k, v in element.attrs.items()
                         if not k.startswith("_") and k not in ("ID", "name")}
            autoremap = convert_literal(element.attrs.get("_autoremap", "false"), bool)
            if model is not None and not autoremap:
                # BT.CPP: a model port the instance does not remap takes the model's default
                for port, default in model.ports.items():
                    if port not in remapping and default is not None:
                        remapping[port] = default
            node: Behaviour = SubTree(node_id, build(document.trees[node_id].root), name=name,
                                      autoremap=autoremap, remapping=remapping)
        else:
            ports = {k: port_text(v) for k, v in element.attrs.items()
                     if k not in ("name", "ID", "_description") and k not in SCRIPT_ATTRIBUTES}
            children = [build(child) for child in element.children]
            try:
                node = spec.build(name if name is not None else node_id, children, ports)
            except PortError as exc:
                raise checker.error(element, str(exc)) from None
        if hasattr(node, "enums"):
            node.enums = registry.enums   # Script, ScriptCondition, Precondition, SwitchN
        scripts = {k: v for k, v in element.attrs.items() if k in SCRIPT_ATTRIBUTES}
        if scripts:
            try:
                attach_conditions(node, scripts, registry.enums)
            except PortError as exc:
                raise checker.error(element, str(exc)) from None
        if "_description" in element.attrs:
            node.bt_description = element.attrs["_description"]  # type: ignore[attr-defined]
        # Where the node was written, for a run-time error's one sentence.
        node.bt_source = f"{document.source}:{element.line}"  # type: ignore[attr-defined]
        return node

    root = build(document.trees[main].root)
    root.bt_tree_id = main  # type: ignore[attr-defined]  # export_tree keeps the tree's ID
    return root


# Leaves that always finish in the tick that starts them (BT.CPP's SyncActionNodes and every
# condition): a loop over nothing else cannot leave the tick.
SYNCHRONOUS_LEAVES = frozenset({"AlwaysSuccess", "AlwaysFailure", "Script", "SetBlackboard", "UnsetBlackboard"})
# (node, port): the loops that re-tick a synchronous child within one tick, forever on -1.
# (KeepRunningUntilFailure is not one: after a success it returns RUNNING, as in BT.CPP.)
ENDLESS_LOOPS = {"Repeat": "num_cycles", "RetryUntilSuccessful": "num_attempts"}


def can_yield(node: Behaviour) -> bool:
    """Whether `node` can return RUNNING, handing the tick back: a leaf that is not
    synchronous, a Delay or Timeout (they wait across ticks), or a parent of such a node."""
    bt_id = getattr(node, "BT_ID", "") or type(node).__name__
    if not node.children:
        return not (getattr(node, "KIND", "") == "Condition" or bt_id in SYNCHRONOUS_LEAVES)
    if bt_id in ("Delay", "Timeout"):
        return True
    return any(can_yield(child) for child in node.children)


def check_loops(root: Behaviour, source: str) -> None:
    """Refuse a loop that can be seen to loop forever within one tick: Repeat
    num_cycles=-1 or RetryUntilSuccessful num_attempts=-1 over children that never return
    RUNNING (TreeError naming the file and line)."""
    for node in root.iterate():
        bt_id = getattr(node, "BT_ID", "")
        if bt_id not in ENDLESS_LOOPS or not node.children:
            continue
        port = ENDLESS_LOOPS[bt_id]
        if port is not None:
            raw = node.raw_port(port)
            try:
                endless = int(str(raw).strip()) == -1
            except ValueError:          # a {key}: known only in flight (the watchdog's case)
                endless = False
            if not endless:
                continue
        if not can_yield(node.children[0]):
            where = getattr(node, "bt_source", source)
            setting = f" {port}=-1" if port else ""
            file, _, line = where.rpartition(":")
            raise TreeError(f"{file}: line {line}: {bt_id}{setting} over children that always finish in the tick "
                            "they start (no action that runs, no Delay) would loop forever within one tick; "
                            "bound the loop or put a node that waits under it")


def checked_document(path_or_text: str | Path | bytes, registry: NodeRegistry, main_tree: str | None = None,
                     source: str | None = None) -> tuple[TreeDocument, str]:
    """Read and check a file for flight: structure, nodes and literal ports
    (`parse_document`), the size of tree `main_tree` expanded, then every value reaching a
    port through SubTree remapping or `{key}` and every key read before it is written
    (mission.xml.values). Returns the document and the ID of the tree to run."""
    document = parse_document(path_or_text, registry, source)
    main = document.main_tree(main_tree)
    check_size(document, main)
    check_values(document, registry, main)
    return document, main


def load_tree(path_or_text: str | Path | bytes, registry: NodeRegistry, main_tree: str | None = None,
              source: str | None = None, charts: dict[str, str] | None = None) -> Behaviour:
    """Load a BT.CPP v4 file (a path, or XML text starting with '<') into a py_trees tree;
    with `source`, `path_or_text` is XML text (str or bytes) named `source` in errors.

    Everything `checked_document` checks is checked, and `check_loops` on the built tree.
    Raises TreeError (one sentence with file and line) for anything wrong in the file."""
    if isinstance(path_or_text, (str, Path)) and source is None and str(path_or_text).endswith(".scxml"):
        return load_chart_root(Path(path_or_text), registry, charts)
    document, main = checked_document(path_or_text, registry, main_tree, source)
    root = build_tree(document, registry, main)
    check_loops(root, document.source)      # a loop that can be seen to never yield
    load_charts(root, registry, charts)
    return root


def load_chart_root(path: Path, registry: NodeRegistry, charts: dict[str, str] | None = None) -> Behaviour:
    """A chart file as a mission of its own: a StateChart node over it (cosearch run
    chart.scxml)."""
    if "StateChart" not in registry:
        raise TreeError(f"{path}: a chart runs in a StateChart node, which this registry does not hold "
                        "(mission.missions.mission_registry() does)")
    node = registry.get("StateChart").cls(name=path.stem, src=str(path.resolve()))
    node.load(registry, (charts or {}).get(str(path.resolve())), load_tree=load_tree)
    return node


def _chart_text(node: Behaviour, charts: dict[str, str] | None) -> str | None:
    """A log's copy of the node's chart (keyed by its src), if the replay has one."""
    if not charts:
        return None
    return charts.get(node.raw_port("src"), charts.get(str(node.chart_path())))


def load_charts(root: Behaviour, registry: NodeRegistry, charts: dict[str, str] | None = None) -> None:
    """Read and check every StateChart node's chart now, with the tree's registry (so a
    chart's activities may be the user's leaves); `charts` (a log's attachments: path ->
    text) stands in for the files."""
    for node in root.iterate():
        if getattr(node, "RUNS_CHART", False):     # a StateChart node (mission.statechart_node)
            node.load(registry, _chart_text(node, charts), load_tree=load_tree)
