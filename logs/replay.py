"""Replay backends: the log stands in for the world. `ReplayDrone` / `ReplayCoBot` return
the logged observations tick by tick and `ReplayBackend` is the mission clock of the log;
`Divergence` and `ReplayReport` say how a re-run compared. Re-running a tree over a log
(mission.replay.check) is mission/'s: this module knows the log, not the mission."""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from dataclasses import dataclass, field

from control import VelocityCommand
from logs.reader import LoggedTick, LogError
from robots.interfaces import CoBot, CoBotStatus, Drone, LinkStatus, Observation


class EndOfLog(Exception):
    """The backend was asked to advance past the last logged tick."""


class _Cursor:
    """The current tick of a log being replayed, shared by the drone, CoBot and clock."""

    def __init__(self, ticks: Iterator[LoggedTick], source: str = "the log") -> None:
        self._ticks = ticks
        try:
            self.current = next(ticks)
        except StopIteration:
            raise LogError(f"{source}: the log holds no complete tick to replay") from None
        self.position = 0

    def advance(self) -> None:
        try:
            self.current = next(self._ticks)
        except StopIteration:
            raise EndOfLog() from None
        self.position += 1


class ReplayDrone(Drone):
    """A Drone whose read() is the logged observation of the current tick; what the tree
    asks of it (send, takeoff, land) is recorded, not acted on."""

    def __init__(self, cursor: _Cursor) -> None:
        self._cursor = cursor
        self.sent: list[VelocityCommand] = []
        self.calls: list[tuple[int, str]] = []      # (tick position, "takeoff" | "land" | "charge" | "stop charging")

    def read(self) -> Observation:
        return self._cursor.current.observation

    def send(self, command: VelocityCommand) -> None:
        self.sent.append(command)

    def takeoff(self) -> None:
        self.calls.append((self._cursor.position, "takeoff"))

    def land(self) -> None:
        self.calls.append((self._cursor.position, "land"))

    def charge(self, on: bool) -> bool:
        # The logged navdata carries the charge; the request is recorded like take-off.
        self.calls.append((self._cursor.position, "charge" if on else "stop charging"))
        return True

    def link(self) -> LinkStatus:
        return self._cursor.current.link


class ReplayCoBot(CoBot):
    """A CoBot whose read() is the logged status of the current tick; calls are recorded."""

    def __init__(self, cursor: _Cursor) -> None:
        self._cursor = cursor
        self.calls: list[tuple[int, str, str | None]] = []

    def read(self) -> CoBotStatus:
        return self._cursor.current.cobot_status

    def navigate_to(self, place: str) -> None:
        self.calls.append((self._cursor.position, "navigate_to", place))

    def cancel(self) -> None:
        self.calls.append((self._cursor.position, "cancel", None))


class ReplayBackend:
    """A `mission.runner.MissionRunner` backend over a log: now_ns() is the current tick's
    logged time, advance() moves to the next tick and raises EndOfLog after the last."""

    live = False
    replayed = True

    def __init__(self, ticks: Iterator[LoggedTick], source: str = "the log") -> None:
        # The tree's ticks only: a safety landing after them is the runner's, not the tree's.
        self.cursor = _Cursor(itertools.takewhile(lambda tick: tick.phase == "tree", ticks), source)
        self.drone = ReplayDrone(self.cursor)
        self.cobot = ReplayCoBot(self.cursor)

    @property
    def current(self) -> LoggedTick:
        return self.cursor.current

    def now_ns(self) -> int:
        return self.cursor.current.stamp_ns

    def advance(self) -> None:
        self.cursor.advance()

    def truth(self) -> None:
        return None

    def landing(self) -> None:
        return None

    def marker_position(self, name: str) -> None:
        return None          # no ground truth

    def area_at(self, x: float, y: float) -> None:
        return None


# How a node's status reads in a divergence: what it had done by that tick.
_STATUS_PHRASES = {"SUCCESS": "had succeeded", "FAILURE": "had failed", "RUNNING": "was still running",
                   "INVALID": "was not ticked"}


def _status_phrase(status: str) -> str:
    return _STATUS_PHRASES.get(status, f"was {status}")


@dataclass(frozen=True)
class Divergence:
    """The first place the replay differs from the log.

    describe() is one line that leads with what changed in the tree: the first node whose
    status differs (for a command or source divergence, `status`, found by replaying on past
    it, since a command usually parts a tick or more before any status does), then the
    command, with 4 significant digits (mission.replay.command_texts)."""

    tick: int
    stamp_ns: int
    what: str            # "status" | "command" | "source" | "transition" | "end"
    node: str            # the node's path (status), the issuing node (command), or ""
    expected: str        # what the log says
    actual: str          # what the replayed tree did
    also: tuple[str, ...] = ()     # other nodes whose status differs on the same tick
    # A command or source divergence: the first status divergence after it (None if none
    # showed in the `looked_ahead` ticks replayed past it, or the log or tree ended first).
    status: "Divergence | None" = None
    looked_ahead: int = 0
    command: str = ""    # a status divergence: "command from X: replay ..., log ..." when that differs too

    def _where(self) -> str:
        return f"tick {self.tick} (t = {self.stamp_ns * 1e-9:.3f} s)"

    def _node_text(self, at: str = "") -> str:
        n = len(self.also)
        more = f" (and {n} more node{'s' if n > 1 else ''})" if n else ""
        return (f"node {self.node} {_status_phrase(self.expected)} in the log but {_status_phrase(self.actual)} "
                f"in the replay{at}{more}")

    def describe(self) -> str:
        where = self._where()
        if self.what == "status":
            return f"{where}: {self._node_text()}" + (f"; {self.command}" if self.command else "")
        if self.what == "end":
            return f"{where}: {self.actual}; the log says {self.expected}"
        if self.what == "transition":
            return f"{where}: {self.node} took {self.actual}, the log {self.expected}"
        if self.status is not None:
            return (f"{where}: {self.status._node_text(f' at tick {self.status.tick}')}, after the {self.what} "
                    f"from {self.node} differed: replay {self.actual}, log {self.expected}")
        quiet = (f"; no node's status differs in the {self.looked_ahead} ticks replayed after it"
                 if self.looked_ahead else "")
        return f"{where}: {self.what} from {self.node}: replay {self.actual}, log {self.expected}{quiet}"


@dataclass
class ReplayReport:
    path: str
    ticks: int                        # ticks replayed and compared
    identical: bool
    first_divergence: Divergence | None = None
    truncated: bool = False
    tree: str = "mission.xml (attached)"
    notes: list[str] = field(default_factory=list)

    def summary(self) -> str:
        cut = " (the log was cut short; every tick that survived)" if self.truncated else ""
        if self.identical:
            return f"{self.ticks} ticks replayed, identical{cut}"
        assert self.first_divergence is not None
        return f"{self.ticks} ticks replayed, diverged at {self.first_divergence.describe()}"
