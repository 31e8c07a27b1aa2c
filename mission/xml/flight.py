"""The check before flight: the flight state (on the ground / flying) each leaf needs,
followed through the tree from the ground, where the tree decides it.

Every mission starts with the drone on the ground. A leaf says what it needs when it
starts and what it leaves the drone in (MissionLeaf.FLIGHT_NEEDED, FLIGHT_AFTER); the
check carries the set of states the drone can be in through the tree (Sequence order,
Fallback branches, SubTrees, IfThenElse, Inverter and the Force decorators exactly; every
other control or decorator, which may repeat, reorder, skip or halt its children, as
"any state any child can leave") and refuses only what is certain: a leaf that needs the
drone flying where, on every way to it, the drone is on the ground (or landed where it is
always flying). A leaf whose effect is not known (a leaf of one's own that does not say,
a StateChart) may leave either state, so what follows it is not refused: that is found
in flight, where the leaf's failure names its file and line (MissionLeaf.wrong_flight_state).
"""

from __future__ import annotations

from dataclasses import dataclass

from py_trees.behaviour import Behaviour

from mission.bt import (ACTIONS, AlwaysFailure, AlwaysSuccess, AsyncFallback, AsyncSequence, Fallback, ForceFailure,
                        ForceSuccess, IfThenElse, Inverter, Sequence, SequenceWithMemory, SubTree, conditions_of)
from mission.xml.parse import TreeError

LANDED, FLYING = "landed", "flying"
EITHER = frozenset({LANDED, FLYING})
NOWHERE: frozenset[str] = frozenset()
SEQUENCES = (Sequence, SequenceWithMemory, AsyncSequence)
FALLBACKS = (Fallback, AsyncFallback)


@dataclass(frozen=True)
class Outcome:
    """The flight states the drone can be in when a node returns SUCCESS, FAILURE, or is
    still RUNNING (what an ancestor that halts it may leave)."""

    success: frozenset[str]
    failure: frozenset[str]
    running: frozenset[str]

    @property
    def any(self) -> frozenset[str]:
        return self.success | self.failure | self.running


class FlightStates:
    """The states each node of a built tree can start in, from the drone on the ground."""

    def __init__(self) -> None:
        self.entry: dict[int, frozenset[str]] = {}
        self._memo: dict[tuple[int, frozenset[str]], Outcome] = {}

    def visit(self, node: Behaviour, states: frozenset[str]) -> Outcome:
        if not states:
            return Outcome(NOWHERE, NOWHERE, NOWHERE)
        self.entry[id(node)] = self.entry.get(id(node), NOWHERE) | states
        key = (id(node), states)
        if key not in self._memo:
            outcome = self._outcome(node, states)
            if conditions_of(node) is not None:      # _skipIf, _while, ...: skipped or halted as it starts
                outcome = Outcome(outcome.success | states, outcome.failure | states, outcome.running | states)
            self._memo[key] = outcome
        return self._memo[key]

    def _outcome(self, node: Behaviour, states: frozenset[str]) -> Outcome:
        kind = type(node)
        if not node.children:
            return leaf_outcome(node, states)
        if kind in SEQUENCES or kind in FALLBACKS:
            return self._in_order(node, states, on_success=kind in SEQUENCES, memory=kind is SequenceWithMemory)
        if kind is IfThenElse:
            test = self.visit(node.children[0], states)
            then = self.visit(node.children[1], test.success)
            other = (self.visit(node.children[2], test.failure) if len(node.children) > 2
                     else Outcome(NOWHERE, test.failure, NOWHERE))
            return Outcome(then.success | other.success, then.failure | other.failure,
                           states | test.running | then.running | other.running)
        if kind is SubTree:
            return self.visit(node.children[0], states)
        if kind in (Inverter, ForceSuccess, ForceFailure):
            inner = self.visit(node.children[0], states)
            ended = inner.success | inner.failure
            if kind is Inverter:
                return Outcome(inner.failure, inner.success, inner.running)
            return (Outcome(ended, NOWHERE, inner.running) if kind is ForceSuccess
                    else Outcome(NOWHERE, ended, inner.running))
        return self._any_order(node, states)

    def _in_order(self, node: Behaviour, states: frozenset[str], on_success: bool, memory: bool) -> Outcome:
        """A Sequence (the next child after a success) or a Fallback (after a failure). A
        SequenceWithMemory re-ticked after a failure resumes at the failed child."""
        current, ended, running = states, set(), set(states)
        for child in node.children:
            outcome = self.visit(child, current)
            if memory and not outcome.failure <= current:
                outcome = self.visit(child, current | outcome.failure)
            running |= outcome.any
            ended |= outcome.failure if on_success else outcome.success
            current = outcome.success if on_success else outcome.failure
        ended_set = frozenset(ended)
        return (Outcome(current, ended_set, frozenset(running)) if on_success
                else Outcome(ended_set, current, frozenset(running)))

    def _any_order(self, node: Behaviour, states: frozenset[str]) -> Outcome:
        """A node that may tick its children in any order, any number of times, skip or halt
        them (reactive controls, Parallel, loops, Timeout, ...): every child may start in
        any state the node started in or a child left."""
        seen = states
        while True:
            grown = seen
            for child in node.children:
                grown = grown | self.visit(child, seen).any
            if grown == seen:
                return Outcome(seen, seen, seen)
            seen = grown


def leaf_outcome(node: Behaviour, states: frozenset[str]) -> Outcome:
    """What a leaf leaves the drone in, from what it says of itself (MissionLeaf.FLIGHT_AFTER)."""
    if type(node) is AlwaysSuccess:
        return Outcome(states, NOWHERE, NOWHERE)
    if type(node) is AlwaysFailure:
        return Outcome(NOWHERE, states, NOWHERE)
    if getattr(node, "KIND", "Action") == "Condition" or type(node) in ACTIONS:
        after = "unchanged"
    else:
        after = getattr(node, "FLIGHT_AFTER", None)
    needed = getattr(node, "FLIGHT_NEEDED", None)
    if after == "unchanged":
        succeeded = states & {needed} if needed in EITHER else states
        return Outcome(frozenset(succeeded), states, states)
    if after in EITHER:
        return Outcome(frozenset({after}), states | {after}, states | {after})
    return Outcome(EITHER, EITHER, EITHER)


def _label(node: Behaviour) -> str:
    node_id = getattr(node, "BT_ID", "") or type(node).__name__
    return node_id if node.name == node_id else f"{node_id} {node.name!r}"


def _where(node: Behaviour, source: str) -> str:
    written = getattr(node, "bt_source", None)
    if not written:
        return f"{source}: "
    file, _, line = written.rpartition(":")
    return f"{file}: line {line}: "


def _in_subtree(node: Behaviour) -> str:
    """" (in SubTree 'X' on line N)" for the innermost SubTree node holding `node`."""
    parent = node.parent
    while parent is not None and type(parent) is not SubTree:
        parent = parent.parent
    if parent is None:
        return ""
    written = getattr(parent, "bt_source", "")
    line = f" on line {written.rpartition(':')[2]}" if written else ""
    return f" (in SubTree {getattr(parent, 'tree_id', parent.name)!r}{line})"


WRONG = {
    FLYING: "needs the drone flying, but on every way to it the drone is on the ground (no TakeOff comes before it)",
    LANDED: "needs the drone landed, but on every way to it the drone is flying (no Land comes before it)",
}


def check_flight_states(root: Behaviour, source: str = "tree") -> None:
    """Refuse a tree that certainly runs a leaf in the wrong flight state: TreeError naming
    the leaf's file and line (or `source` for a tree built in Python), one sentence."""
    states = FlightStates()
    states.visit(root, frozenset({LANDED}))
    for node in root.iterate():
        needed = getattr(node, "FLIGHT_NEEDED", None)
        entry = states.entry.get(id(node), NOWHERE)
        if node.children or needed not in EITHER or not entry or needed in entry:
            continue
        raise TreeError(f"{_where(node, source)}{_label(node)}{_in_subtree(node)} {WRONG[needed]}")
