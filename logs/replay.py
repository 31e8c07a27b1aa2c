"""Replay: the log stands in for the world. `ReplayDrone` / `ReplayCoBot` return the logged
observations tick by tick, `ReplayBackend` is the mission clock of the log, and `check()`
re-runs a tree (the attached one, or another) over them with the ordinary MissionRunner,
comparing every command (bit-exact floats and the issuing node) and every node's status
with what the log says the tree did.

Everything needed comes from the log's attachments (mission.xml, config.yaml,
profile.yaml), so a log replays on its own. The mission context is built exactly as
`mission.missions.sim_mission` builds it (both call `mission.missions.build_context`).

Layering note: replay needs mission/ (registry, XML loader, runner), which sits above
logs/ in DESIGN.md; those imports are made inside the functions that need them, so
importing `logs` never imports `mission` (mission/cli imports logs.cli)."""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from control import VelocityCommand
from logs.reader import REPLAY_TOPICS, LoggedTick, LogError, McapLog
from robots.interfaces import CoBot, CoBotStatus, Drone, LinkStatus, Observation


class EndOfLog(Exception):
    """The backend was asked to advance past the last logged tick."""


class _Diverged(Exception):
    """Stops the runner at the first divergence (check() catches it)."""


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

    def marker_position(self, name: str) -> None:
        return None          # no ground truth

    def area_at(self, x: float, y: float) -> None:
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


# Building the mission as sim_mission does -------------------------------------------------
def _yaml(text: bytes, where: str) -> Any:
    """An attachment's YAML, safe-loaded and bounded like a file (ConfigError naming `where`)."""
    from robots.schema import parse_yaml

    return parse_yaml(text, where)


def load_logged_mission(log: McapLog, tree: str | Path | None = None) -> tuple[Any, Any, Any, str]:
    """(root, config, profile, tree description) rebuilt from a log's attachments (or
    `tree`, an XML file, instead of the attached tree)."""
    from mission.config import check_tree_markers, parse_config
    from mission.missions import mission_registry
    from mission.xml import load_tree
    from robots.profiles import load_profile, parse_profile, profile_names

    files = log.attachments()
    where = str(log.path)
    if "config.yaml" not in files:
        raise LogError(f"{where}: the log has no config.yaml attachment, so it cannot be replayed")
    config = parse_config(_yaml(files["config.yaml"], f"{where}:config.yaml"), f"{where}:config.yaml")
    if "profile.yaml" in files:
        profile = parse_profile(_yaml(files["profile.yaml"], f"{where}:profile.yaml"), f"{where}:profile.yaml")
    elif config.profile in profile_names():
        profile = load_profile(config.profile)
    else:   # a path written in someone's log is not a file to read here
        raise LogError(f"{where}: the log has no profile.yaml attachment and its config names profile "
                       f"{config.profile[:60]!r}, which is not a bundled one, so it cannot be replayed")
    registry = mission_registry()
    if tree is not None:
        root = load_tree(Path(tree), registry)
        described = str(tree)
    else:
        if "mission.xml" not in files:
            raise LogError(f"{where}: the log has no mission.xml attachment; give the tree with --tree")
        root = load_tree(files["mission.xml"], registry, source=f"{where}:mission.xml")
        described = "mission.xml (attached)"
    check_tree_markers(config, root)
    return root, config, profile, described


# Comparing --------------------------------------------------------------------------------
def _bits(x: float) -> bytes:
    return struct.pack("<d", x)


def _command_text(c: VelocityCommand) -> str:
    return f"(vx={c.vx!r}, vy={c.vy!r}, vz={c.vz!r}, yaw_rate={c.yaw_rate!r})"


class _Comparer:
    """A runner observer checking each replayed tick against the logged one."""

    def __init__(self, backend: ReplayBackend) -> None:
        self.backend = backend
        self.ticks = 0
        self.divergence: Divergence | None = None
        self.unmatched: set[str] = set()

    def __call__(self, tick: Any) -> None:
        from logs.messages import tree_nodes

        logged = self.backend.current
        self.ticks += 1
        replayed = {path: node for path, node in tree_nodes(tick.root)}
        wrong = []
        for node in logged.tree_status.nodes:
            mine = replayed.get(node.path)
            if mine is None:
                self.unmatched.add(node.path)
                continue
            if mine.status.name != node.status:
                wrong.append((node.path.count("/"), node, mine.status.name))
        if wrong:
            # The deepest node that changed is the cause; its parents only follow it.
            depth = max(w[0] for w in wrong)
            first = next(w for w in wrong if w[0] == depth)
            self._diverge(Divergence(logged.index, logged.stamp_ns, "status", first[1].path, first[1].status,
                                     first[2], tuple(w[1].path for w in wrong if w is not first)))
        c, lc = tick.command, logged.command
        if any(_bits(a) != _bits(b) for a, b in ((c.vx, lc.vx), (c.vy, lc.vy), (c.vz, lc.vz),
                                                  (c.yaw_rate, lc.yaw_rate))):
            self._diverge(Divergence(logged.index, logged.stamp_ns, "command", tick.source,
                                     f"{_command_text(lc)} from {logged.source}", _command_text(c)))
        if tick.source != logged.source:
            self._diverge(Divergence(logged.index, logged.stamp_ns, "source", tick.source, logged.source,
                                     tick.source))

    def _diverge(self, divergence: Divergence) -> None:
        self.divergence = divergence
        raise _Diverged()


def check(path: str | Path, tree: str | Path | None = None) -> ReplayReport:
    """Re-run the logged mission's tree (or `tree`, an XML file) over the logged
    observations and compare every command and node status with the log.

    Raises LogError for a file that cannot be replayed (missing, damaged, light mode, no
    attachments) and mission.xml's TreeError / robots.schema.ConfigError for a bad tree."""
    from mission.runner import MissionRunner

    with McapLog(path) as log:
        run = log.metadata().get("cosearch.run", {})
        if run.get("replayable", "true") != "true":
            raise LogError(f"{path}: recorded in light mode ({run.get('light', 'frames not all logged')}), "
                           "so it cannot be replayed")
        root, config, profile, described = load_logged_mission(log, tree)
        backend = ReplayBackend(log.ticks(REPLAY_TOPICS), str(path))
        from mission.missions import build_context

        context, odometry = build_context(config, profile, backend.drone, backend.cobot)
        comparer = _Comparer(backend)
        runner = MissionRunner(root, context, backend, time_limit_s=config.mission_time_s, safety=config.safety,
                               odometry=odometry, observers=[comparer])
        ended = False
        try:
            runner.run()
        except _Diverged:
            pass
        except EndOfLog:
            ended = True
        report = ReplayReport(str(path), comparer.ticks, comparer.divergence is None, comparer.divergence,
                              truncated=log.truncated, tree=described)
        if report.identical and not ended:
            # The tree finished; the log must finish on the same tick.
            try:
                backend.advance()
            except EndOfLog:
                pass
            else:
                nxt = backend.current
                report.identical = False
                report.first_divergence = Divergence(
                    nxt.index, nxt.stamp_ns, "end", "", f"the mission continues (tick {nxt.index})",
                    f"the tree finished ({root.status.name}) after tick {nxt.index - 1}")
        if comparer.unmatched:
            report.notes.append(f"{len(comparer.unmatched)} logged nodes are not in this tree and were not compared")
        return report
