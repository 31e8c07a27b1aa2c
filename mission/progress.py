"""Showing a mission while it flies: a rich status line on a terminal, a plain line every
few seconds of mission time elsewhere (CI, pipes)."""

from __future__ import annotations

import math
import sys
import time

from rich.console import Console
from rich.live import Live

from mission.runner import Tick

PLAIN_EVERY_S = 10.0


def running_leaf(tick: Tick) -> str:
    tip = tick.root.tip()
    return tip.name if tip is not None else "-"


class MissionProgress:
    """A runner observer: mission time, phase (the running leaf) and distance flown
    (ground truth in simulation, else from navdata velocity)."""

    def __init__(self, stream=None) -> None:
        self.stream = stream or sys.stdout
        self.console = Console(file=self.stream)
        self.live: Live | None = None
        self.distance_m = 0.0
        self._last_xy: tuple[float, float] | None = None
        self._next_plain_s = 0.0

    def __enter__(self) -> "MissionProgress":
        if self.console.is_terminal:
            self.live = Live(console=self.console, refresh_per_second=8, transient=True)
            self.live.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        if self.live is not None:
            self.live.__exit__(*exc)

    def __call__(self, tick: Tick) -> None:
        t = tick.stamp_ns * 1e-9
        if tick.truth is not None:
            xy = (tick.truth.drone.x, tick.truth.drone.y)
            if self._last_xy is not None and tick.observation.navdata.state.value != "landed":
                self.distance_m += math.dist(xy, self._last_xy)
            self._last_xy = xy
        line = f"  t {t:6.1f} s   {running_leaf(tick):<24} flown {self.distance_m:5.1f} m"
        if self.live is not None:
            if tick.index % 5 == 0:
                self.live.update(line)
        elif t >= self._next_plain_s:
            print(line, file=self.stream, flush=True)
            self._next_plain_s += PLAIN_EVERY_S


class RealTimePacer:
    """A runner observer that holds a simulated mission to the wall clock (at `speed` times
    real time), so a person can watch it live (Groot2, Foxglove). Each tick waits until
    its share of wall time has passed since the last; a pause (a breakpoint) is not made
    up afterwards."""

    def __init__(self, speed: float = 1.0) -> None:
        self.speed = speed
        self._last: tuple[int, float] | None = None     # (mission ns, wall s) of the last tick

    def __call__(self, tick: Tick) -> None:
        now = time.monotonic()
        if self._last is not None:
            due = self._last[1] + (tick.stamp_ns - self._last[0]) * 1e-9 / self.speed
            if due > now:
                time.sleep(due - now)
                now = due
        self._last = (tick.stamp_ns, now)
