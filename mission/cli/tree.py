"""`cosearch tree validate|show|export|nodes`: check, draw and export BT.CPP v4 trees, list
the node palette (with the leaves of any `--leaves` file)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TextIO

from mission.cli.common import EXIT_OK, EXIT_USAGE, add_leaves_option, cli_registry
from mission.registry import NodeRegistry
from mission.xml.build import load_charts
from mission.xml import (TreeError, build_tree, check_flight_states, check_loops, checked_document, count_nodes, export_tree, render_tree, to_dot,
                         tree_nodes_model)
from mission.missions import tree_path
from robots.schema import ConfigError
from mission.statechart import chart_dot, chart_outline
from mission.xml.build import load_chart_root


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add `tree validate|show|export|nodes`."""
    tree = subparsers.add_parser("tree", help="validate, show and export behaviour-tree XML (BT.CPP v4 / Groot2)")
    tree.set_defaults(handler=tree_command)
    actions = tree.add_subparsers(dest="tree_command", metavar="ACTION", parser_class=type(tree))

    validate = actions.add_parser("validate", help="check a tree file against the registered nodes")
    validate.add_argument("file", help="a BT.CPP v4 XML file or a bundled tree name (cobot_search, ...)")
    validate.add_argument("--main-tree", help="BehaviorTree ID to check (default main_tree_to_execute)")

    show = actions.add_parser("show", help="draw the tree with each node's ports")
    show.add_argument("file", help="a BT.CPP v4 XML file or a bundled tree name (cobot_search, ...)")
    show.add_argument("--main-tree", help="BehaviorTree ID to show (default main_tree_to_execute)")

    export = actions.add_parser("export", help="write the tree as v4 XML with a TreeNodesModel, or as Graphviz DOT")
    export.add_argument("file", help="a BT.CPP v4 XML file or a bundled tree name (cobot_search, ...)")
    export.add_argument("--main-tree", help="BehaviorTree ID to export (default main_tree_to_execute)")
    form = export.add_mutually_exclusive_group(required=True)
    form.add_argument("--xml", action="store_true", help="BT.CPP v4 XML that Groot2 opens")
    form.add_argument("--dot", action="store_true", help="Graphviz DOT")
    export.add_argument("--out", type=Path, help="file to write (default: standard output)")

    nodes = actions.add_parser("nodes", help="print the TreeNodesModel of every registered mission node "
                                             "(Groot2 palette)")
    nodes.add_argument("--builtin", action="store_true", help="include BT.CPP's 41 built-in node types too")
    for action in (validate, show, export, nodes):
        add_leaves_option(action)


def tree_command(args: argparse.Namespace) -> int:
    """`cosearch tree ...` on the mission registry plus the `--leaves` files."""
    return run_tree_command(args, cli_registry(args))


def _tree_file(name_or_path: str) -> Path:
    try:
        return tree_path(name_or_path)
    except ConfigError as exc:
        raise TreeError(f"cosearch tree: {exc}") from None


def run_tree_command(args: argparse.Namespace, registry: NodeRegistry, out: TextIO | None = None,
                     err: TextIO | None = None) -> int:
    """Run a parsed `tree` command; 0 on success, 2 with one sentence on stderr otherwise."""
    out = out if out is not None else sys.stdout
    err = err if err is not None else sys.stderr
    command = getattr(args, "tree_command", None)
    try:
        if command == "nodes":
            out.write(tree_nodes_model(registry, include_builtin=args.builtin))
            return EXIT_OK
        if command not in ("validate", "show", "export"):
            raise TreeError("cosearch tree: expected an action, validate, show, export or nodes (see --help)")
        path = _tree_file(args.file)
        if str(path).endswith(".scxml"):
            return _chart_command(command, args, path, registry, out)
        document, main = checked_document(path, registry, args.main_tree)
        root = build_tree(document, registry, main)
        check_loops(root, document.source)
        load_charts(root, registry)
        if command == "validate":
            check_flight_states(root, document.source)
            out.write(f"{document.source}: OK, tree {main!r}, {count_nodes(root)} nodes, "
                      f"{len(document.trees)} BehaviorTree{'s' if len(document.trees) != 1 else ''}\n")
        elif command == "show":
            out.write(render_tree(root, registry))
        else:
            text = to_dot(root, registry) if args.dot else export_tree(root, registry)
            if args.out is None:
                out.write(text)
            else:
                try:
                    args.out.write_text(text, encoding="utf-8")
                except OSError as exc:
                    raise TreeError(f"cosearch tree export: cannot write {args.out} ({exc.strerror or exc})") from None
                out.write(f"wrote {args.out}\n")
    except (TreeError, ValueError) as exc:
        print(f"cosearch: {exc}" if not str(exc).startswith("cosearch") else str(exc), file=err)
        return EXIT_USAGE
    return EXIT_OK


def _chart_command(command: str, args: argparse.Namespace, path, registry: NodeRegistry, out: TextIO) -> int:
    """`tree validate|show|export` of a chart: its check, its states, or the tree around it."""
    node = load_chart_root(path, registry)
    doc = node.document
    activities = sum(len(a) for a in doc.activities.values())
    if command == "validate":
        out.write(f"{doc.source}: OK, chart {doc.name!r}, {len(doc.states)} states, {activities} "
                  f"activit{'ies' if activities != 1 else 'y'}\n")
    elif command == "show":
        out.write(chart_outline(doc))
    else:
        text = chart_dot(doc) if args.dot else export_tree(node, registry)
        if args.out is None:
            out.write(text)
        else:
            args.out.write_text(text, encoding="utf-8")
            out.write(f"wrote {args.out}\n")
    return EXIT_OK
