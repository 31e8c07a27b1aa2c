"""`cosearch drone check`: real-drone bring-up before the first mission (mission.drone_check
does the work)."""

from __future__ import annotations

import argparse

from mission.cli.common import Parser, UsageError
from mission.drone_check import add_drone_command
from mission.drone_check import run_drone_command


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add `drone check`."""
    add_drone_command(sub, Parser).set_defaults(handler=drone_command)


def drone_command(args: argparse.Namespace) -> int:
    return run_drone_command(args, UsageError)
