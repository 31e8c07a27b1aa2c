"""Named, seeded faults for the simulator: what an indoor search drone meets besides the
noise of a nominal flight (issue 8).

A fault is written `NAME[:param=value,param=value]` on the command line (`--fault`,
repeatable) or as an entry of a world file's `faults:` list, e.g.

    gust:speed=0.5,direction_deg=90          a 0.5 m/s gust toward +y, 5 s after take-off
    moved_target:distance=1.0                 the target jumps 1 m, 1 s after first sighting
    occluded_target:after=start,duration=0    the target is covered for the whole mission

| fault | what happens in the simulator |
|---|---|
| frame_drop | bursts of missing video frames (`Observation.frame` is None) |
| frozen_camera | the video repeats one frame, bit for bit, with fresh stamps |
| latency_spike | video and command delays grow; the video stalls, then jumps ahead |
| command_loss | uplink commands are lost; the last one received holds until the firmware's watchdog hovers |
| gust | a strong drift episode (a velocity added to the drone's ground velocity) |
| occluded_target | a marker is covered: not rendered for a while |
| moved_target | a marker is picked up and put down elsewhere after it was first seen |
| cobot_blocked | the CoBot's way is blocked: it stops and reports FAILED |
| battery_drain | navdata's battery falls fast (a sagging cell) down to a floor level, until the drone is charged on the dock |

Every fault starts `at` seconds after a trigger `after`: `start` (mission time 0),
`takeoff` (the drone leaves the deck) or `sighting` (the first delivered frame with the
fault's marker, default `target`, wholly in view: the simulator judges this from its own
ground truth, never from the tree). `duration` 0 means "until the end of the mission".

Determinism: `FaultSchedule.draw` gives every fault its own generator, a child of the
simulation's fault stream keyed by the fault's kind and its occurrence of that kind
(`SeedSequence(entropy, spawn_key=(fault_stream, kind, n))`), so adding a fault, or
listing faults in another order, never shifts the draws of another fault nor of any
noise source. Same seed + same faults = the same bytes.
"""

from __future__ import annotations

import difflib
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robots.schema import ConfigError
from robots.sim.world import World

TRIGGERS = ("start", "takeoff", "sighting")
NS = 1_000_000_000


class FaultError(ConfigError):
    """A fault spec is wrong: unknown fault or parameter, or a bad value; one sentence."""


@dataclass(frozen=True)
class Param:
    """One parameter of a fault kind: its default, unit and allowed values.

    kind: "number" (a float in [lo, hi]), "integer", "word" (one of `choices`, or any
    marker name when `choices` is None). A default of None means "drawn from the fault's
    own random stream" (a direction, say)."""

    name: str
    default: float | int | str | None
    unit: str
    description: str
    kind: str = "number"
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] | None = None

    def expected(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        if self.kind == "word":
            return f"one of {', '.join(self.choices)}" if self.choices else "a marker name"
        noun = "an integer" if self.kind == "integer" else "a number"
        return f"{noun} in [{self.lo:g}, {self.hi:g}]{unit}"

    def convert(self, value: Any, fault: str) -> float | int | str:
        """`value` (text from the command line or a YAML scalar) checked and typed."""
        def bad() -> FaultError:
            return FaultError(f"fault {fault!r}: parameter {self.name!r} expects {self.expected()}, got {value!r}")

        if self.kind == "word":
            if not isinstance(value, str) or not value or (self.choices and value not in self.choices):
                raise bad()
            return value
        if isinstance(value, bool):
            raise bad()
        if isinstance(value, str):
            try:
                number = float(value)
            except ValueError:
                raise bad() from None
        elif isinstance(value, (int, float)):
            number = float(value)
        else:
            raise bad()
        if not math.isfinite(number) or number < self.lo or number > self.hi:
            raise bad()
        if self.kind == "integer":
            if number != int(number):
                raise bad()
            return int(number)
        return number


def _after(default: str) -> Param:
    return Param("after", default, "", "what starts the clock: start, takeoff or sighting (of `marker`)",
                 kind="word", choices=TRIGGERS)


def _at(default: float) -> Param:
    return Param("at", default, "s", "delay after the trigger", lo=0.0, hi=3600.0)


def _duration(default: float, what: str = "how long it lasts; 0 = until the end") -> Param:
    return Param("duration", default, "s", what, lo=0.0, hi=3600.0)


_MARKER = Param("marker", "target", "", "the world marker it concerns (and `after=sighting` watches)", kind="word")
_DIRECTION = Param("direction_deg", None, "deg", "world direction, counter-clockwise from +x (east); "
                   "default: drawn from the fault's stream", lo=-360.0, hi=360.0)


@dataclass(frozen=True)
class FaultKind:
    """A named fault: what it does and its parameters (in the order they are listed)."""

    name: str
    summary: str
    params: tuple[Param, ...]

    def param(self, name: str) -> Param | None:
        return next((p for p in self.params if p.name == name), None)


FAULT_KINDS: dict[str, FaultKind] = {k.name: k for k in (
    FaultKind("frame_drop", "bursts of missing video frames", (
        _after("takeoff"), _at(3.0), _duration(15.0, "window the bursts fall in"),
        Param("bursts", 3, "", "number of bursts in the window", kind="integer", lo=1, hi=1000),
        Param("burst", 0.6, "s", "length of one burst", lo=0.0, hi=60.0))),
    FaultKind("frozen_camera", "the video repeats one frame", (
        _after("sighting"), _at(0.3), _duration(1.5), _MARKER)),
    FaultKind("latency_spike", "video and command delays grow for a while", (
        _after("takeoff"), _at(4.0), _duration(3.0),
        Param("video", 0.4, "s", "extra video delay", lo=0.0, hi=2.0),
        Param("command", 0.3, "s", "extra command delay", lo=0.0, hi=2.0))),
    FaultKind("command_loss", "uplink commands are lost", (
        _after("sighting"), _at(0.5), _duration(2.0),
        Param("rate", 1.0, "", "fraction of the commands lost", lo=0.0, hi=1.0),
        Param("watchdog", 2.0, "s", "the firmware hovers after this long without a command "
                                    "(AR.Drone SDK: 2 s between commands)", lo=0.0, hi=60.0),
        _MARKER)),
    FaultKind("gust", "a strong drift episode", (
        _after("takeoff"), _at(5.0), _duration(3.0),
        Param("speed", 0.4, "m/s", "gust speed added to the ground velocity", lo=0.0, hi=3.0),
        _DIRECTION)),
    FaultKind("occluded_target", "a marker is covered for a while", (
        _after("sighting"), _at(0.5), _duration(5.0), _MARKER)),
    FaultKind("moved_target", "a marker jumps elsewhere after it was first seen", (
        _after("sighting"), _at(1.0),
        Param("distance", 0.8, "m", "how far it is moved", lo=0.0, hi=50.0), _DIRECTION, _MARKER)),
    FaultKind("cobot_blocked", "the CoBot's way is blocked: it stops and reports FAILED", (
        _after("start"), _at(5.0), _duration(0.0))),
    FaultKind("battery_drain", "the battery reading falls fast", (
        _after("takeoff"), _at(5.0),
        Param("rate", 10.0, "%/s", "how fast it falls", lo=0.0, hi=100.0),
        Param("to", 15.0, "%", "where the fast fall stops (the normal drain goes on)", lo=0.0, hi=100.0))),
)}
_KIND_INDEX = {name: i for i, name in enumerate(FAULT_KINDS)}


@dataclass(frozen=True)
class Fault:
    """One requested fault: its kind and every parameter (defaults filled in).

    `given` keeps what the user wrote, so `spec` prints it back the short way."""

    name: str
    params: Mapping[str, float | int | str | None]
    given: tuple[str, ...] = ()

    @property
    def kind(self) -> FaultKind:
        return FAULT_KINDS[self.name]

    def __getitem__(self, key: str) -> Any:
        return self.params[key]

    @property
    def spec(self) -> str:
        """`NAME[:k=v,...]` with the parameters the user gave (parse_fault(spec) == self)."""
        if not self.given:
            return self.name
        return self.name + ":" + ",".join(f"{k}={_text(self.params[k])}" for k in self.given)

    def to_dict(self) -> dict:
        return {"name": self.name, "spec": self.spec, "params": dict(self.params)}


def _text(value: Any) -> str:
    if isinstance(value, float):
        short = f"{value:g}"
        return short if float(short) == value else repr(value)
    return str(value)


def make_fault(name: str, params: Mapping[str, Any] | None = None) -> Fault:
    """A Fault of kind `name` with `params` (typed values or text) checked against it."""
    kind = FAULT_KINDS.get(name)
    if kind is None:
        close = difflib.get_close_matches(name, list(FAULT_KINDS), n=1, cutoff=0.5)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise FaultError(f"unknown fault {name!r}{hint} (faults are: {', '.join(FAULT_KINDS)})")
    values: dict[str, Any] = {p.name: p.default for p in kind.params}
    for key, raw in (params or {}).items():
        spec = kind.param(key)
        if spec is None:
            names = [p.name for p in kind.params]
            close = difflib.get_close_matches(key, names, n=1, cutoff=0.5)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise FaultError(f"fault {name!r}: unknown parameter {key!r}{hint} ({name} takes {', '.join(names)})")
        values[key] = spec.convert(raw, name)
    return Fault(name, values, tuple(params or {}))


def parse_fault(spec: str) -> Fault:
    """`NAME[:k=v,k=v]` -> Fault; FaultError (one sentence) naming what is wrong."""
    text = spec.strip()
    name, sep, rest = text.partition(":")
    name = name.strip()
    if not name:
        raise FaultError(f"expected a fault as NAME[:param=value,...], like gust:speed=0.5, got {spec!r}")
    params: dict[str, str] = {}
    if sep:
        for item in rest.split(","):
            key, eq, value = item.partition("=")
            key, value = key.strip(), value.strip()
            if not eq or not key or not value:
                raise FaultError(f"fault {name!r}: expected param=value pairs separated by commas after "
                                 f"'{name}:', got {item.strip()!r}")
            if key in params:
                raise FaultError(f"fault {name!r}: parameter {key!r} is given twice")
            params[key] = value
    return make_fault(name, params)


def parse_world_faults(items: Sequence[Any], source: str, markers: Iterable[str]) -> tuple[Fault, ...]:
    """A world file's `faults:` list: each entry a spec string (`gust:speed=0.5`) or a
    mapping (`{name: gust, speed: 0.5}`). ConfigError names the file and the entry."""
    known = list(markers)
    faults = []
    for i, item in enumerate(items):
        where = f"{source}: faults[{i}]"
        try:
            if isinstance(item, str):
                fault = parse_fault(item)
            elif isinstance(item, Mapping):
                if not isinstance(item.get("name"), str):
                    raise FaultError(f"expected a 'name' naming the fault (one of {', '.join(FAULT_KINDS)})")
                fault = make_fault(item["name"], {k: v for k, v in item.items() if k != "name"})
            else:
                raise FaultError("expected a fault spec like 'gust:speed=0.5' or a mapping like "
                                 "{name: gust, speed: 0.5}")
            check_markers([fault], known)
        except FaultError as exc:
            raise ConfigError(f"{where}: {exc}") from None
        faults.append(fault)
    return tuple(faults)


def check_markers(faults: Iterable[Fault], markers: Sequence[str], world: str | None = None) -> None:
    """FaultError unless every fault's marker is one of the world's `markers`."""
    for fault in faults:
        marker = fault.params.get("marker")
        uses_marker = marker is not None and (fault.name in ("occluded_target", "moved_target")
                                              or fault["after"] == "sighting")
        if uses_marker and marker not in markers:
            where = f"world {world!r}" if world else "the world"
            raise FaultError(f"fault {fault.name!r}: marker {marker!r} is not in {where} "
                             f"(markers are: {', '.join(markers) or 'none'})")


# The schedule --------------------------------------------------------------------------------

@dataclass
class Episode:
    """One stretch of one fault: `start_s` after its trigger, for `duration_s` (None: to
    the end). `values` holds what was drawn (a direction, burst offsets). `began_ns` is
    the mission time it really started, once the trigger has happened."""

    fault: int                      # index into FaultSchedule.faults
    name: str
    trigger: str                    # "start" | "takeoff" | "sighting:<marker>"
    start_s: float
    duration_s: float | None
    values: dict[str, float] = field(default_factory=dict)
    began_ns: int | None = None

    def to_dict(self) -> dict:
        return {"fault": self.fault, "name": self.name, "trigger": self.trigger, "start_s": self.start_s,
                "duration_s": self.duration_s, "values": dict(self.values),
                "began_s": None if self.began_ns is None else self.began_ns / NS}


class FaultSchedule:
    """The faults of one simulation, drawn once from their own seeded streams, and their
    state as the mission goes (which triggers have happened, which episodes run).

    The simulator's hooks ask it one question each (`dropped`, `gust_velocity`, ...) with
    the current mission time; `note_takeoff` and `note_frame` feed it the triggers."""

    def __init__(self, faults: Sequence[Fault], episodes: list[Episode],
                 generators: dict[int, np.random.Generator]) -> None:
        self.faults = tuple(faults)
        self.episodes = episodes
        self._rngs = generators              # per fault, for draws made during the mission
        self.triggers: dict[str, int] = {"start": 0}
        self.commands_lost = 0
        self.frames_dropped = 0
        self.frames_frozen = 0
        self.frames_stalled = 0
        self._watch = sorted({e.trigger.split(":", 1)[1] for e in episodes if e.trigger.startswith("sighting:")})
        self._by_name: dict[str, list[Episode]] = {}
        for e in episodes:
            self._by_name.setdefault(e.name, []).append(e)
        self._begin("start", 0)

    @classmethod
    def none(cls) -> "FaultSchedule":
        return cls((), [], {})

    @classmethod
    def draw(cls, faults: Sequence[Fault], stream: np.random.SeedSequence) -> "FaultSchedule":
        """Resolve every fault into episodes, each fault from its own child of `stream`."""
        episodes: list[Episode] = []
        rngs: dict[int, np.random.Generator] = {}
        seen: dict[str, int] = {}
        for index, fault in enumerate(faults):
            occurrence = seen.get(fault.name, 0)
            seen[fault.name] = occurrence + 1
            child = np.random.SeedSequence(stream.entropy,
                                           spawn_key=tuple(stream.spawn_key) + (_KIND_INDEX[fault.name], occurrence))
            rng = np.random.default_rng(child)
            rngs[index] = rng
            episodes.extend(_episodes(index, fault, rng))
        return cls(faults, episodes, rngs)

    def __bool__(self) -> bool:
        return bool(self.faults)

    def has(self, name: str) -> bool:
        return name in self._by_name

    # Triggers ------------------------------------------------------------------------------
    @property
    def watched_markers(self) -> list[str]:
        """Markers whose first sighting starts a fault (the drone checks them per frame)."""
        return [m for m in self._watch if f"sighting:{m}" not in self.triggers]

    def note_takeoff(self, now_ns: int) -> None:
        if "takeoff" not in self.triggers:
            self._begin("takeoff", now_ns)

    def note_charge(self, now_ns: int) -> None:
        """The drone is put on the dock's charger: a sagging pack's fast fall (battery_drain)
        ends there, as a charged or swapped pack does not sag on."""
        for e in self._active("battery_drain", now_ns):
            e.duration_s = (now_ns - e.began_ns) / NS

    def note_sighting(self, marker: str, now_ns: int) -> None:
        key = f"sighting:{marker}"
        if key not in self.triggers:
            self._begin(key, now_ns)

    def _begin(self, trigger: str, now_ns: int) -> None:
        self.triggers[trigger] = now_ns
        for e in self.episodes:
            if e.trigger == trigger and e.began_ns is None:
                e.began_ns = now_ns + int(round(e.start_s * NS))

    def _active(self, name: str, now_ns: int) -> list[Episode]:
        out = []
        for e in self._by_name.get(name, ()):
            if e.began_ns is None or now_ns < e.began_ns:
                continue
            if e.duration_s is None or now_ns < e.began_ns + int(round(e.duration_s * NS)):
                out.append(e)
        return out

    def _started(self, name: str, now_ns: int) -> list[Episode]:
        return [e for e in self._by_name.get(name, ()) if e.began_ns is not None and now_ns >= e.began_ns]

    # What the hooks ask --------------------------------------------------------------------
    def dropped(self, now_ns: int) -> bool:
        return bool(self._active("frame_drop", now_ns))

    def frozen(self, now_ns: int) -> bool:
        return bool(self._active("frozen_camera", now_ns))

    def video_delay_ns(self, now_ns: int) -> int:
        return sum(int(e.values["video"] * NS) for e in self._active("latency_spike", now_ns))

    def command_delay_ns(self, now_ns: int) -> int:
        return sum(int(e.values["command"] * NS) for e in self._active("latency_spike", now_ns))

    def max_video_delay_ns(self) -> int:
        """The most extra video delay any moment can have (how much pose history to keep)."""
        return sum(int(e.values["video"] * NS) for e in self._by_name.get("latency_spike", ()))

    def command_lost(self, now_ns: int) -> bool:
        """Is the command sent now lost? One draw from the fault's stream per command sent
        during an episode (none outside), so the link's own jitter stream is untouched."""
        lost = False
        for e in self._active("command_loss", now_ns):
            lost = bool(self._rngs[e.fault].random() < e.values["rate"]) or lost
        if lost:
            self.commands_lost += 1
        return lost

    def watchdog_ns(self) -> int | None:
        """The firmware's no-command watchdog, when a command_loss fault is configured."""
        loss = self._by_name.get("command_loss")
        return int(min(e.values["watchdog"] for e in loss) * NS) if loss else None

    def gust_velocity(self, now_ns: int) -> tuple[float, float]:
        vx = vy = 0.0
        for e in self._active("gust", now_ns):
            vx += e.values["speed"] * math.cos(e.values["direction_rad"])
            vy += e.values["speed"] * math.sin(e.values["direction_rad"])
        return vx, vy

    def drain(self, now_ns: int, dt_s: float, battery_pct: float) -> float:
        """Battery after the fast fall of any running battery_drain episode over dt_s."""
        for e in self._active("battery_drain", now_ns):
            if battery_pct > e.values["to"]:
                battery_pct = max(e.values["to"], battery_pct - e.values["rate"] * dt_s)
        return battery_pct

    def cobot_blocked(self, now_ns: int) -> bool:
        return bool(self._active("cobot_blocked", now_ns))

    def markers_changed(self, now_ns: int) -> tuple[frozenset[str], tuple[tuple[str, float, float], ...]]:
        """(hidden markers, moved markers as (name, dx, dy) in m) at `now_ns`: the key of
        the floor the camera should see. A move is permanent; a cover lasts its duration."""
        hidden = frozenset(self.faults[e.fault]["marker"] for e in self._active("occluded_target", now_ns))
        offsets: dict[str, tuple[float, float]] = {}
        for e in self._started("moved_target", now_ns):
            marker = self.faults[e.fault]["marker"]
            dx, dy = offsets.get(marker, (0.0, 0.0))
            offsets[marker] = (dx + e.values["dx"], dy + e.values["dy"])
        return hidden, tuple(sorted((m, dx, dy) for m, (dx, dy) in offsets.items()))

    # Reporting -----------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """The schedule as drawn and as it happened (JSON-ready): MCAP metadata, result.json."""
        return {"faults": [f.to_dict() for f in self.faults],
                "episodes": [e.to_dict() for e in self.episodes],
                "triggers_s": {k: v / NS for k, v in self.triggers.items()},
                "counts": {"frames_dropped": self.frames_dropped, "frames_frozen": self.frames_frozen,
                           "frames_stalled": self.frames_stalled, "commands_lost": self.commands_lost}}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    def specs(self) -> list[str]:
        return [f.spec for f in self.faults]

    def describe(self) -> str:
        """One line for people: each fault and when it began (or that it never did)."""
        parts = []
        for i, fault in enumerate(self.faults):
            began = sorted(e.began_ns for e in self.episodes if e.fault == i and e.began_ns is not None)
            when = (f"from {began[0] / NS:.1f} s" if began else
                    f"never began (no {next(e.trigger for e in self.episodes if e.fault == i)})")
            parts.append(f"{fault.spec} {when}")
        return "; ".join(parts)


def _episodes(index: int, fault: Fault, rng: np.random.Generator) -> list[Episode]:
    """One fault's episodes. A direction is drawn even when it is given, so the draws
    of a fault depend only on its kind and burst count, never on its other values."""
    p = fault.params
    trigger = f"sighting:{p.get('marker', 'target')}" if p["after"] == "sighting" else p["after"]
    duration = p.get("duration")
    until = None if duration is None or duration == 0 else float(duration)
    name = fault.name

    def one(**values: float) -> list[Episode]:
        return [Episode(index, name, trigger, float(p["at"]), until, dict(values))]

    if name == "frame_drop":
        window = float(p["duration"])
        offsets = sorted(float(u) * window for u in rng.random(int(p["bursts"])))
        return [Episode(index, name, trigger, float(p["at"]) + off, float(p["burst"]), {"offset_s": off})
                for off in offsets]
    if name == "latency_spike":
        return one(video=float(p["video"]), command=float(p["command"]))
    if name == "command_loss":
        return one(rate=float(p["rate"]), watchdog=float(p["watchdog"]))
    if name in ("gust", "moved_target"):
        u = float(rng.random())
        direction = math.radians(p["direction_deg"]) if p["direction_deg"] is not None else u * math.tau
        if name == "gust":
            return one(speed=float(p["speed"]), direction_rad=direction)
        d = float(p["distance"])
        return [Episode(index, name, trigger, float(p["at"]), None,
                        {"direction_rad": direction, "dx": d * math.cos(direction), "dy": d * math.sin(direction)})]
    if name == "battery_drain":
        return [Episode(index, name, trigger, float(p["at"]), None, {"rate": float(p["rate"]), "to": float(p["to"])})]
    return one()     # frozen_camera, occluded_target, cobot_blocked


def schedule_for(world: World, faults: Sequence[Fault], stream: np.random.SeedSequence) -> FaultSchedule:
    """The world's own faults followed by `faults`, checked against its markers and drawn."""
    every = tuple(getattr(world, "faults", ())) + tuple(faults)
    check_markers(every, [m.name for m in world.markers], world.name)
    return FaultSchedule.draw(every, stream)


__all__ = ["FAULT_KINDS", "TRIGGERS", "Episode", "Fault", "FaultError", "FaultKind", "FaultSchedule", "Param",
           "check_markers", "make_fault", "parse_fault", "parse_world_faults", "schedule_for"]
