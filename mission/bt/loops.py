"""BehaviorTree.CPP v4's LoopInt, LoopBool, LoopDouble and LoopString decorators on py_trees.

Status rules (include/behaviortree_cpp/decorators/loop_node.h): at the start of a run the
queue is taken from the `queue` port: a literal `a;b;c` is copied afresh for every run, a
blackboard list is shared and popped in place (as BT.CPP's SharedQueue), a blackboard
string is converted from `a;b;c` the first time the node reads it and that copy is popped
for the rest of the node's life (BT.CPP converts only while it holds no queue, and never
drops it: a second run over the same string finds it empty and returns `if_empty`). While
the child is not RUNNING the next value is popped into the `value` output and the child is
ticked. The loop returns RUNNING after a
child SUCCESS (no wake-up: one value per tick), FAILURE as soon as the child fails, and
`if_empty` (SUCCESS, FAILURE or SKIPPED; default SUCCESS) when there is nothing left.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any, ClassVar

from py_trees.behaviour import Behaviour
from py_trees.common import Status

from behaviours.base import Port, PortError, convert_literal, is_reference, reference_key
from mission.bt.controls import SKIPPED
from mission.bt.decorators import SteppedDecorator

__all__ = ["LoopInt", "LoopBool", "LoopDouble", "LoopString", "LOOPS", "split_queue", "status_named"]

_STATUSES = {"SUCCESS": Status.SUCCESS, "FAILURE": Status.FAILURE, "SKIPPED": SKIPPED}


def status_named(text: str, label: str, port: str) -> Status:
    """A NodeStatus port value (SUCCESS, FAILURE or SKIPPED) as a py_trees status."""
    if text not in _STATUSES:
        raise PortError(f"{label}: port {port!r} expects SUCCESS, FAILURE or SKIPPED, got {text!r}")
    return _STATUSES[text]


def split_queue(text: str, item_type: type, label: str) -> list[Any]:
    """BT.CPP's convertFromString<SharedQueue<T>>: `a;b;c` split on ';', each as T."""
    items = text.split(";") if text else []
    try:
        return [convert_literal(item, item_type) for item in items]
    except ValueError as exc:
        raise PortError(f"{label}: port 'queue' item {exc}") from None


class _Loop(SteppedDecorator):
    """Base of LoopT: pops a value per child run into `value`."""

    ITEM: ClassVar[type] = str

    def __init__(self, child: Behaviour, name: str | None = None, **ports: Any) -> None:
        self._converted: list[Any] | None = None    # a blackboard string's queue, kept for life
        super().__init__(child, name, **ports)
        raw = self.raw_port("queue")
        if not is_reference(raw):
            split_queue(raw, self.ITEM, self._label())   # a bad literal fails when the tree is built
        if not is_reference(self.raw_port("if_empty")):
            status_named(self.raw_port("if_empty"), self._label(), "if_empty")

    def _clear(self) -> None:
        self._queue: list[Any] | None = None
        self._child_running = False

    def _take_queue(self) -> list[Any] | None:
        raw = self.raw_port("queue")
        if not is_reference(raw):
            return self._queue
        current = self.read_key(reference_key(raw), default=None)
        if isinstance(current, list):
            return current      # shared with the blackboard, as BT.CPP's SharedQueue
        if self._converted is None and isinstance(current, str):
            self._converted = split_queue(current, self.ITEM, self._label())
        elif self._converted is None and current is not None:
            raise PortError(f"{self._label()}: port 'queue' reads {raw}, which holds a "
                            f"{type(current).__name__}; expected a list or a string like 'a;b;c'")
        return self._converted

    def _run(self) -> Iterator[Behaviour]:
        if self.status != Status.RUNNING:
            self._clear()
            raw = self.raw_port("queue")
            if not is_reference(raw):
                self._queue = split_queue(raw, self.ITEM, self._label())
        popped = False
        if not self._child_running:
            queue = self._take_queue()
            if queue:
                value = queue.pop(0)
                self.set_output("value", convert_literal(value, self.ITEM))
                popped = True
        if not popped and not self._child_running:
            return status_named(self.port("if_empty"), self._label(), "if_empty")
        yield from self._tick_child()
        status = self.decorated.status
        self._child_running = status == Status.RUNNING
        if status == Status.FAILURE:
            return Status.FAILURE
        return Status.RUNNING


def _loop(item: type, node_id: str, words: str) -> type[_Loop]:
    ports = (Port("queue", str, description=f"{words} separated by ';', or a blackboard list"),
             Port("if_empty", str, "SUCCESS", "Status to return if queue is empty: SUCCESS, FAILURE, SKIPPED"),
             Port("value", item, direction="output", description="the value popped for this run of the child"))
    doc = (f"Pops each of the {words} of `queue` into `value` and ticks the child once per value.\n\n"
           f"RUNNING between values, FAILURE when the child fails, `if_empty` when the queue is empty.")
    return type(node_id, (_Loop,), {"__doc__": doc, "BT_ID": node_id, "ITEM": item, "PORTS": ports,
                                    "__module__": __name__})


LoopInt = _loop(int, "LoopInt", "integers")
LoopBool = _loop(bool, "LoopBool", "booleans")
LoopDouble = _loop(float, "LoopDouble", "numbers")
LoopString = _loop(str, "LoopString", "strings")
LOOPS = (LoopInt, LoopBool, LoopDouble, LoopString)
