"""What can stop a tick, and naming the node it came from: the tick watchdog (a thread that
stops a tick running past its budget) and the one sentence for an error raised mid-flight,
led by where its node was written (file:line) and its name."""

from __future__ import annotations

import ctypes
import threading
import time

from py_trees.behaviour import Behaviour

from behaviours.mission_leaf import MissionLeaf


class TickOverrun(Exception):
    """Raised in the mission thread by the tick watchdog: one tick ran past its budget (a
    synchronous loop that never yields, in the tree or in a leaf)."""


class TickWatchdog:
    """Stops a tick that runs past `budget_s` of wall time: a thread raises TickOverrun in
    the mission thread (between two Python bytecodes, so a loop in C is not stopped until it
    returns). Armed around the tree's tick only."""

    def __init__(self, budget_s: float) -> None:
        self.budget_s = budget_s
        self._lock = threading.Lock()
        self._deadline: float | None = None
        self._target = threading.get_ident()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self._target = threading.get_ident()
        self._thread = threading.Thread(target=self._watch, name="tick-watchdog", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self.disarm()

    def arm(self) -> None:
        with self._lock:
            self._deadline = time.monotonic() + self.budget_s

    def disarm(self) -> None:
        with self._lock:
            self._deadline = None

    def _watch(self) -> None:
        period = min(0.05, self.budget_s / 4)
        while not self._stop.wait(period):
            with self._lock:
                if self._deadline is not None and time.monotonic() > self._deadline:
                    self._deadline = None
                    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self._target),
                                                               ctypes.py_object(TickOverrun))


class NodeFailure(Exception):
    """A tree node raised mid-tick (its exception is the cause): the flight ends safely with
    one sentence. Exceptions of the backend or an observer propagate, after the landing."""


def raising_nodes(exc: BaseException) -> list[Behaviour]:
    """The tree nodes whose methods were running when `exc` was raised, outermost first
    (from the traceback's frames)."""
    found: list[Behaviour] = []
    tb = exc.__traceback__
    while tb is not None:
        candidate = tb.tb_frame.f_locals.get("self")
        if isinstance(candidate, Behaviour) and (not found or found[-1] is not candidate):
            found.append(candidate)
        tb = tb.tb_next
    return found


def raising_node(exc: BaseException) -> Behaviour | None:
    """The innermost tree node whose method was running when `exc` was raised, or None."""
    nodes = raising_nodes(exc)
    return nodes[-1] if nodes else None


def node_where(node: Behaviour) -> str:
    """Where a node was written (file:line) and its name, or its name alone."""
    source = getattr(node, "bt_source", None)
    return f"{source}: {node.name}" if source else node.name


def _is_mission_leaf(node: Behaviour) -> bool:
    """A mission leaf (built-in or a user's) does its own work: if it loops, it is the loop."""
    return isinstance(node, MissionLeaf)


def located(exc: BaseException) -> str:
    """`exc`'s sentence, led by where its node was written (file:line) when that is known."""
    node = raising_node(exc)
    source = getattr(node, "bt_source", None) if node is not None else None
    return f"{source}: {exc}" if source else str(exc)


def run_time_error(exc: BaseException, budget_s: float) -> str:
    """One sentence for an error raised mid-flight: where the node was written, its name,
    and what went wrong."""
    nodes = raising_nodes(exc)
    node = nodes[-1] if nodes else None
    where = f"{node_where(node)}: " if node is not None else ""
    if isinstance(exc, TickOverrun):
        # Where the watchdog found the tick: in a loop's synchronous child (a Repeat over an
        # AlwaysSuccess) the innermost parent on the stack is named, unless a leaf of its own
        # was looping. (Generator frames of suspended parents are not on the stack, so this
        # is where the tick was, not always the loop itself.)
        loops = [n for n in nodes if n.children]
        if loops and node is not None and not getattr(node, "children", None) and not _is_mission_leaf(node):
            where = f"{node_where(loops[-1])} (at {node.name}): "
        return (f"{where}one tick ran for more than {budget_s:g} s of wall time without yielding (a loop that "
                "cannot make progress), so the watchdog stopped it")
    text = " ".join(str(exc).split())[:300] or "no message"
    return f"{where}{type(exc).__name__} at run time: {text}"
