"""The simulated camera one frame ahead, on a thread of its own (issue 32's pipelining).

A frame the drone delivers at a read was captured `video_delay` earlier (75-120 ms on the
AR.Drone 2.0), so its pose is already in the drone's history a tick before the read: the
next frame can be rendered, noised and encoded while this tick's frame is decoded and its
tree, log and physics run (the two halves take about the same time). OpenCV and PyAV
release the GIL, so the two threads overlap on two cores. Pinned kernels on both threads
rely on perception.portable's switch, which holds on every thread.

The frames are the same bytes as without it: one thread makes them, in read order, from the
same inputs (a pose sample taken when the job starts, never the live state), and the next
read takes exactly the frame made for its time. A read at another time than announced
(a step without a read) would leave the encoder holding a frame no log has: it is refused
with a RuntimeError, never papered over."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Generic, TypeVar

T = TypeVar("T")


class FrameAhead(Generic[T]):
    """At most one frame in the making, for one announced read time.

    `start(read_ns, make)` runs `make()` on the camera thread (made on first use);
    `take(read_ns)` waits for it and returns its result, or None when nothing was started.
    `close()` ends the thread (a pending frame is finished first)."""

    def __init__(self) -> None:
        self._executor: ThreadPoolExecutor | None = None
        self._pending: tuple[int, Future] | None = None

    def start(self, read_ns: int, make: Callable[[], T]) -> None:
        if self._pending is not None:
            raise RuntimeError("the simulated camera already makes a frame ahead; take it before starting another")
        if self._executor is None:
            self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sim-camera")
        self._pending = (read_ns, self._executor.submit(make))

    def take(self, read_ns: int) -> T | None:
        if self._pending is None:
            return None
        made_for, future = self._pending
        self._pending = None
        result = future.result()         # the job's own exception, if it raised
        if made_for != read_ns:
            raise RuntimeError(f"the simulated camera made a frame for t={made_for} ns but was read at "
                               f"t={read_ns} ns: with frames made ahead, every tick must read the drone once")
        return result

    def close(self) -> None:
        if self._executor is not None:
            self._executor.shutdown(wait=True)
            self._executor = None
        self._pending = None
