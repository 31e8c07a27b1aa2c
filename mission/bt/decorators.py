"""BehaviorTree.CPP v4 decorators on py_trees (see mission.bt.controls for conventions).

Timeout and Delay measure the MISSION clock: the `now_ns` callable (int nanoseconds) that
the runner passes to `tree.setup(now_ns=...)`. They never read the wall clock, so a
simulated or replayed mission times out exactly as it did live.

Repeat and RetryUntilSuccessful loop inside one tick only when the child had been RUNNING;
after a child that finished within the tick they return RUNNING and emit a wake-up, as v4
does (emitWakeUpSignal), so a plain py_trees tick is bounded and one cycle long, and
`mission.bt.tick_once(root)` re-ticks from the root like BT.CPP's Tree::tickOnce().
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterator, Mapping
from typing import Any, ClassVar

import py_trees
from py_trees.behaviour import Behaviour
from py_trees.common import Access, Status

from behaviours.base import Port, PortError, PortsMixin, Scope, is_reference, reference_key, scope_of
from mission.bt.controls import SKIPPED, TickFrame, emit_wake_up, halt

__all__ = ["Decorator", "SteppedDecorator", "Inverter", "ForceSuccess", "ForceFailure", "KeepRunningUntilFailure",
           "RetryUntilSuccessful", "Repeat", "Timeout", "Delay", "RunOnce", "SubTree"]

_COMPLETED = (Status.SUCCESS, Status.FAILURE)
_KEY_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


class Decorator(TickFrame, PortsMixin, py_trees.decorators.Decorator):
    """Base of the BT.CPP decorators: one child, ports, the tick frame and halt handling.

    Subclasses either implement `update()` (the child is ticked first, as in py_trees) or
    override `_run()`, a generator that decides whether to tick the child."""

    KIND: ClassVar[str] = "Decorator"
    BT_ID: ClassVar[str] = ""

    def __init__(self, child: Behaviour, name: str | None = None, **ports: Any) -> None:
        py_trees.decorators.Decorator.__init__(self, name if name is not None else (self.BT_ID or type(self).__name__),
                                               child)
        self._init_ports(ports)
        self._clear()

    def _clear(self) -> None:
        """Forget per-run memory."""

    def _halt_memory(self) -> None:
        self._clear()

    def _tick_child(self) -> Iterator[Behaviour]:
        yield from self._ticked(self.decorated)

    def _run(self) -> Iterator[Behaviour]:
        yield from self._tick_child()
        return self.update()

    def stop(self, new_status: Status = Status.INVALID) -> None:
        if new_status == Status.INVALID:
            self._halt_memory()
        halt(self.decorated)
        self.terminate(new_status)
        self.status = new_status
        self.iterator = self.tick()


class SteppedDecorator(Decorator):
    """A decorator whose `_run()` decides whether to tick the child at all."""

    def update(self) -> Status:  # pragma: no cover - _run() replaces the tick-then-update frame
        raise AssertionError(f"{type(self).__name__} ticks through _run()")


class Inverter(Decorator, py_trees.decorators.Inverter):
    """Returns FAILURE when the child succeeds and SUCCESS when it fails; RUNNING while it runs."""

    BT_ID = "Inverter"


class ForceSuccess(Decorator, py_trees.decorators.FailureIsSuccess):
    """Returns SUCCESS when the child finishes, whatever its result; RUNNING while it runs."""

    BT_ID = "ForceSuccess"


class ForceFailure(Decorator, py_trees.decorators.SuccessIsFailure):
    """Returns FAILURE when the child finishes, whatever its result; RUNNING while it runs."""

    BT_ID = "ForceFailure"


class KeepRunningUntilFailure(Decorator):
    """Re-ticks the child after each SUCCESS and stays RUNNING; FAILURE when the child fails."""

    BT_ID = "KeepRunningUntilFailure"

    def update(self) -> Status:
        return Status.FAILURE if self.decorated.status == Status.FAILURE else Status.RUNNING


class RetryUntilSuccessful(SteppedDecorator):
    """Ticks a failing child again, up to num_attempts times in all.

    Ports: num_attempts (int, -1 = forever). SUCCESS as soon as the child succeeds,
    FAILURE after num_attempts failures, RUNNING while the child runs or between attempts."""

    BT_ID = "RetryUntilSuccessful"
    PORTS = (Port("num_attempts", int, description="Execute again a failing child up to N times. "
                                                   "Use -1 to create an infinite loop.", minimum=-1),)

    def _clear(self) -> None:
        self._tries = 0

    def _run(self) -> Iterator[Behaviour]:
        attempts = self.port("num_attempts")
        looping = self._tries < attempts or attempts == -1
        while looping:
            was_running = self.decorated.status == Status.RUNNING
            yield from self._tick_child()
            status = self.decorated.status
            if status == Status.SUCCESS:
                self._clear()
                return Status.SUCCESS
            if status == Status.RUNNING:
                return Status.RUNNING
            if status == SKIPPED:
                return SKIPPED
            self._tries += 1
            attempts = self.port("num_attempts")  # v4 re-reads it: a child may change it
            looping = self._tries < attempts or attempts == -1
            if not was_running and looping:
                emit_wake_up(self)
                return Status.RUNNING
        self._clear()
        return Status.FAILURE


class Repeat(SteppedDecorator):
    """Ticks a succeeding child again until it has succeeded num_cycles times.

    Ports: num_cycles (int, -1 = forever). SUCCESS after num_cycles successes, FAILURE as
    soon as the child fails, RUNNING while the child runs or between cycles."""

    BT_ID = "Repeat"
    PORTS = (Port("num_cycles", int, description="Repeat a successful child up to N times. "
                                                 "Use -1 to create an infinite loop.", minimum=-1),)

    def _clear(self) -> None:
        self._count = 0

    def _run(self) -> Iterator[Behaviour]:
        cycles = self.port("num_cycles")
        looping = self._count < cycles or cycles == -1
        while looping:
            was_running = self.decorated.status == Status.RUNNING
            yield from self._tick_child()
            status = self.decorated.status
            if status == Status.FAILURE:
                self._clear()
                return Status.FAILURE
            if status == Status.RUNNING:
                return Status.RUNNING
            if status == SKIPPED:
                return SKIPPED  # v4 keeps the count here
            self._count += 1
            looping = self._count < cycles or cycles == -1
            if not was_running and looping:
                emit_wake_up(self)
                return Status.RUNNING
        self._clear()
        return Status.SUCCESS


class _Clocked(SteppedDecorator):
    """A decorator that reads the mission clock given to setup(now_ns=...)."""

    def __init__(self, child: Behaviour, name: str | None = None, **ports: Any) -> None:
        super().__init__(child, name, **ports)
        self.now_ns: Callable[[], int] | None = None

    def setup(self, **kwargs: Any) -> None:
        self.now_ns = kwargs.get("now_ns", self.now_ns)

    def _now(self) -> int:
        if self.now_ns is None:
            raise RuntimeError(f"{self._label()} needs the mission clock: call tree.setup(now_ns=...) before ticking")
        return int(self.now_ns())


class Timeout(_Clocked):
    """Halts the child and returns FAILURE once it has been RUNNING for msec milliseconds.

    Ports: msec (int, mission clock; 0 = no timeout, as in v4). Otherwise returns the
    child's status. The time counts from this node's first tick of a run."""

    BT_ID = "Timeout"
    PORTS = (Port("msec", int, description="After a certain amount of time, halt() the child if it is still running.",
                  minimum=0),)

    def _clear(self) -> None:
        self._started_ns: int | None = None

    def _run(self) -> Iterator[Behaviour]:
        msec = self.port("msec")
        now = self._now()
        if self._started_ns is None:
            self._started_ns = now
        elif msec > 0 and now - self._started_ns >= msec * 1_000_000:
            halt(self.decorated)
            self._clear()
            return Status.FAILURE
        yield from self._tick_child()
        status = self.decorated.status
        if status in _COMPLETED:
            self._clear()
        return status


class Delay(_Clocked):
    """Waits delay_msec milliseconds of mission time (RUNNING), then ticks the child.

    Ports: delay_msec (int). After the delay returns the child's status; the next run
    waits again. With delay_msec 0 the child is ticked on the first tick."""

    BT_ID = "Delay"
    PORTS = (Port("delay_msec", int, description="Tick the child after a few milliseconds", minimum=0),)

    def _clear(self) -> None:
        self._started_ns: int | None = None

    def _run(self) -> Iterator[Behaviour]:
        delay = self.port("delay_msec")
        now = self._now()
        if self._started_ns is None:
            self._started_ns = now
        if now - self._started_ns < delay * 1_000_000:
            return Status.RUNNING
        yield from self._tick_child()
        status = self.decorated.status
        if status in _COMPLETED:
            self._clear()
        return status


class RunOnce(SteppedDecorator):
    """Ticks the child until it finishes once, then never again.

    Ports: then_skip (bool, default true). Afterwards it is SKIPPED (py_trees INVALID,
    which the controls step over) if then_skip, else it returns the child's first result
    forever. Being halted does not re-arm it."""

    BT_ID = "RunOnce"
    PORTS = (Port("then_skip", bool, True, "If true, skip after the first execution, otherwise return the "
                                           "same NodeStatus returned once by the child."),)

    def __init__(self, child: Behaviour, name: str | None = None, **ports: Any) -> None:
        super().__init__(child, name, **ports)
        self._result: Status | None = None

    def _halt_memory(self) -> None:
        pass

    def _run(self) -> Iterator[Behaviour]:
        skip = self.port("then_skip")
        if self._result is not None:
            return SKIPPED if skip else self._result
        yield from self._tick_child()
        status = self.decorated.status
        if status in _COMPLETED:
            self._result = status
        return status


_INTEGER = re.compile(r"-?[0-9]+\Z")
_REAL = re.compile(r"-?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\Z|-?(?:inf|infinity|nan)\Z", re.IGNORECASE)


def subtree_constant(value: Any) -> Any:
    """A SubTree's literal port value as BT.CPP 4.10 stores it in the subtree's blackboard:
    a whole number (no '.', 'e' or 'E') that fits 64 bits as an integer, else a number
    std::from_chars reads whole as a double, else the string (so `factor="2.5"` can be
    multiplied by a script)."""
    if not isinstance(value, str):
        return value
    if not any(c in value for c in ".eE") and _INTEGER.match(value) and -2**63 <= int(value) < 2**63:
        return int(value)
    if _REAL.match(value):
        number = float(value)
        if not math.isinf(number) or "inf" in value.lower():    # from_chars refuses what overflows
            return number
    return value


class SubTree(Decorator):
    """Runs another BehaviorTree in its own blackboard scope; returns the subtree's status.

    `tree_id` is the BehaviorTree ID; `remapping` maps the subtree's keys to this tree's:
    `target="{found}"` (the subtree's `target` is this scope's `found`), `target="{=}"`
    (same name), or a literal (`target="home"`, a constant local to the instance).
    `autoremap=True` (`_autoremap="true"`) shares every other key with the parent by name.
    """

    KIND = "SubTree"
    BT_ID = "SubTree"

    def __init__(self, tree_id: str, child: Behaviour, name: str | None = None, autoremap: bool = False,
                 remapping: Mapping[str, Any] | None = None, **more: Any) -> None:
        super().__init__(child, name if name is not None else tree_id)
        self.tree_id = tree_id
        self.named = name is not None        # BT.CPP names the instance's path by it, even when equal to the ID
        self.autoremap = autoremap
        self.remapping: dict[str, Any] = {**(remapping or {}), **more}
        for key, value in self.remapping.items():
            if not _KEY_NAME.match(key):
                raise PortError(f"SubTree {tree_id!r}: {key!r} is not a valid blackboard key name")
            if is_reference(value) and value != "{=}":
                try:
                    reference_key(value)
                except ValueError as exc:
                    raise PortError(f"SubTree {tree_id!r}: port {key!r}: {exc}") from None
        self._scope: Scope | None = None
        self._constants_client: py_trees.blackboard.Client | None = None

    def port_values(self) -> dict[str, Any]:
        return dict(self.remapping)

    def child_scope(self) -> Scope:
        """This instance's blackboard scope (created on first use)."""
        if self._scope is None:
            parent = scope_of(self)
            remaps: dict[str, str] = {}
            constants: dict[str, Any] = {}
            for key, value in self.remapping.items():
                if value == "{=}":
                    remaps[key] = key
                elif is_reference(value):
                    remaps[key] = reference_key(value)
                else:
                    constants[key] = subtree_constant(value)
            self._scope = Scope(parent.child_namespace(self.name), parent, remaps, constants, self.autoremap)
        return self._scope

    def _write_constants(self, overwrite: bool) -> None:
        scope = self.child_scope()
        if not scope.constants:
            return
        if self._constants_client is None:
            self._constants_client = self.attach_blackboard_client(name=f"{self.name}.constants")
        client = self._constants_client
        for key, value in scope.constants.items():
            absolute = scope.resolve(key)
            if not client.is_registered(absolute, Access.WRITE):
                client.register_key(absolute, Access.WRITE)
            if overwrite or not client.exists(absolute):
                client.set(absolute, value)

    def setup(self, **kwargs: Any) -> None:
        # BT.CPP writes the constants when it creates the tree; py_trees' setup is that moment.
        self._write_constants(overwrite=True)

    def initialise(self) -> None:
        # ... and again if reset_blackboard() ran after setup.
        self._write_constants(overwrite=False)

    def update(self) -> Status:
        return self.decorated.status
