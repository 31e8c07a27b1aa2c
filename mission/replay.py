"""Re-running a tree over a log: `check()` rebuilds the logged mission from the log's
attachments (mission.xml, config.yaml, profile.yaml, so a log replays on its own), runs
its tree (or another) with the ordinary MissionRunner over logs.replay's backend, and
compares every command (bit-exact floats and the issuing node) and every node's status
with what the log says the tree did. The mission context is built exactly as
`mission.missions.sim_mission` builds it (both call `build_context`)."""

from __future__ import annotations

import dataclasses
import struct
from pathlib import Path
from typing import Any

from py_trees.behaviour import Behaviour

from control import VelocityCommand
from logs import messages as m
from logs.environment import ENVIRONMENT_METADATA, differences, numeric_environment
from logs.reader import REPLAY_TOPICS, LogError, McapLog
from logs.replay import Divergence, EndOfLog, ReplayBackend, ReplayReport
from mission.config import MissionConfig, check_tree_markers, parse_config
from behaviours import MapArea
from mission.missions import MAP_AREAS_ATTACHMENT, build_context, map_areas_from_json, mission_registry
from mission.registry import NodeRegistry
from mission.runner import MissionRunner, Tick
from mission.recording import CHART_ATTACHMENT_PREFIX, start_time_us
from mission.xml import load_tree
from perception import Vision
from perception.portable import NUMERICS
from robots.profiles import PlatformProfile, load_profile, parse_profile, profile_names
from robots.schema import parse_yaml


class _Diverged(Exception):
    """Stops the runner at the first divergence (check() catches it)."""



# Building the mission as sim_mission does -------------------------------------------------
def _yaml(text: bytes, where: str) -> Any:
    """An attachment's YAML, safe-loaded and bounded like a file (ConfigError naming `where`)."""
    return parse_yaml(text, where)


def logged_vision(log: McapLog) -> Vision | None:
    """Detectors for the mission's markers (the config.yaml attachment; None without one):
    what `log export --video` draws on the frames no leaf looked at."""
    files = log.attachments()
    if "config.yaml" not in files:
        return None
    where = f"{log.path}:config.yaml"
    return Vision(parse_config(_yaml(files["config.yaml"], where), where).markers)


def logged_map_areas(log: McapLog) -> dict[str, MapArea]:
    """The building map's search areas the mission's leaves read (the map_areas.json
    attachment; none in a log without one)."""
    files = log.attachments()
    if MAP_AREAS_ATTACHMENT not in files:
        return {}
    return map_areas_from_json(files[MAP_AREAS_ATTACHMENT], f"{log.path}:{MAP_AREAS_ATTACHMENT}")


def load_logged_mission(log: McapLog, tree: str | Path | None = None, registry: NodeRegistry | None = None
                        ) -> tuple[Behaviour, MissionConfig, PlatformProfile, str]:
    """(root, config, profile, tree description) rebuilt from a log's attachments (or
    `tree`, an XML file, instead of the attached tree), with the nodes of `registry`
    (default: mission.missions.mission_registry(); your own leaves included)."""
    files = log.attachments()
    where = str(log.path)
    if "config.yaml" not in files:
        raise LogError(f"{where}: the log has no config.yaml attachment, so it cannot be replayed")
    config = parse_config(_yaml(files["config.yaml"], f"{where}:config.yaml"), f"{where}:config.yaml")
    if "profile.yaml" in files:
        data = _yaml(files["profile.yaml"], f"{where}:profile.yaml")
        if _format_major(log) < 2 and isinstance(data, dict) and isinstance(data.get("camera"), dict):
            # Format 1.x profiles predate camera.codec; a replay decodes nothing of theirs
            # (their frames are raw), so the bundled ARDrone 2.0 stream stands in.
            data["camera"].setdefault("codec", dataclasses.asdict(load_profile("ardrone2").codec))
        profile = parse_profile(data, f"{where}:profile.yaml")
    elif config.profile in profile_names():
        profile = load_profile(config.profile)
    else:   # a path written in someone's log is not a file to read here
        raise LogError(f"{where}: the log has no profile.yaml attachment and its config names profile "
                       f"{config.profile[:60]!r}, which is not a bundled one, so it cannot be replayed")
    registry = registry if registry is not None else mission_registry()
    if tree is not None:
        root = load_tree(Path(tree), registry)
        described = str(tree)
    else:
        if "mission.xml" not in files:
            raise LogError(f"{where}: the log has no mission.xml attachment; give the tree with --tree")
        charts = {name[len(CHART_ATTACHMENT_PREFIX):]: text.decode("utf-8") if isinstance(text, bytes) else text
                  for name, text in files.items() if name.startswith(CHART_ATTACHMENT_PREFIX)}
        root = load_tree(files["mission.xml"], registry, source=f"{where}:mission.xml", charts=charts)
        described = "mission.xml (attached)"
    check_tree_markers(config, root)
    return root, config, profile, described


def _format_major(log: McapLog) -> int:
    version = log.metadata().get("cosearch.run", {}).get("format_version", "1.0")
    try:
        return int(version.split(".")[0])
    except ValueError:
        return 0


def logged_numerics(log: McapLog) -> bool:
    """True for a log recorded with this version's portable numerics (perception.portable),
    False for one recorded before them; a LogError for numerics this version does not know."""
    numerics = log.metadata().get("cosearch.run", {}).get("numerics")
    if numerics is None:
        return False
    if numerics != NUMERICS:
        raise LogError(f"{log.path}: recorded with numerics {numerics[:40]!r}; this version replays "
                       f"{NUMERICS!r} (and logs from before it)")
    return True


def written_by(log: McapLog) -> str:
    """"log format X by cosearch Y", from the log's own metadata."""
    run = log.metadata().get("cosearch.run", {})
    return f"log format {run.get('format_version', '?')} by cosearch {run.get('cosearch_version', '?')}"


# Comparing --------------------------------------------------------------------------------
def _bits(x: float) -> bytes:
    return struct.pack("<d", x)


_AXES = ("vx", "vy", "vz", "yaw_rate")
# After a command or source divergence, how many more ticks the replay runs looking for the
# first node whose status differs (5 s at the simulator's 30 Hz): the tree's own account of
# what changed, which usually follows a command by a tick or two.
STATUS_LOOK_AHEAD_TICKS = 150


def _number(x: float, digits: int) -> str:
    return f"{x:.{digits}g}"


def command_texts(replayed: VelocityCommand, logged: VelocityCommand) -> tuple[str, str]:
    """The two commands as "(vx=..., vy=..., vz=..., yaw_rate=...)", each component with 4
    significant digits, or as many more as it takes to print two different floats apart
    (float.hex where even 17 do not: NaNs of different bits)."""
    mine, theirs = [], []
    for axis in _AXES:
        a, b = getattr(replayed, axis), getattr(logged, axis)
        digits = 4
        while _bits(a) != _bits(b) and _number(a, digits) == _number(b, digits) and digits < 17:
            digits += 1
        ta, tb = _number(a, digits), _number(b, digits)
        if _bits(a) != _bits(b) and ta == tb:
            ta, tb = a.hex(), b.hex()
        mine.append(f"{axis}={ta}")
        theirs.append(f"{axis}={tb}")
    return f"({', '.join(mine)})", f"({', '.join(theirs)})"


class _Comparer:
    """A runner observer checking each replayed tick against the logged one.

    At the first status divergence it stops the run. At a command or source divergence it
    lets the run go on, comparing statuses only, for up to STATUS_LOOK_AHEAD_TICKS more ticks
    so the divergence can name the first node that then behaves differently; `ticks` counts
    the ticks up to the divergence, not those looked ahead."""

    def __init__(self, backend: ReplayBackend) -> None:
        self.backend = backend
        self.ticks = 0
        self.divergence: Divergence | None = None
        self.unmatched: set[str] = set()
        self._index = m.TreeIndex()
        self._ahead = 0

    @property
    def looking_ahead(self) -> bool:
        """True once a divergence is found: the run goes on only to look for a status past a
        command or source divergence (a status divergence stops it at once)."""
        return self.divergence is not None

    def __call__(self, tick: Tick) -> None:
        logged = self.backend.current
        status = self._status(tick)
        if self.divergence is not None:
            self._ahead += 1
            if status is not None:
                self._stop(dataclasses.replace(self.divergence, status=status))
            if self._ahead >= STATUS_LOOK_AHEAD_TICKS:
                self._stop(dataclasses.replace(self.divergence, looked_ahead=self._ahead))
            return
        self.ticks += 1
        c, lc = tick.command, logged.command
        command = None
        if any(_bits(getattr(c, a)) != _bits(getattr(lc, a)) for a in _AXES):
            mine, theirs = command_texts(c, lc)
            # The log's issuing node only when it is not the replay's (a source divergence too).
            from_log = f" from {logged.source}" if logged.source != tick.source else ""
            command = Divergence(logged.index, logged.stamp_ns, "command", tick.source, theirs + from_log, mine)
        if status is not None:
            text = (f"command from {command.node}: replay {command.actual}, log {command.expected}"
                    if command is not None else "")
            self._stop(dataclasses.replace(status, command=text))
        chart = self._transition(tick)
        if chart is not None:
            self._stop(chart)
        if command is None and tick.source != logged.source:
            command = Divergence(logged.index, logged.stamp_ns, "source", tick.source, logged.source, tick.source)
        self.divergence = command       # None: identical so far; else look ahead for a status

    def _transition(self, tick: Tick) -> Divergence | None:
        """The first statechart transition that differs from the log's on this tick."""
        logged = self.backend.current.chart_transitions
        charts = getattr(tick.context, "charts", None) or {}
        mine = tuple((name, *t) for name, c in sorted(charts.items()) if c.get("stamp_ns") == tick.stamp_ns
                     for t in c["transitions"])
        if mine == logged:
            return None
        for i in range(max(len(mine), len(logged))):
            a = mine[i] if i < len(mine) else None
            b = logged[i] if i < len(logged) else None
            if a != b:
                text = lambda t: "none" if t is None else f"{t[1] or '(eventless)'}: {t[2]} -> {t[3]}"
                chart = (b or a)[0]
                return Divergence(self.backend.current.index, self.backend.current.stamp_ns, "transition",
                                  f"chart {chart}", text(b), text(a))
        return None

    def _status(self, tick: Tick) -> Divergence | None:
        """A status divergence on this tick (None if every node's status matches the log)."""
        logged = self.backend.current
        replayed = self._index.by_path(tick.root)
        wrong = []
        for node in logged.tree_status.nodes:
            mine = replayed.get(node.path)
            if mine is None:
                self.unmatched.add(node.path)
                continue
            if mine.status.name != node.status:
                wrong.append((node.path.count("/"), node, mine.status.name))
        if not wrong:
            return None
        # The deepest node that changed is the cause; its parents only follow it.
        depth = max(w[0] for w in wrong)
        first = next(w for w in wrong if w[0] == depth)
        return Divergence(logged.index, logged.stamp_ns, "status", first[1].path, first[1].status, first[2],
                          tuple(w[1].path for w in wrong if w is not first))

    def result(self) -> Divergence | None:
        """The divergence, if any, saying how far the replay looked past it for a status
        (the log or the tree may have ended before STATUS_LOOK_AHEAD_TICKS)."""
        d = self.divergence
        if d is not None and d.what != "status" and d.status is None and not d.looked_ahead and self._ahead:
            return dataclasses.replace(d, looked_ahead=self._ahead)
        return d

    def _stop(self, divergence: Divergence) -> None:
        self.divergence = divergence
        raise _Diverged()


def check(path: str | Path, tree: str | Path | None = None, registry: NodeRegistry | None = None, *,
          btlog: str | Path | None = None) -> ReplayReport:
    """Re-run the logged mission's tree (or `tree`, an XML file) over the logged
    observations and compare every command and node status with the log. `registry`
    (mission.registry.NodeRegistry) holds the nodes, your own leaves included. `btlog`:
    also write the replayed tree's statuses as Groot2's FileLogger2 file there (the same
    bytes the run wrote beside its log, when the replay is identical).

    Raises LogError for a file that cannot be replayed (missing, damaged, light mode, no
    attachments) and mission.xml's TreeError / robots.schema.ConfigError for a bad tree."""
    with McapLog(path) as log:
        run = log.metadata().get("cosearch.run", {})
        if run.get("replayable", "true") != "true":
            raise LogError(f"{path}: recorded in light mode ({run.get('light', 'frames not all logged')}), "
                           "so it cannot be replayed")
        portable = logged_numerics(log)
        root, config, profile, described = load_logged_mission(log, tree, registry)
        backend = ReplayBackend(log.ticks(REPLAY_TOPICS), str(path))
        context, odometry = build_context(config, profile, backend.drone, backend.cobot, logged_map_areas(log),
                                          portable=portable)
        comparer = _Comparer(backend)
        runner = MissionRunner(root, context, backend, time_limit_s=config.mission_time_s, safety=config.safety,
                               odometry=odometry, observers=[comparer], wire_precision=portable)
        if btlog is not None:
            started = log.metadata().get("cosearch.run", {}).get("start_time")
            view = runner.groot_view(registry if registry is not None else mission_registry())
            view.write_btlog(btlog, start_time_us(started) if started else 0)
        ended = False
        try:
            runner.run()
        except _Diverged:
            pass
        except EndOfLog:
            ended = True
        except Exception:
            # Past a command divergence the tree runs on observations its own commands did
            # not cause, only to name a node; whatever it raises then, the divergence stands.
            if not comparer.looking_ahead:
                raise
        finally:
            if runner.groot is not None:
                runner.groot.close()
        divergence = comparer.result()
        report = ReplayReport(str(path), comparer.ticks, divergence is None, divergence,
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
        if not portable:
            report.notes.append("recorded before portable numerics: its perception followed the recorder's CPU "
                                "kernels, so it replays identically only on a CPU and OpenCV build of the "
                                "recorder's kind")
        if not report.identical and context.rounding_edges:
            report.notes.append(f"the odometry of tick(s) {', '.join(map(str, context.rounding_edges[:5]))} lay on a "
                                "rounding edge of its 1/1000 px quantisation, where two library versions can round "
                                "apart: the likely cause if the environments differ")
        if not report.identical:
            recorded = log.metadata().get(ENVIRONMENT_METADATA)
            changed = differences(recorded, numeric_environment()) if recorded else []
            if recorded is None:
                report.notes.append("the log carries no record of its numeric environment (it predates "
                                    f"{ENVIRONMENT_METADATA}), so what differs from this machine is unknown")
            elif changed:
                report.notes.append("the recording's environment differs from this one: " + "; ".join(changed))
        if comparer.unmatched:
            report.notes.append(f"{len(comparer.unmatched)} logged nodes are not in this tree and were not compared")
        if _format_major(log) != int(m.FORMAT_VERSION.split(".")[0]):
            report.notes.append(f"written in {written_by(log)}; this version writes format {m.FORMAT_VERSION}")
        return report
