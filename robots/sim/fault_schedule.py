"""A simulation's fault schedule: each fault's episodes drawn from its own seeded stream
(robots.sim.faults says what the faults are), their triggers watched as the mission
flies, and what each does to the camera, the commands, the air and the markers tick by
tick."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from robots.sim.faults import KIND_INDEX, NS, Fault, check_markers
from robots.sim.world import World

__all__ = ["Episode", "FaultSchedule", "schedule_for"]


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
                                           spawn_key=tuple(stream.spawn_key) + (KIND_INDEX[fault.name], occurrence))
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
