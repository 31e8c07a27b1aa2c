"""Replay backends: the log stands in for the world. `ReplayDrone` / `ReplayCoBot` return
the logged observations tick by tick and `ReplayBackend` is the mission clock of the log;
`Divergence` and `ReplayReport` say how a re-run compared. Re-running a tree over a log
(mission.replay.check) is mission/'s: this module knows the log, not the mission."""

from __future__ import annotations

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
        self.calls: list[tuple[int, str]] = []      # (tick position, "takeoff" | "land")

    def read(self) -> Observation:
        return self._cursor.current.observation

    def send(self, command: VelocityCommand) -> None:
        self.sent.append(command)

    def takeoff(self) -> None:
        self.calls.append((self._cursor.position, "takeoff"))

    def land(self) -> None:
        self.calls.append((self._cursor.position, "land"))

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

    kind = "replay"

    def __init__(self, ticks: Iterator[LoggedTick], source: str = "the log") -> None:
        self.cursor = _Cursor(ticks, source)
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


@dataclass(frozen=True)
class Divergence:
    """The first place the replay differs from the log."""

    tick: int
    stamp_ns: int
    what: str            # "status" | "command" | "source" | "end"
    node: str            # the node's path (status), the issuing node (command), or ""
    expected: str        # what the log says
    actual: str          # what the replayed tree did
    also: tuple[str, ...] = ()     # other nodes whose status differs on the same tick

    def describe(self) -> str:
        where = f"tick {self.tick} (t = {self.stamp_ns * 1e-9:.3f} s)"
        if self.what == "status":
            more = f" (and {len(self.also)} more nodes)" if self.also else ""
            return f"{where}: node {self.node} is {self.actual}, the log says {self.expected}{more}"
        if self.what == "end":
            return f"{where}: {self.actual}; the log says {self.expected}"
        return f"{where}: {self.what} from {self.node}: replay {self.actual}, log {self.expected}"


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
