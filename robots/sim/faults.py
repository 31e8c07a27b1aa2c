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
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from control.values import ValueProblem, number, one_of, shown, whole
from robots.schema import ConfigError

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

        try:
            if self.kind == "word":
                if self.choices:
                    return one_of(value, self.choices)
                if isinstance(value, str) and value:
                    return value
                raise bad()
            if self.kind == "integer":
                return whole(value, lo=int(self.lo), hi=int(self.hi), text=True, fractionless=True)
            return number(value, lo=self.lo, hi=self.hi, text=True)
        except ValueProblem:
            raise bad() from None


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
KIND_INDEX = {name: i for i, name in enumerate(FAULT_KINDS)}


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
        return self.name + ":" + ",".join(f"{k}={shown(v) if isinstance(v := self.params[k], float) else v}" for k in self.given)

    def to_dict(self) -> dict:
        return {"name": self.name, "spec": self.spec, "params": dict(self.params)}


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


__all__ = ["FAULT_KINDS", "TRIGGERS", "Fault", "FaultError", "FaultKind", "Param",
           "check_markers", "make_fault", "parse_fault", "parse_world_faults"]
