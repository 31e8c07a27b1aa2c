"""BehaviorTree.CPP v4 control nodes on py_trees.

Each class follows the v4 source (src/controls/*.cpp) tick for tick. Conventions shared by
every node in mission.bt:

* BT.CPP's IDLE is py_trees' INVALID, and BT.CPP's SKIPPED (only RunOnce produces it here)
  is a child that ends its tick INVALID: the controls step over it as v4 does.
* Halting a child (BT.CPP `haltChild`) is `child.stop(INVALID)`, sent only to a RUNNING
  child, so `terminate(INVALID)` reaches exactly the interrupted branch. Completed children
  keep their SUCCESS/FAILURE status for introspection; py_trees re-initialises any child
  that is ticked while not RUNNING, which is BT.CPP's reset to IDLE.
* When a parent halts this node (`stop(INVALID)`), its running children are halted and its
  memory is cleared as its BT.CPP `halt()` does.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence as Seq
from typing import Any, ClassVar

import py_trees
from py_trees.behaviour import Behaviour
from py_trees.common import Status

from behaviours.base import PortsMixin

SKIPPED = Status.INVALID      # a skipped node reads INVALID (BT.CPP keeps it IDLE) and is marked so
_SKIPPED_MARK = "bt_skipped"
_WAKE_UP = "_cosearch_wake_up"
RESET_LISTENER = "bt_on_reset"      # a node attribute: called with the node when its parent halts or resets it

__all__ = ["TickFrame", "mark_skipped", "unmark_skipped", "check_ended", "Control", "Sequence", "ReactiveSequence", "SequenceWithMemory", "Fallback",
           "ReactiveFallback", "AsyncSequence", "AsyncFallback", "SKIPPED", "halt", "emit_wake_up", "take_wake_up", "tick_once"]


def halt(child: Behaviour) -> None:
    """BT.CPP haltChild: interrupt `child` if it is running. (BT.CPP also resets a finished
    child to IDLE, where cosearch keeps its status; a listener that a Groot2 view puts on
    the node hears it.)"""
    if child.status == Status.RUNNING:
        child.stop(Status.INVALID)
    listener = child.__dict__.get(RESET_LISTENER)
    if listener is not None:
        listener(child)


def _top(node: Behaviour) -> Behaviour:
    while node.parent is not None:
        node = node.parent
    return node


def emit_wake_up(node: Behaviour) -> None:
    """BT.CPP emitWakeUpSignal(): `node` returned RUNNING only to yield, so the tree may be
    ticked again at once (SequenceWithMemory, Repeat and RetryUntilSuccessful do this after
    a child that finished within the tick). The flag lives on the tree's top node."""
    _top(node).__dict__[_WAKE_UP] = True


def take_wake_up(root: Behaviour) -> bool:
    """Whether a node of `root`'s tree asked for a wake-up since the last call (clears it)."""
    return bool(root.__dict__.pop(_WAKE_UP, False))


def tick_once(root: Behaviour, ended: Callable[[Behaviour], None] | None = None) -> Status:
    """BT.CPP Tree::tickOnce(): tick, then tick again at once for as long as the root is
    RUNNING and a node asked for a wake-up; there is no cap (a loop of synchronous
    children finishes within one call, as in BT.CPP). Like BT.CPP's wake-up semaphore, a
    request left from an earlier call is taken by this one. `root.tick_once()` alone is
    BT.CPP's tickExactlyOnce(): each synchronous cycle of a loop takes one tick.

    `ended`, if given, is called with each node as it ends its tick, in order (what a
    Groot2 view follows)."""
    while True:
        if ended is None:
            root.tick_once()
        else:
            ticking = root.tick()
            for node in ticking:
                try:
                    ended(node)
                except BaseException as exc:
                    # Raised where the tree is (a watchdog's stop lands here often): the
                    # traceback then runs through the nodes being ticked, as without `ended`.
                    ticking.throw(exc)
                    raise
        if root.status != Status.RUNNING or not take_wake_up(root):
            return root.status


def mark_skipped(node: Behaviour) -> Status:
    """`node` ends this tick SKIPPED (returns SKIPPED): its parent steps over it."""
    node.__dict__[_SKIPPED_MARK] = True
    node.status = SKIPPED
    return SKIPPED


def unmark_skipped(node: Behaviour) -> None:
    """A new tick of `node` begins: last tick's SKIPPED no longer holds."""
    node.__dict__.pop(_SKIPPED_MARK, None)


def check_ended(child: Behaviour) -> None:
    """A child that ends its tick INVALID without being SKIPPED (a leaf whose update()
    returned INVALID) is an error, as BT.CPP's "A children should not return IDLE"."""
    if child.status == Status.INVALID and not child.__dict__.get(_SKIPPED_MARK):
        raise RuntimeError(f"{child.name} ended its tick with no status (INVALID): a node returns RUNNING, "
                           "SUCCESS or FAILURE (SKIPPED only through _skipIf, _while and the nodes that skip)")


class TickFrame:
    """The tick every BT.CPP control and decorator shares: initialise unless RUNNING, run
    `_run()` (a generator that ticks children, each through `_ticked`, and returns this
    tick's status), then stay RUNNING or stop with the result; SKIPPED is marked."""

    def tick(self) -> Iterator[Behaviour]:
        unmark_skipped(self)
        if self.status != Status.RUNNING:
            self.initialise()
        new_status = yield from self._run()
        if new_status == Status.RUNNING:
            self.status = Status.RUNNING
        else:
            self.stop(new_status)
            if new_status == SKIPPED:
                mark_skipped(self)
        yield self

    def _ticked(self, child: Behaviour) -> Iterator[Behaviour]:
        yield from child.tick()
        check_ended(child)


class Control(TickFrame, PortsMixin, py_trees.composites.Composite):
    """Base of the BT.CPP controls: ports, the tick frame and halt handling.

    Subclasses implement `_run()`, a generator that ticks children (yielding what their
    ticks yield) and returns this tick's status, and `_clear()` for their memory."""

    KIND: ClassVar[str] = "Control"
    BT_ID: ClassVar[str] = ""
    CHILD_COUNT: ClassVar[tuple[int, int | None]] = (1, None)   # (fewest, most) children, checked on load

    def __init__(self, children: Seq[Behaviour] = (), name: str | None = None, **ports: Any) -> None:
        py_trees.composites.Composite.__init__(self, name if name is not None else (self.BT_ID or type(self).__name__),
                                               list(children))
        self._init_ports(ports)
        self._clear()

    def _clear(self) -> None:
        """Forget per-run memory (indices, counters)."""

    def _halt_memory(self) -> None:
        """What BT.CPP's halt() forgets besides halting children; most nodes clear everything."""
        self._clear()

    def _run(self) -> Iterator[Behaviour]:  # pragma: no cover - abstract
        raise NotImplementedError
        yield self

    def _halt_children(self, first: int = 0) -> None:
        for child in self.children[first:]:
            halt(child)

    def _tick_child(self, child: Behaviour) -> Iterator[Behaviour]:
        self.current_child = child
        yield from self._ticked(child)

    def stop(self, new_status: Status = Status.INVALID) -> None:
        if new_status == Status.INVALID:
            self._halt_children()
            self._halt_memory()
        self.terminate(new_status)
        self.status = new_status
        self.iterator = self.tick()


class Sequence(Control):
    """Ticks children in order; resumes the RUNNING child on the next tick.

    SUCCESS when every child succeeded (then starts again from the first child), FAILURE
    as soon as one fails (also starting again from the first child next time), RUNNING
    while a child runs. Children before the running one are not re-ticked."""

    BT_ID = "Sequence"
    RESET_ON_FAILURE: ClassVar[bool] = True
    YIELDS: ClassVar[bool] = False   # v4 asynch_: RUNNING + wake-up after a child done within the tick

    def _clear(self) -> None:
        self._index = 0
        self._skipped = 0

    def _run(self) -> Iterator[Behaviour]:
        if self.status != Status.RUNNING:
            self._skipped = 0
        n = len(self.children)
        while self._index < n:
            child = self.children[self._index]
            was_running = child.status == Status.RUNNING
            yield from self._tick_child(child)
            status = child.status
            if status == Status.RUNNING:
                return Status.RUNNING
            if status == Status.SUCCESS and self.YIELDS and not was_running and self._index + 1 < n:
                # v4 AsyncSequence and SequenceWithMemory yield after a child that finished within this tick
                self._index += 1
                emit_wake_up(self)
                return Status.RUNNING
            if status == Status.FAILURE:
                if self.RESET_ON_FAILURE:
                    self._halt_children()
                    self._clear()
                else:
                    self._halt_children(self._index)
                return Status.FAILURE
            if status == SKIPPED:
                self._skipped += 1
            self._index += 1
        all_skipped = self._skipped == n
        self._halt_children()
        self._clear()
        return SKIPPED if all_skipped else Status.SUCCESS


class SequenceWithMemory(Sequence):
    """A Sequence that, after a child FAILS, resumes at that child instead of the first.

    SUCCESS when every child succeeded (then restarts from the first child), FAILURE when
    a child fails (the next tick re-ticks that child; earlier successes are not repeated),
    RUNNING while a child runs. Being halted does not rewind it either (as in v4). Like v4
    it yields (RUNNING plus a wake-up, see `tick_once`) after a child that succeeded
    within the tick, so each such child takes one `tick_once()` of py_trees."""

    BT_ID = "SequenceWithMemory"
    RESET_ON_FAILURE = False
    YIELDS = True

    def _halt_memory(self) -> None:
        # v4 SequenceWithMemory::halt() keeps current_child_idx_ (its reset is commented out).
        self._skipped = 0


class AsyncSequence(Sequence):
    """A Sequence that yields after each child that succeeded within the tick.

    Statuses as Sequence's (SUCCESS when all succeed, FAILURE at the first failure, both
    restarting from the first child); after a child that succeeded without having been
    RUNNING it returns RUNNING and asks for a wake-up, so `tick_once` goes on at once but
    a reactive parent can re-check its conditions in between."""

    BT_ID = "AsyncSequence"
    YIELDS = True


class ReactiveSequence(Control):
    """Ticks every child from the first on every tick (conditions are re-checked).

    When a child is RUNNING the others are halted and it returns RUNNING; when one fails
    the running branch is halted and it returns FAILURE; SUCCESS when all succeed."""

    BT_ID = "ReactiveSequence"

    def _run(self) -> Iterator[Behaviour]:
        all_skipped = True
        for index, child in enumerate(self.children):
            yield from self._tick_child(child)
            status = child.status
            all_skipped = all_skipped and status == SKIPPED
            if status == Status.RUNNING:
                for other in self.children:
                    if other is not child:
                        halt(other)
                return Status.RUNNING
            if status == Status.FAILURE:
                self._halt_children()
                return Status.FAILURE
        self._halt_children()
        return SKIPPED if all_skipped else Status.SUCCESS


class Fallback(Control):
    """Ticks children in order until one does not fail; resumes the RUNNING child.

    SUCCESS as soon as a child succeeds, FAILURE when every child failed (both restart
    from the first child next time), RUNNING while a child runs."""

    BT_ID = "Fallback"
    YIELDS: ClassVar[bool] = False   # v4 asynch_, as Sequence's

    def _clear(self) -> None:
        self._index = 0
        self._skipped = 0

    def _run(self) -> Iterator[Behaviour]:
        if self.status != Status.RUNNING:
            self._skipped = 0
        n = len(self.children)
        while self._index < n:
            child = self.children[self._index]
            was_running = child.status == Status.RUNNING
            yield from self._tick_child(child)
            status = child.status
            if status == Status.RUNNING:
                return Status.RUNNING
            if status == Status.SUCCESS:
                self._halt_children()
                self._clear()
                return Status.SUCCESS
            if status == SKIPPED:
                self._skipped += 1
            self._index += 1
            if status == Status.FAILURE and self.YIELDS and not was_running and self._index < n:
                emit_wake_up(self)
                return Status.RUNNING
        all_skipped = self._skipped == n
        self._halt_children()
        self._clear()
        return SKIPPED if all_skipped else Status.FAILURE


class AsyncFallback(Fallback):
    """A Fallback that yields after each child that failed within the tick.

    Statuses as Fallback's (SUCCESS at the first success, FAILURE when all fail); after a
    child that failed without having been RUNNING it returns RUNNING with a wake-up."""

    BT_ID = "AsyncFallback"
    YIELDS = True


class ReactiveFallback(Control):
    """Ticks every child from the first on every tick until one does not fail.

    When a child is RUNNING the others are halted and it returns RUNNING; when one
    succeeds the running branch is halted and it returns SUCCESS; FAILURE when all fail.
    `ReactiveFallback(MarkerVisible, ForceFailure(pattern))` is search-until-found."""

    BT_ID = "ReactiveFallback"

    def _run(self) -> Iterator[Behaviour]:
        all_skipped = True
        for child in self.children:
            yield from self._tick_child(child)
            status = child.status
            all_skipped = all_skipped and status == SKIPPED
            if status == Status.RUNNING:
                for other in self.children:
                    if other is not child:
                        halt(other)
                return Status.RUNNING
            if status == Status.SUCCESS:
                self._halt_children()
                return Status.SUCCESS
        self._halt_children()
        return SKIPPED if all_skipped else Status.FAILURE
