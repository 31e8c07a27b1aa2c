"""What every `cosearch` sub-command shares: the exit codes, the one-sentence usage error,
the parser class, argument types and the `--leaves` option."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from control.values import ValueProblem, number, whole
from robots.errors import CosearchError
from mission.leaves import LeafModuleError, load_leaf_modules
from mission.missions import mission_registry

EXIT_OK = 0
EXIT_FAILED = 1          # the mission (or a sweep trial) did not succeed, a replay diverged
EXIT_USAGE = 2           # a bad argument or file: one sentence on stderr, nothing flown
EXIT_INTERRUPTED = 130   # Ctrl-C: the drone landed, finished work kept
EXIT_BROKEN_PIPE = 141   # stdout's reader went away (`| head`): 128 + SIGPIPE, as a killed tool's


class UsageError(CosearchError):
    """A bad command-line argument or input file; the message is one sentence."""


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (a UsageError) instead of a usage dump and exit."""
    def error(self, message: str) -> None:
        raise UsageError(f"{self.prog}: {message} (see --help)")


def int_at_least(minimum: int, what: str) -> Callable[[str], int]:
    """An argparse type: an integer >= `minimum` (control.values.whole), with one clear
    sentence otherwise."""
    def parse(text: str) -> int:
        try:
            return whole(text, lo=minimum, text=True)
        except ValueProblem:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    return parse


def number_in(what: str, *, lo: float | None = None, hi: float | None = None,
              positive: bool = False) -> Callable[[str], float]:
    """An argparse type: a finite number within bounds (control.values.number), e.g.
    --time-limit 'seconds', positive, at most 86400; one clear sentence otherwise."""
    def parse(text: str) -> float:
        try:
            return number(text, lo=lo, hi=hi, positive=positive, text=True)
        except ValueProblem as problem:
            raise argparse.ArgumentTypeError(f"expected {what} ({problem.expected}), got {text!r}") from None
    return parse


def path_named(what: str) -> Callable[[str], Path]:
    """An argparse type: a path, refusing an empty (or blank) one, which would otherwise
    mean the working directory (`--out ""`)."""
    def parse(text: str) -> Path:
        if not text.strip():
            raise argparse.ArgumentTypeError(f"expected {what}, got an empty name")
        return Path(text)
    return parse


non_negative_int = int_at_least(0, "a non-negative integer")
positive_int = int_at_least(1, "a positive integer")


def add_leaves_option(parser: argparse.ArgumentParser) -> None:
    """`--leaves FILE.py` (repeatable): modules whose Leaf classes join the node registry."""
    parser.add_argument("--leaves", type=Path, action="append", default=[], metavar="FILE.py",
                        help="a Python file of your own leaves (behaviours.MissionLeaf subclasses), usable "
                             "in the XML like the built-in nodes; repeatable")


def cli_registry(args: argparse.Namespace):
    """The mission registry plus the leaves of every `--leaves` file (UsageError if one
    cannot be loaded)."""
    registry = mission_registry()
    try:
        load_leaf_modules(getattr(args, "leaves", []), registry)
    except LeafModuleError as exc:
        raise UsageError(f"cosearch: --leaves {exc}") from None
    return registry
