"""`cosearch tree ...`: validate, show and export BT.CPP v4 trees, list the node palette.

mission/cli.py adds these with `add_tree_commands(sub, _Parser)` and dispatches
`args.command == "tree"` to `run_tree_command(args, registry)`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TextIO

from mission.registry import NodeRegistry
from mission.xml import (TreeError, build_tree, count_nodes, export_tree, parse_document, render_tree, to_dot,
                         tree_nodes_model)

EXIT_OK = 0
EXIT_USAGE = 2


def add_tree_commands(subparsers: argparse._SubParsersAction, parser_class: type[argparse.ArgumentParser]) -> None:
    """Add `tree validate|show|export|nodes` to a subparsers object."""
    tree = subparsers.add_parser("tree", help="validate, show and export behaviour-tree XML (BT.CPP v4 / Groot2)")
    actions = tree.add_subparsers(dest="tree_command", metavar="ACTION", parser_class=parser_class)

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


def _tree_file(name_or_path: str) -> Path:
    from mission.bundled import bundled_path
    from robots.schema import ConfigError

    try:
        return bundled_path(name_or_path, "trees", ".xml", "tree", (".xml",))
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
        document = parse_document(_tree_file(args.file), registry)
        root = build_tree(document, registry, args.main_tree)
        if command == "validate":
            main = document.main_tree(args.main_tree)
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
