"""What a mission shows Groot2: the tree numbered as BT.CPP numbers it, each node's status
as BT.CPP holds it, and, on demand, a FileLogger2 `.btlog` and a live publisher. The
runner feeds it (`ended` for each node that ends its tick) and gives it the mission
clock; everything else is the view's."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from py_trees.behaviour import Behaviour

from logs.btlog import BtlogWriter
from mission.groot2.publisher import DEFAULT_PORT, HEARTBEAT_S, LOOPBACK, Groot2Publisher
from mission.groot2.status import StatusTracker
from mission.groot2.tree import GrootTree
from mission.registry import NodeRegistry

__all__ = ["GrootView"]


class GrootView:
    """The Groot2 side of one run of `root`. `clock_ns` is the mission clock."""

    def __init__(self, root: Behaviour, registry: NodeRegistry, clock_ns: Callable[[], int]) -> None:
        self.tree = GrootTree(root, registry)
        self.tracker = StatusTracker(self.tree, lambda: clock_ns() // 1000)
        self.ended = self.tracker.ended
        self.btlog: BtlogWriter | None = None
        self.publisher: Groot2Publisher | None = None
        self._start_us: int | None = None
        self.tracker.attach()

    def write_btlog(self, path: str | Path, first_timestamp_us: int) -> BtlogWriter:
        """Record every transition to a .btlog at `path`, stamped from the first tick."""
        self.btlog = BtlogWriter(path, self.tree.xml(), first_timestamp_us)
        self.tracker.listeners.append(self._to_btlog)
        return self.btlog

    def _to_btlog(self, t_us: int, uid: int, status: int) -> None:
        if self._start_us is None:
            self._start_us = t_us
        assert self.btlog is not None
        self.btlog.add(t_us - self._start_us, uid, status)

    def started(self, start_ns: int) -> None:
        """The mission's first tick is at `start_ns`: the .btlog's offsets count from it."""
        self._start_us = start_ns // 1000

    def publish(self, host: str = LOOPBACK, port: int = DEFAULT_PORT, *,
                pause: Callable[[Behaviour], None] | None = None, resume: Callable[[Behaviour], None] | None = None,
                interrupted: Callable[[], bool] | None = None, heartbeat_s: float = HEARTBEAT_S) -> Groot2Publisher:
        """Serve Groot2 (Groot2Error, one sentence, when the port cannot be had)."""
        self.publisher = Groot2Publisher(self.tree, self.tracker, host=host, port=port, pause=pause,
                                         resume=resume, interrupted=interrupted, heartbeat_s=heartbeat_s).start()
        return self.publisher

    def close(self) -> None:
        if self.publisher is not None:
            self.publisher.close()
            self.publisher = None
        if self.btlog is not None:
            self.btlog.close()
        self.tracker.detach()
