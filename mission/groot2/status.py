"""Each node's status as BehaviorTree.CPP would hold it, tick by tick, for Groot2: the
status buffer its publisher sends and the transitions its loggers record.

cosearch's nodes follow BT.CPP tick for tick, but keep a finished child's SUCCESS or
FAILURE for introspection, where BT.CPP resets it to IDLE. The tracker rebuilds BT.CPP's
view from what the tick shows it (each node as it ends its tick, in order, and each
reset a parent makes) by BT.CPP's rules (src/tree_node.cpp, src/control_node.cpp,
src/decorator_node.cpp, src/loggers/groot2_publisher.cpp):

* A control or decorator sets itself RUNNING when its tick starts, before its children
  tick (Switch, Precondition and the blackboard-watching decorators do not).
* A node's status is set when its tick ends; a SKIPPED node keeps its status.
* A parent's halt or reset of a child (haltChild, resetChildren: cosearch's `halt`) sets
  the child IDLE; a decorator resets its child as soon as the child finishes, and the
  tree resets its root when the root finishes.
* The buffer holds, per node in subtree order, its UID (uint16 LE) and status (uint8):
  IDLE 0, RUNNING 1, SUCCESS 2, FAILURE 3, and an IDLE node that was not always idle
  10 + the status it left (IDLE_FROM_RUNNING 11, _SUCCESS 12, _FAILURE 13).
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

from py_trees.behaviour import Behaviour
from py_trees.common import Status

from mission.bt import Control, Decorator
from mission.bt.controls import RESET_LISTENER
from mission.groot2.tree import GrootNode, GrootTree

__all__ = ["IDLE", "RUNNING", "SUCCESS", "FAILURE", "StatusTracker", "RESET_LISTENER"]

IDLE, RUNNING, SUCCESS, FAILURE = 0, 1, 2, 3
_CODES = {Status.RUNNING: RUNNING, Status.SUCCESS: SUCCESS, Status.FAILURE: FAILURE}

# Nodes that do not set themselves RUNNING before ticking their child (BT.CPP 4.10).
_NO_START = {"Switch2", "Switch3", "Switch4", "Switch5", "Switch6", "Precondition", "SkipUnlessUpdated",
             "WaitValueUpdate"}

Transition = tuple[int, int, int]      # (mission time µs, uid, new status 0-3)


class StatusTracker:
    """BT.CPP's status of every node of `tree`, fed by the runner's tick.

    `clock_us` is the mission clock in microseconds (the transitions' time stamps).
    Listeners get each transition as it happens (a recording publisher, a .btlog)."""

    def __init__(self, tree: GrootTree, clock_us: Callable[[], int]) -> None:
        self.tree = tree
        self.clock_us = clock_us
        self.status = [IDLE] * (len(tree.nodes) + 1)        # by uid; BT.CPP's own status
        self.buffer = bytearray()
        self._offset: dict[int, int] = {}
        for entry in tree.status_order():
            self._offset[entry.uid] = len(self.buffer) + 2
            self.buffer += struct.pack("<HB", entry.uid, IDLE)
        self._starts = [False] * (len(tree.nodes) + 1)
        for entry in tree.nodes:
            node = entry.node
            self._starts[entry.uid] = isinstance(node, (Control, Decorator)) and entry.tag not in _NO_START
        self._decorated = [False] * (len(tree.nodes) + 1)   # whose parent resets it when it finishes
        for entry in tree.nodes:
            self._decorated[entry.uid] = entry.parent is not None and isinstance(entry.parent.node, Decorator)
        self._started: set[int] = set()
        self.listeners: list[Callable[[int, int, int], None]] = []

    # Wiring ------------------------------------------------------------------------------
    def attach(self) -> None:
        """Hear the resets the tree's parents make (mission.bt.halt calls the listener)."""
        for entry in self.tree.nodes:
            entry.node.__dict__[RESET_LISTENER] = self.reset

    def detach(self) -> None:
        for entry in self.tree.nodes:
            entry.node.__dict__.pop(RESET_LISTENER, None)

    # The tick ----------------------------------------------------------------------------
    def begin_tick(self) -> None:
        self._started.clear()

    def ended(self, node: Behaviour) -> None:
        """`node` ended its tick (a yield of the py_trees tick), with `node.status`."""
        entry = self.tree.of(node)
        if entry is None:
            return
        self._start_ancestors(entry)
        started = entry.uid in self._started
        self._started.discard(entry.uid)     # its tick is over: a second tick starts again
        code = _CODES.get(node.status)
        if code is None:                     # SKIPPED (cosearch: INVALID): the status stays
            return
        if self._starts[entry.uid] and not started:
            self._set(entry.uid, RUNNING)
        self._set(entry.uid, code)
        if code != RUNNING and (self._decorated[entry.uid] or entry.parent is None):
            self._set(entry.uid, IDLE)       # the decorator's resetChild; the tree's root reset

    def end_tick(self) -> None:
        self._started.clear()

    def reset(self, node: Behaviour) -> None:
        """A parent halted or reset `node` (BT.CPP haltChild / resetChildren)."""
        entry = self.tree.of(node)
        if entry is not None:
            self._set(entry.uid, IDLE)

    def _start_ancestors(self, entry: GrootNode) -> None:
        chain = []
        parent = entry.parent
        while parent is not None and parent.uid not in self._started:
            chain.append(parent)
            parent = parent.parent
        for ancestor in reversed(chain):
            self._started.add(ancestor.uid)
            if self._starts[ancestor.uid]:
                self._set(ancestor.uid, RUNNING)

    def _set(self, uid: int, status: int) -> None:
        previous = self.status[uid]
        if status == previous:
            return
        self.status[uid] = status
        self.buffer[self._offset[uid]] = 10 + previous if status == IDLE else status
        if self.listeners:
            t = self.clock_us()
            for listener in self.listeners:
                listener(t, uid, status)

    # Views -------------------------------------------------------------------------------
    def status_buffer(self) -> bytes:
        """The body of Groot2's STATUS reply: (uid, status) per node, 3 bytes each."""
        return bytes(self.buffer)

    def code(self, uid: int) -> int:
        """The buffer's status of `uid` (0-3, or 10 + the status it left)."""
        return self.buffer[self._offset[uid]]

    def describe(self) -> dict[str, Any]:
        return {entry.path: self.code(entry.uid) for entry in self.tree.nodes}
