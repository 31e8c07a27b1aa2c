"""Scripted leaves for the behaviour-tree tests (imported by the other test_bt_* files)."""

from __future__ import annotations

from collections.abc import Iterable

import py_trees
from py_trees.common import Status

from behaviours.base import Leaf, Port
from mission.registry import NodeRegistry, default_registry

S, F, R = Status.SUCCESS, Status.FAILURE, Status.RUNNING
_CODES = {"S": S, "F": F, "R": R}


class Scripted(Leaf):
    """Returns a scripted sequence of statuses (the last one repeats); counts ticks and halts."""

    def __init__(self, script: str | Iterable[Status] = "S", name: str | None = None, **ports: object) -> None:
        super().__init__(name=name, **ports)
        self.script = [_CODES[c] for c in script] if isinstance(script, str) else list(script)
        self.ticks = 0
        self.halts = 0
        self.inits = 0

    def initialise(self) -> None:
        self.inits += 1

    def update(self) -> Status:
        status = self.script[min(self.ticks, len(self.script) - 1)]
        self.ticks += 1
        return status

    def halt(self) -> None:
        self.halts += 1


class Flag(Leaf):
    """A condition whose result the test sets: SUCCESS while `value` is true."""

    KIND = "Condition"

    def __init__(self, value: bool = True, name: str | None = None) -> None:
        super().__init__(name=name)
        self.value = value
        self.ticks = 0

    def update(self) -> Status:
        self.ticks += 1
        return S if self.value else F


class Move(Leaf):
    """Test action with one port of each type.

    Second paragraph, not part of the description."""

    PORTS = (
        Port("distance", float, description="metres to move"),
        Port("label", str, "leg", "a name for the log"),
        Port("count", int, 1, "how many times", minimum=0),
        Port("fast", bool, False),
    )

    def update(self) -> Status:
        return S


class IsClear(Leaf):
    """Test condition reading a key; writes what it saw to an output port."""

    KIND = "Condition"
    PORTS = (
        Port("what", str, "{obstacle}", "the thing to look for"),
        Port("seen", str, "{last_seen}", "what was looked for", direction="output"),
    )

    def update(self) -> Status:
        what = self.port("what")
        self.set_output("seen", what)
        return S if what == "none" else F


def registry() -> NodeRegistry:
    """The built-ins plus the test leaves."""
    reg = default_registry()
    for cls in (Move, IsClear):
        reg.register(cls)
    reg.provide("obstacle")     # the tests write it from Python before ticking
    return reg


def tick(root: py_trees.behaviour.Behaviour, times: int = 1) -> Status:
    for _ in range(times):
        root.tick_once()
    return root.status


def test_scripted_leaf_repeats_its_last_status() -> None:
    leaf = Scripted("RS")
    assert [tick(leaf) for _ in range(3)] == [R, S, S]
    assert leaf.ticks == 3 and leaf.halts == 0
