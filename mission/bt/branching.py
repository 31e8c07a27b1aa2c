"""BehaviorTree.CPP v4's branching controls on py_trees (see mission.bt.controls for the
conventions): IfThenElse, WhileDoElse, TryCatch and Switch2 ... Switch6.

Status rules, from src/controls/*.cpp and include/behaviortree_cpp/controls/switch_node.h:

* IfThenElse (2 or 3 children): the first child is the condition, ticked only until it
  finishes; SUCCESS -> the second child's status, FAILURE -> the third's (or FAILURE with
  two children); RUNNING while either runs. Halting forgets which branch was chosen.
* WhileDoElse (2 or 3 children): the condition is ticked on EVERY tick; SUCCESS runs the
  second child (halting the third), FAILURE the third (halting the second) or FAILURE.
* TryCatch (2 or more children): the first N-1 children run as a Sequence; if one fails,
  the last (catch) child runs and TryCatch returns FAILURE when it finishes; SUCCESS when
  all the try children succeed, SKIPPED when they were all SKIPPED. With catch_on_halt,
  halting it during the try block ticks the catch child once (halted if RUNNING).
* SwitchN (N+1 children): ticks the child whose case_K port equals `variable` (as strings,
  then as integers, then as numbers, names of registered enums counting as their values),
  the last child when none does; a running child of another case is halted first.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping, Sequence as Seq
from typing import Any, ClassVar

from py_trees.behaviour import Behaviour
from py_trees.common import Status

from behaviours.base import Port, PortError
from mission.bt.controls import SKIPPED, Control, halt

__all__ = ["IfThenElse", "WhileDoElse", "TryCatch", "Switch2", "Switch3", "Switch4", "Switch5", "Switch6",
           "SWITCHES", "same_case"]


class IfThenElse(Control):
    """Runs the second child if the first succeeds, else the third (or fails).

    The condition (first child) is not re-ticked once it has finished: SUCCESS/FAILURE/
    RUNNING are those of the chosen branch; with two children a failing condition is
    FAILURE."""

    BT_ID = "IfThenElse"
    CHILD_COUNT = (2, 3)

    def _clear(self) -> None:
        self._branch = 0

    def _run(self) -> Iterator[Behaviour]:
        if self._branch == 0:
            condition = self.children[0]
            yield from self._tick_child(condition)
            if condition.status == Status.RUNNING:
                return Status.RUNNING
            if condition.status == Status.SUCCESS:
                self._branch = 1
            elif condition.status == Status.FAILURE:
                if len(self.children) == 2:
                    return Status.FAILURE
                self._branch = 2
            else:
                raise RuntimeError(f"{self._label()}: the condition (first child) was SKIPPED")
        branch = self.children[self._branch]
        yield from self._tick_child(branch)
        if branch.status == Status.RUNNING:
            return Status.RUNNING
        status = branch.status
        self._halt_children()
        self._clear()
        return status


class WhileDoElse(Control):
    """Re-checks the first child every tick: while it succeeds runs the second child,
    otherwise the third (or fails with two children).

    The branch not chosen is halted if it was running; the status is the chosen
    branch's, RUNNING while the condition runs."""

    BT_ID = "WhileDoElse"
    CHILD_COUNT = (2, 3)

    def _run(self) -> Iterator[Behaviour]:
        condition = self.children[0]
        yield from self._tick_child(condition)
        if condition.status == Status.RUNNING:
            return Status.RUNNING
        if condition.status == Status.SUCCESS:
            if len(self.children) == 3:
                halt(self.children[2])
            chosen: Behaviour | None = self.children[1]
        elif condition.status == Status.FAILURE and len(self.children) == 3:
            halt(self.children[1])
            chosen = self.children[2]
        elif condition.status == Status.FAILURE:
            chosen = None
        else:
            raise RuntimeError(f"{self._label()}: the condition (first child) was SKIPPED")
        status = Status.FAILURE
        if chosen is not None:
            yield from self._tick_child(chosen)
            status = chosen.status
            if status == Status.RUNNING:
                return Status.RUNNING
        self._halt_children()
        return status


class TryCatch(Control):
    """Runs all children but the last as a Sequence; if one fails, runs the last (catch)
    child and then returns FAILURE.

    Ports: catch_on_halt (bool, default false: when halted during the try block, tick the
    catch child once). SUCCESS when every try child succeeded, SKIPPED when they were all
    SKIPPED, RUNNING while a try child or the catch child runs."""

    BT_ID = "TryCatch"
    CHILD_COUNT = (2, None)
    PORTS = (Port("catch_on_halt", bool, False, "If true, execute the catch child when the node is halted "
                                                 "during the try-block"),)

    def _clear(self) -> None:
        self._index = 0
        self._skipped = 0
        self._in_catch = False

    def _halt_memory(self) -> None:
        # v4 TryCatchNode::halt(): the catch child cleans up after an interrupted try block
        if self.port("catch_on_halt") and not self._in_catch and self.status == Status.RUNNING:
            catch = self.children[-1]
            for generator in catch.tick():
                pass
            halt(catch)
        self._clear()

    def _run(self) -> Iterator[Behaviour]:
        if self.status != Status.RUNNING:
            self._skipped = 0
            self._in_catch = False
        tries = len(self.children) - 1
        if not self._in_catch:
            while self._index < tries:
                child = self.children[self._index]
                yield from self._tick_child(child)
                if child.status == Status.RUNNING:
                    return Status.RUNNING
                if child.status == Status.FAILURE:
                    self._halt_children()
                    self._index = 0
                    self._in_catch = True
                    break
                self._skipped += child.status == SKIPPED
                self._index += 1
            else:
                all_skipped = self._skipped == tries
                self._halt_children()
                self._clear()
                return SKIPPED if all_skipped else Status.SUCCESS
        catch = self.children[-1]
        yield from self._tick_child(catch)
        if catch.status == Status.RUNNING:
            return Status.RUNNING
        self._halt_children()
        self._clear()
        return Status.FAILURE


# What C++'s std::from_chars accepts as the whole string: no spaces, no leading '+'.
_INT_TEXT = re.compile(r"-?[0-9]+\Z")
_REAL_TEXT = re.compile(r"-?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?\Z")


def _as_int(text: str, enums: Mapping[str, int]) -> int | None:
    if text in enums:
        return enums[text]
    return int(text) if _INT_TEXT.match(text) else None


def _as_real(text: str, enums: Mapping[str, int]) -> float | None:
    if text in enums:
        return float(enums[text])
    return float(text) if _REAL_TEXT.match(text) else None


def same_case(value: str, case: str, enums: Mapping[str, int]) -> bool:
    """BT.CPP's CheckStringEquality: equal as strings, as integers or as numbers (an enum
    name stands for its value)."""
    if value == case:
        return True
    a, b = _as_int(value, enums), _as_int(case, enums)
    if a is not None and b is not None and a == b:
        return True
    x, y = _as_real(value, enums), _as_real(case, enums)
    return x is not None and y is not None and x == y


def _text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


class _Switch(Control):
    """Base of SwitchN: ticks the child of the case that equals `variable`, else the last."""

    CASES: ClassVar[int] = 0

    def __init__(self, children: Seq[Behaviour] = (), name: str | None = None, **ports: Any) -> None:
        super().__init__(children, name, **ports)
        self.enums: Mapping[str, int] = {}

    def _clear(self) -> None:
        self._running = -1

    def _value(self, port: str) -> str | None:
        """A port as text, or None when it is unset or names an unset blackboard entry."""
        if port not in self._raw_ports:
            return None
        try:
            return _text(self.port(port))
        except PortError:
            return None

    def _run(self) -> Iterator[Behaviour]:
        chosen = self.CASES
        variable = self._value("variable")
        if variable is not None:
            for index in range(self.CASES):
                case = self._value(f"case_{index + 1}")
                if case is not None and same_case(variable, case, self.enums):
                    chosen = index
                    break
        if self._running not in (-1, chosen):
            halt(self.children[self._running])
        child = self.children[chosen]
        yield from self._tick_child(child)
        if child.status == SKIPPED:
            self._running = -1
            return SKIPPED
        if child.status == Status.RUNNING:
            self._running = chosen
            return Status.RUNNING
        self._halt_children()
        self._running = -1
        return child.status


def _switch(cases: int) -> type[_Switch]:
    ports = (Port("variable", str, "", "the value to match"),
             *(Port(f"case_{k}", str, "", f"the value of case {k}") for k in range(1, cases + 1)))
    doc = (f"Ticks the child of the first case_1 ... case_{cases} equal to variable, or the last "
           f"(default) child.\n\n{cases + 1} children; the status is the ticked child's. Values match as "
           f"strings, integers or numbers (enum names count as their values).")
    return type(f"Switch{cases}", (_Switch,), {"__doc__": doc, "BT_ID": f"Switch{cases}", "CASES": cases,
                                               "CHILD_COUNT": (cases + 1, cases + 1), "PORTS": ports,
                                               "__module__": __name__})


Switch2 = _switch(2)
Switch3 = _switch(3)
Switch4 = _switch(4)
Switch5 = _switch(5)
Switch6 = _switch(6)
SWITCHES = (Switch2, Switch3, Switch4, Switch5, Switch6)
