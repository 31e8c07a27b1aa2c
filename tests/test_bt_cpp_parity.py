"""Tick-by-tick parity with BehaviorTree.CPP 4.10 itself.

tests/btcpp/*.xml use only BT.CPP built-ins and scripts; each `<name>.expected` is what
BT.CPP 4.10's own parser and Tree::tickOnce() produced for it (tests/btcpp/btcheck.cpp,
see tests/btcpp/README.md): the root status and the root blackboard after each of 14
ticks, with the enums LEFT=1 and RIGHT=2. cosearch must print the same lines. Entries
BT.CPP creates empty for output ports (`k=<empty>`) are left out on both sides, and
numbers compare as BT.CPP prints them (C++ ostream, 6 significant digits).
"""

from __future__ import annotations

from pathlib import Path

import py_trees
import pytest
from py_trees.common import Status

from behaviours.base import reset_blackboard
from mission.bt import tick_once
from mission.registry import default_registry
from mission.xml import load_tree

HERE = Path(__file__).parent / "btcpp"
TREES = sorted(HERE.glob("*.xml"))
TICKS = 14
_NAMES = {Status.SUCCESS: "SUCCESS", Status.FAILURE: "FAILURE", Status.RUNNING: "RUNNING", Status.INVALID: "SKIPPED"}


def _value(value: object) -> str:
    return f"'{value}'" if isinstance(value, str) else f"{float(value):g}"  # type: ignore[arg-type]


def _blackboard() -> str:
    storage = py_trees.blackboard.Blackboard.storage
    root_keys = sorted(k for k in storage if k.count("/") == 1)
    return "".join(f" {k[1:].replace('%2E', '.')}={_value(storage[k])}" for k in root_keys)


def _without_empty(line: str) -> str:
    return " ".join(part for part in line.split(" ") if not part.endswith("=<empty>"))


def cosearch_lines(path: Path) -> list[str]:
    registry = default_registry()
    registry.register_enums({"LEFT": 1, "RIGHT": 2})
    reset_blackboard()
    root = load_tree(path, registry)
    root.setup(now_ns=lambda: 0)
    lines = []
    for tick in range(TICKS):
        status = tick_once(root)
        lines.append(f"tick {tick}: {_NAMES[status]} |{_blackboard()}")
    reset_blackboard()
    return lines


def test_every_parity_tree_has_bt_cpp_output() -> None:
    assert len(TREES) >= 10
    for path in TREES:
        assert path.with_suffix(".expected").is_file(), path


@pytest.mark.parametrize("path", TREES, ids=[p.stem for p in TREES])
def test_ticks_and_blackboard_match_bt_cpp(path: Path) -> None:
    expected = [_without_empty(line) for line in path.with_suffix(".expected").read_text().splitlines()]
    assert [_without_empty(line) for line in cosearch_lines(path)] == expected
