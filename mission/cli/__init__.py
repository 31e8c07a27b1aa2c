"""The `cosearch` command line: one parser, one set of exit codes (mission.cli.common).

Each module in `COMMAND_MODULES` adds its sub-commands with `add_commands(subparsers)` and
sets `handler=` on each parser (`parser.set_defaults(handler=fn)`, fn(args) -> exit code);
a new sub-command is a module here and one entry in that tuple.

Every user mistake (a bad argument, a broken file) ends as one sentence on stderr and exit
code 2, never a traceback."""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from typing import Any

from mission.cli import drone, logs, run, sweep, tools, tree
from mission.cli.common import EXIT_BROKEN_PIPE, EXIT_INTERRUPTED, EXIT_USAGE, Parser
from robots.errors import CosearchError

COMMAND_MODULES = (run, sweep, logs, tree, tools, drone)


def build_parser() -> argparse.ArgumentParser:
    """The `cosearch` parser with every sub-command."""
    parser = Parser(prog="cosearch", description="Drone + CoBot indoor object search missions.",
                    epilog="Exit codes: 0 success, 1 the mission (or a trial) did not succeed or a replay "
                           "diverged, 2 bad input (one sentence on stderr), 130 interrupted, 141 the output pipe "
                           "closed early (e.g. `cosearch log info LOG | head -3`): the rest of the output "
                           "is dropped quietly, as by a tool SIGPIPE ends.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for module in COMMAND_MODULES:
        module.add_commands(sub)
    return parser


def _show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file: Any = None, line: str | None = None) -> None:
    """A warning as one line on stderr (e.g. a tree without BTCPP_format), not Python's two."""
    print(f"cosearch: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Run `cosearch ARGV`; returns the exit code."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.showwarning = _show_warning
            code = _main(argv)
        sys.stdout.flush()            # a closed pipe shows here, not at the interpreter's exit
        return code
    except BrokenPipeError:
        _drop_stdout()
        return EXIT_BROKEN_PIPE


def _drop_stdout() -> None:
    """stdout's reader is gone: point fd 1 at /dev/null, so what is still buffered (and
    Python's flush at exit) goes nowhere instead of raising again."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):     # not a real file (a test's capture)
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
    finally:
        os.close(devnull)


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return EXIT_USAGE
        return args.handler(args)
    except CosearchError as exc:      # every bad input of every command: one sentence, exit 2
        text = str(exc)
        print(text if text.startswith("cosearch") else f"cosearch: {text}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("cosearch: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
