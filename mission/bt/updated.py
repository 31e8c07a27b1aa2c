"""BehaviorTree.CPP v4's blackboard-update nodes on py_trees: WasEntryUpdated,
SkipUnlessUpdated and WaitValueUpdate.

Status rules (src/actions/updated_action.cpp, src/decorators/updated_decorator.cpp): each
node remembers the entry's write count (`PortsMixin.key_sequence`, counted for writes by
tree nodes and scripts) from its previous tick. WasEntryUpdated is SUCCESS when the count
changed since then, FAILURE when not or when the entry is unset. SkipUnlessUpdated and
WaitValueUpdate tick their child when it changed (and keep ticking a RUNNING child without
looking); otherwise SkipUnlessUpdated is SKIPPED and WaitValueUpdate RUNNING.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any, ClassVar

from py_trees.behaviour import Behaviour
from py_trees.common import Status

from behaviours.base import Leaf, Port, PortError, is_reference, reference_key
from mission.bt.controls import SKIPPED
from mission.bt.decorators import SteppedDecorator

__all__ = ["WasEntryUpdated", "SkipUnlessUpdated", "WaitValueUpdate"]

_ENTRY = Port("entry", str, description="Entry to check")


def _entry_key(raw: str, label: str) -> str:
    """The key named by the entry port: `{key}` or a plain key name, as BT.CPP takes both."""
    text = raw.strip(" ")
    try:
        return reference_key(text if is_reference(text) else "{" + text + "}")
    except ValueError:
        raise PortError(f"{label}: port 'entry' names {raw!r}, which is not a blackboard key") from None


class WasEntryUpdated(Leaf):
    """SUCCESS if the blackboard entry was written since this node's previous tick.

    Ports: entry (the key, `{key}` or `key`). FAILURE when it was not, or is unset."""

    BT_ID = "WasEntryUpdated"
    KIND = "Condition"
    PORTS = (_ENTRY,)

    def __init__(self, name: str | None = None, **ports: Any) -> None:
        super().__init__(name, **ports)
        self._key = _entry_key(self.raw_port("entry"), self._label())
        self._seen = 0

    def update(self) -> Status:
        current = self.key_sequence(self._key)
        if current is None:
            return Status.FAILURE
        previous, self._seen = self._seen, current
        return Status.SUCCESS if current != previous else Status.FAILURE


class _Updated(SteppedDecorator):
    """Ticks the child only when the entry was written since the previous tick."""

    PORTS = (_ENTRY,)
    IF_NOT_UPDATED: ClassVar[Status] = SKIPPED

    def __init__(self, child: Behaviour, name: str | None = None, **ports: Any) -> None:
        super().__init__(child, name, **ports)
        self._key = _entry_key(self.raw_port("entry"), self._label())
        self._seen = 0
        self._child_running = False

    def _halt_memory(self) -> None:
        self._child_running = False

    def _run(self) -> Iterator[Behaviour]:
        if not self._child_running:
            current = self.key_sequence(self._key)
            if current is None:
                return self.IF_NOT_UPDATED
            previous, self._seen = self._seen, current
            if current == previous:
                return self.IF_NOT_UPDATED
        yield from self._tick_child()
        self._child_running = self.decorated.status == Status.RUNNING
        return self.decorated.status


class SkipUnlessUpdated(_Updated):
    """Ticks the child once per write of the entry; SKIPPED when it was not written.

    Ports: entry (the key). The status is the child's when it is ticked."""

    BT_ID = "SkipUnlessUpdated"
    IF_NOT_UPDATED = SKIPPED


class WaitValueUpdate(_Updated):
    """Ticks the child once per write of the entry; RUNNING until it is written.

    Ports: entry (the key). The status is the child's when it is ticked."""

    BT_ID = "WaitValueUpdate"
    IF_NOT_UPDATED = Status.RUNNING
