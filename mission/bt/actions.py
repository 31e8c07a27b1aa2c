"""BehaviorTree.CPP v4 built-in leaves: AlwaysSuccess, AlwaysFailure, SetBlackboard,
UnsetBlackboard and Sleep (Script and ScriptCondition are in mission.bt.scripted)."""

from __future__ import annotations

from typing import Any

from py_trees.common import Status

from behaviours.base import Leaf, Port, PortError, convert_literal, is_reference, reference_key

__all__ = ["AlwaysSuccess", "AlwaysFailure", "SetBlackboard", "UnsetBlackboard", "Sleep"]


def key_named_by(node: Leaf, port: str) -> str:
    """The blackboard key a string port names (`k`; `{k}` means the key stored in k)."""
    key = node.port(port)
    try:
        reference_key("{" + key + "}")
    except ValueError:
        raise PortError(f"{node._label()}: port {port!r} names {key!r}, which is not a valid key") from None
    return key


class AlwaysSuccess(Leaf):
    """Returns SUCCESS."""

    BT_ID = "AlwaysSuccess"

    def update(self) -> Status:
        return Status.SUCCESS


class AlwaysFailure(Leaf):
    """Returns FAILURE."""

    BT_ID = "AlwaysFailure"

    def update(self) -> Status:
        return Status.FAILURE


class SetBlackboard(Leaf):
    """Writes value into the blackboard entry named by output_key; returns SUCCESS.

    Ports: value (a string, or `{src}` to copy src's value and type), output_key (the key
    name, e.g. `the_answer`; `{k}` means the key name stored in k, as in v4). A string
    written over an existing int/float/bool entry is converted to that type."""

    BT_ID = "SetBlackboard"
    PORTS = (
        Port("value", str, description="Value to be written into the output_key"),
        Port("output_key", str, description="Name of the blackboard entry where the value should be written"),
    )

    def update(self) -> Status:
        key = key_named_by(self, "output_key")
        raw = self.raw_port("value")
        value: Any = self.read_key(reference_key(raw)) if is_reference(raw) else raw
        previous = self.read_key(key, default=None)
        if isinstance(value, str) and isinstance(previous, (bool, int, float)):
            try:
                value = convert_literal(value, type(previous))
            except ValueError as exc:
                raise PortError(f"{self._label()}: {key!r} holds a {type(previous).__name__} and value {exc}") from None
        self.write_key(key, value)
        return Status.SUCCESS


class UnsetBlackboard(Leaf):
    """Removes the blackboard entry named by key; returns SUCCESS (also if it was unset).

    Ports: key (the key name, e.g. `target`)."""

    BT_ID = "UnsetBlackboard"
    PORTS = (Port("key", str, description="Key of the entry to remove"),)

    def update(self) -> Status:
        self.unset_key(key_named_by(self, "key"))
        return Status.SUCCESS


class Sleep(Leaf):
    """RUNNING for msec milliseconds of mission time, then SUCCESS.

    Ports: msec (int, at least 0; 0 succeeds at once). Halting it forgets the start, so the
    next run sleeps the whole time again. Reads the mission clock given to setup(now_ns=...)."""

    BT_ID = "Sleep"
    PORTS = (Port("msec", int, minimum=0),)

    def initialise(self) -> None:
        self._started_ns: int | None = None

    def update(self) -> Status:
        msec = self.port("msec")
        if msec <= 0:
            return Status.SUCCESS
        if self.now_ns is None:
            raise RuntimeError(f"{self._label()} needs the mission clock: call tree.setup(now_ns=...) before ticking")
        now = int(self.now_ns())
        if self._started_ns is None:
            self._started_ns = now
        return Status.SUCCESS if now - self._started_ns >= msec * 1_000_000 else Status.RUNNING
