"""BehaviorTree.CPP v4's scripted nodes on py_trees: Script, ScriptCondition, Precondition,
and the pre/post-condition attributes any node may carry (`_skipIf` ... `_post`).

Status rules (include/behaviortree_cpp/actions/script_*.h, decorators/script_precondition.h,
src/tree_node.cpp executeTick/checkPreConditions/checkPostConditions/haltNode):

* Script runs its `code` and is SUCCESS; ScriptCondition is SUCCESS when the value of its
  `code` is true, else FAILURE. Precondition ticks its child while `if` is true (once the
  child runs it is not re-checked until the child finishes) and returns `else` (default
  FAILURE) otherwise.
* Pre-conditions are checked in the order _failureIf, _successIf, _skipIf, _while, and the
  first three only when the node is not RUNNING: a true one makes the node FAILURE,
  SUCCESS or SKIPPED without ticking it. A false `_while` makes an idle node SKIPPED and
  halts a RUNNING one, which is then SKIPPED.
* When the node finishes, `_onSuccess` or `_onFailure` runs, then `_post`; `_onHalted`
  runs when the node is halted while RUNNING. SKIPPED leaves the node idle.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

from py_trees.behaviour import Behaviour
from py_trees.common import Status

from behaviours.base import Leaf, Port, PortError, PortsMixin, is_reference
from behaviours.context import RUNNER_KEYS
from mission.bt.controls import SKIPPED, mark_skipped, unmark_skipped
from mission.bt.decorators import SteppedDecorator
from mission.bt.loops import status_named
from mission.bt.script import Environment, Script, ScriptError, describe, parse_script, truthy

__all__ = ["NodeVariables", "ScriptNode", "ScriptCondition", "Precondition", "Conditions", "PRE_CONDITIONS",
           "POST_CONDITIONS", "attach_conditions", "conditions_of", "script_error"]

PRE_CONDITIONS = ("_failureIf", "_successIf", "_skipIf", "_while")
POST_CONDITIONS = ("_onSuccess", "_onFailure", "_onHalted", "_post")


def script_error(label: str, what: str, error: ScriptError, source: str) -> PortError:
    """One sentence naming the node, which script, the position and what is wrong."""
    return PortError(f"{label}: {what}: {describe(error, source)}")


@dataclass
class NodeVariables:
    """The blackboard as scripts see it: `node`'s scope, `@k` for the root's `k`."""

    node: PortsMixin

    def exists(self, name: str) -> bool:
        return self.node.key_exists(name)

    def get(self, name: str) -> Any:
        return self.node.read_key(name)

    def set(self, name: str, value: Any) -> None:
        self.node.write_key(name, value)


class _Scripted:
    """A node with script ports: parses them (literals when built, blackboard strings when
    read) and runs them in its own scope with the registry's enums."""

    SCRIPT_PORTS: tuple[str, ...] = ()
    enums: Mapping[str, int]

    def _init_scripts(self: Any) -> None:
        self.enums = {}
        self._parsed: dict[str, Script] = {}
        for name in self.SCRIPT_PORTS:
            raw = self.raw_port(name)
            if not is_reference(raw):
                self._script(name, raw)

    def _script(self: Any, port: str, source: str) -> Script:
        cached = self._parsed.get(port)
        if cached is not None and cached.source == source:
            return cached
        try:
            script = parse_script(source)
        except ScriptError as exc:
            raise script_error(self._label(), f"port {port!r}", exc, source) from None
        runner_owned = sorted(script.keys()[0] & RUNNER_KEYS)
        if runner_owned:
            raise PortError(f"{self._label()}: port {port!r}: the script assigns {runner_owned[0]}, the runner's own "
                            "blackboard entry, which scripts may read but not write")
        self._parsed[port] = script
        return script

    def _run_script(self: Any, port: str) -> Any:
        source = self.port(port)
        try:
            return self._script(port, source).run(Environment(NodeVariables(self), self.enums))
        except ScriptError as exc:
            raise script_error(self._label(), f"port {port!r}", exc, source) from None

    def _check_script(self: Any, port: str) -> bool:
        """The script's value as a condition (BT.CPP's cast<bool>)."""
        value = self._run_script(port)
        try:
            return truthy(value)
        except ScriptError as exc:
            raise script_error(self._label(), f"port {port!r}", exc, self.port(port)) from None


class _ScriptLeaf(_Scripted, Leaf):
    """A leaf whose `code` port is a script, parsed when the tree is built."""

    SCRIPT_PORTS = ("code",)

    def __init__(self, name: str | None = None, **ports: Any) -> None:
        super().__init__(name if name is not None else self.BT_ID, **ports)
        self._init_scripts()


class ScriptNode(_ScriptLeaf):
    """Runs the script in code (assignments to blackboard entries); returns SUCCESS.

    Ports: code (the script; see mission.bt.script for the language)."""

    BT_ID = "Script"
    PORTS = (Port("code", str, description="Piece of code that can be parsed"),)

    def update(self) -> Status:
        self._run_script("code")
        return Status.SUCCESS


class ScriptCondition(_ScriptLeaf):
    """SUCCESS when the script in code evaluates to true, FAILURE when false.

    Ports: code (an expression such as `battery > 20 && marker == 'MARKER_1'`)."""

    BT_ID = "ScriptCondition"
    KIND = "Condition"
    PORTS = (Port("code", str, description="Piece of code that can be parsed. Must return false or true"),)

    def update(self) -> Status:
        return Status.SUCCESS if self._check_script("code") else Status.FAILURE


class Precondition(_Scripted, SteppedDecorator):
    """Ticks the child if the script in `if` is true, else returns `else`.

    Ports: if (the condition), else (SUCCESS, FAILURE or SKIPPED; default FAILURE). Once
    the child is RUNNING the condition is not re-checked until the child finishes (halting
    does not reset this, as in BT.CPP)."""

    BT_ID = "Precondition"
    PORTS = (Port("if", str, description="the condition"),
             Port("else", str, "FAILURE", "Return status if condition is false"))
    SCRIPT_PORTS = ("if",)

    def __init__(self, child: Behaviour, name: str | None = None, **ports: Any) -> None:
        super().__init__(child, name, **ports)
        self._init_scripts()
        if not is_reference(self.raw_port("else")):
            status_named(self.raw_port("else"), self._label(), "else")
        self._child_running = False

    def _halt_memory(self) -> None:
        pass

    def _run(self) -> Iterator[Behaviour]:
        otherwise = status_named(self.port("else"), self._label(), "else")
        if not self._child_running:
            self._child_running = self._check_script("if")
        if not self._child_running:
            return otherwise
        yield from self._tick_child()
        status = self.decorated.status
        if status in (Status.SUCCESS, Status.FAILURE):
            self._child_running = False
        return status


# --- pre- and post-conditions on any node ---------------------------------------------


@dataclass
class Conditions:
    """The `_skipIf` ... `_post` scripts of one node, parsed, with the enums they see."""

    sources: dict[str, str]
    enums: Mapping[str, int] = field(default_factory=dict)
    scripts: dict[str, Script] = field(default_factory=dict)

    def run(self, node: PortsMixin, attribute: str) -> Any:
        try:
            return self.scripts[attribute].run(Environment(NodeVariables(node), self.enums))
        except ScriptError as exc:
            raise script_error(node._label(), attribute, exc, self.sources[attribute]) from None

    def check(self, node: PortsMixin, attribute: str) -> bool:
        value = self.run(node, attribute)
        try:
            return truthy(value)
        except ScriptError as exc:
            raise script_error(node._label(), attribute, exc, self.sources[attribute]) from None

    def before(self, node: Behaviour) -> Status | None:
        """The status the pre-conditions give instead of a tick (SKIPPED too), or None."""
        running = node.status == Status.RUNNING
        for attribute in PRE_CONDITIONS:
            if attribute not in self.scripts:
                continue
            if not running:
                holds = self.check(node, attribute)  # type: ignore[arg-type]
                if attribute == "_failureIf" and holds:
                    return Status.FAILURE
                if attribute == "_successIf" and holds:
                    return Status.SUCCESS
                if attribute == "_skipIf" and holds:
                    return SKIPPED
                if attribute == "_while" and not holds:
                    return SKIPPED
            elif attribute == "_while" and not self.check(node, attribute):  # type: ignore[arg-type]
                node.stop(Status.INVALID)
                return SKIPPED
        return None

    def after(self, node: Behaviour, status: Status) -> None:
        if status == Status.SUCCESS and "_onSuccess" in self.scripts:
            self.run(node, "_onSuccess")  # type: ignore[arg-type]
        elif status == Status.FAILURE and "_onFailure" in self.scripts:
            self.run(node, "_onFailure")  # type: ignore[arg-type]
        if "_post" in self.scripts:
            self.run(node, "_post")  # type: ignore[arg-type]


def conditions_of(node: Behaviour) -> Conditions | None:
    """The pre/post conditions attached to `node`, if any."""
    return node.__dict__.get("bt_conditions")


def attach_conditions(node: Behaviour, sources: Mapping[str, str], enums: Mapping[str, int] | None = None) -> None:
    """Give `node` BT.CPP's pre/post-condition scripts (attribute name -> script).

    Raises PortError (node, attribute, position) for a script that does not parse or an
    unknown attribute. The node's tick and stop are wrapped, as BT.CPP's executeTick and
    haltNode wrap tick and halt."""
    if not isinstance(node, PortsMixin):
        raise TypeError(f"conditions need a node with ports, got {type(node).__name__}")
    label = node._label()
    conditions = Conditions(dict(sources), dict(enums or {}))
    for attribute, source in sources.items():
        if attribute not in PRE_CONDITIONS + POST_CONDITIONS:
            raise PortError(f"{label}: unknown attribute {attribute!r}")
        try:
            conditions.scripts[attribute] = parse_script(source)
        except ScriptError as exc:
            raise script_error(label, attribute, exc, source) from None
    node.__dict__["bt_conditions"] = conditions
    plain_tick = type(node).tick.__get__(node)
    plain_stop = type(node).stop.__get__(node)

    def tick() -> Iterator[Behaviour]:
        unmark_skipped(node)
        status = conditions.before(node)
        if status is not None:
            if status == SKIPPED:
                mark_skipped(node)      # the parent steps over the node
            else:
                node.status = status
                conditions.after(node, status)
            yield node
            return
        yield from plain_tick()
        if node.status in (Status.SUCCESS, Status.FAILURE):
            conditions.after(node, node.status)

    def stop(new_status: Status = Status.INVALID) -> None:
        halted = new_status == Status.INVALID and node.status == Status.RUNNING
        plain_stop(new_status)
        if halted and "_onHalted" in conditions.scripts:
            conditions.run(node, "_onHalted")  # type: ignore[arg-type]

    node.__dict__["tick"] = tick
    node.__dict__["stop"] = stop
    node.iterator = node.tick()
