"""BehaviorTree.CPP v4's parallel controls on py_trees (one thread; see mission.bt.controls
for the conventions): Parallel (thresholds of successes and failures) and ParallelAll
(every child runs to completion)."""

from __future__ import annotations

from collections.abc import Iterator

from py_trees.behaviour import Behaviour
from py_trees.common import Status

from behaviours.base import Port
from mission.bt.controls import SKIPPED, Control

__all__ = ["Parallel", "ParallelAll"]


class Parallel(Control):
    """Ticks all children that have not finished yet, every tick, in one thread.

    Ports: success_count (int, default -1 = all children), failure_count (int, default 1);
    negative values count from the number of children as Python indices do (-1 = all,
    -2 = all but one). SUCCESS when success_count children succeeded, FAILURE when
    failure_count failed or success has become impossible; either way the children still
    running are halted. RUNNING otherwise. A finished child is not ticked again until the
    Parallel itself finishes."""

    BT_ID = "Parallel"
    PORTS = (
        Port("success_count", int, -1, "number of children that need to succeed to trigger a SUCCESS"),
        Port("failure_count", int, 1, "number of children that need to fail to trigger a FAILURE"),
    )

    def _clear(self) -> None:
        self._completed: set[int] = set()
        self._successes = 0
        self._failures = 0

    @staticmethod
    def threshold(value: int, children: int) -> int:
        """BT.CPP's successThreshold()/failureThreshold() for `children` children."""
        return max(children + value + 1, 0) if value < 0 else value

    def _run(self) -> Iterator[Behaviour]:
        n = len(self.children)
        success_port = self.port("success_count")
        required_success = self.threshold(success_port, n)
        required_failure = self.threshold(self.port("failure_count"), n)
        if n < required_success or n < required_failure:
            raise RuntimeError(f"{self._label()}: {n} children cannot reach success_count {required_success} "
                               f"/ failure_count {required_failure}")
        skipped = 0
        for index, child in enumerate(self.children):
            if index not in self._completed:
                yield from self._tick_child(child)
                status = child.status
                if status == SKIPPED:
                    skipped += 1
                elif status == Status.SUCCESS:
                    self._completed.add(index)
                    self._successes += 1
                elif status == Status.FAILURE:
                    self._completed.add(index)
                    self._failures += 1
            if self._successes >= required_success or (
                    success_port < 0 and self._successes + skipped >= required_success):
                self._clear()
                self._halt_children()
                return Status.SUCCESS
            if n - self._failures < required_success or self._failures == required_failure:
                self._clear()
                self._halt_children()
                return Status.FAILURE
        return SKIPPED if skipped == n else Status.RUNNING


class ParallelAll(Control):
    """Ticks every child that has not finished yet until all have finished.

    Ports: max_failures (int, default 1; negative counts from the number of children as
    in Parallel). SUCCESS once every child finished (or was SKIPPED) with fewer than
    max_failures failures, FAILURE once they all finished with at least max_failures;
    RUNNING otherwise; SKIPPED when every child was SKIPPED in this tick. A finished child
    is not ticked again until the ParallelAll itself finishes."""

    BT_ID = "ParallelAll"
    PORTS = (Port("max_failures", int, 1, "If the number of children returning FAILURE exceeds this value, "
                                          "ParallelAll returns FAILURE"),)

    def _clear(self) -> None:
        self._completed: set[int] = set()
        self._failures = 0

    def _run(self) -> Iterator[Behaviour]:
        n = len(self.children)
        threshold = Parallel.threshold(self.port("max_failures"), n)
        if n < threshold:
            raise RuntimeError(f"{self._label()}: {n} children can never reach max_failures {threshold}")
        skipped = 0
        for index, child in enumerate(self.children):
            if index in self._completed:
                continue
            yield from self._tick_child(child)
            status = child.status
            if status in (Status.SUCCESS, Status.FAILURE):
                self._completed.add(index)
                self._failures += status == Status.FAILURE
            elif status == SKIPPED:
                skipped += 1
        if skipped == n:
            return SKIPPED
        if skipped + len(self._completed) >= n:
            failed = self._failures >= threshold
            self._halt_children()
            self._clear()
            return Status.FAILURE if failed else Status.SUCCESS
        return Status.RUNNING
