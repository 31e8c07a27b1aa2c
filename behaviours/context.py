"""What the mission leaves share: the robots, the vision, the controllers' configuration,
the trajectory flown so far, and what the mission has learned (sightings, events).

The runner builds one `MissionContext` per mission and hands it to every leaf through
py_trees' `setup(context=..., now_ns=...)`. The tick's observation and CoBot status, and
the one command of the tick, go through the blackboard (`BLACKBOARD_KEYS`)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from control import ImageFrameController, PatternRegistry, SpeedModel, Trajectory, default_patterns, make_controller
from perception import Vision
from robots.interfaces import CoBot, Drone

# Root-scope keys the runner writes every tick and the leaves read ("@" = root scope).
OBSERVATION_KEY = "@observation"
COBOT_STATUS_KEY = "@cobot_status"
COMMAND_KEY = "@cmd_vel"          # (VelocityCommand, issuing node name), at most one per tick
BATTERY_LOW_KEY = "@battery_low"  # bool, raised by the safety supervisor; trees may act on it
BLACKBOARD_KEYS = (OBSERVATION_KEY, COBOT_STATUS_KEY, COMMAND_KEY, BATTERY_LOW_KEY)


@dataclass(frozen=True)
class Sighting:
    """Where a marker was first seen: mission time and pixel centre."""

    marker: str
    stamp_ns: int
    u: float
    v: float


@dataclass(frozen=True)
class MissionEvent:
    """A line for the mission's own log (/log)."""

    stamp_ns: int
    level: str          # info | warning | error
    node: str
    text: str


@dataclass(frozen=True)
class MapAnchor:
    """Where the drone's visual odometry sits on the building map for this flight: the
    odometry reading `odometry` (forward, left) was taken with the drone at map (x, y),
    its forward axis at `theta` (rad, counter-clockwise from east)."""

    x: float
    y: float
    theta: float
    odometry: tuple[float, float]

    def to_map(self, odometry: tuple[float, float]) -> tuple[float, float]:
        """The map position of an odometry (forward, left) reading of this flight."""
        fwd, left = odometry[0] - self.odometry[0], odometry[1] - self.odometry[1]
        c, s = math.cos(self.theta), math.sin(self.theta)
        return (self.x + c * fwd - s * left, self.y + s * fwd + c * left)


@dataclass(frozen=True)
class Location:
    """A marker placed on the building map: the area it was found in and where."""

    marker: str
    area: str | None
    x: float
    y: float
    stamp_ns: int


@dataclass
class AreaVisit:
    """One visit of a search area: seconds spent driving (including to the dock and back),
    charging, flying and searching (take-off to the end of the search), the outcome
    (found | not_found | interrupted, or running) and the battery at start and end."""

    area: str
    start_ns: int
    battery_start_pct: float
    drive_s: float = 0.0
    charge_s: float = 0.0
    flight_s: float = 0.0
    search_s: float | None = None
    outcome: str = "running"
    battery_end_pct: float | None = None
    end_ns: int | None = None
    took_off_ns: int | None = None


@dataclass
class MissionContext:
    drone: Drone
    cobot: CoBot
    vision: Vision
    controller: str = "paper"                 # preset for every leaf's ImageFrameController
    speed: SpeedModel = field(default_factory=SpeedModel)
    patterns: PatternRegistry = field(default_factory=default_patterns)
    frame_period_s: float = 1 / 30
    close_legs_on: str = "time"               # "time" (the paper) | "odometry"
    odometry_position: tuple[float, float] | None = None   # integrated VO (forward, left), m
    trajectory: Trajectory = field(default_factory=Trajectory)
    sightings: dict[str, Sighting] = field(default_factory=dict)
    centred: dict[str, int] = field(default_factory=dict)    # marker -> mission time centred
    last_seen: dict[str, tuple[float, float]] = field(default_factory=dict)  # marker -> odometry (fwd, left) m
    events: list[MissionEvent] = field(default_factory=list)
    commands_conflicting: int = 0
    battery_flight_time_s: float | None = None  # the profile's full-battery flight time
    battery_reserve_pct: float = 20.0           # what must be left on landing (the supervisor's low level)
    map_anchor: MapAnchor | None = None         # this flight's odometry on the building map
    located: dict[str, Location] = field(default_factory=dict)
    area_visits: list[AreaVisit] = field(default_factory=list)

    @property
    def visit(self) -> AreaVisit | None:
        """The area visit in progress, if any."""
        if self.area_visits and self.area_visits[-1].outcome == "running":
            return self.area_visits[-1]
        return None

    def end_search(self, stamp_ns: int) -> None:
        """The search of the current area ended (found, or the way home began)."""
        visit = self.visit
        if visit is not None and visit.search_s is None and visit.took_off_ns is not None:
            visit.search_s = (stamp_ns - visit.took_off_ns) * 1e-9

    def account(self, period_s: float, driving: bool, airborne: bool) -> None:
        """Add one tick to the current visit's drive and flight times (the runner calls
        this every tick)."""
        visit = self.visit
        if visit is None:
            return
        if driving:
            visit.drive_s += period_s
        if airborne:
            visit.flight_s += period_s

    def make_controller(self, threshold_px: float | None = None) -> ImageFrameController:
        """A fresh controller of this mission's preset (optionally with its own threshold)."""
        controller = make_controller(self.controller)
        if threshold_px is None:
            return controller
        return ImageFrameController(dataclasses.replace(controller.gains, threshold_px=threshold_px))

    def log(self, stamp_ns: int, node: str, text: str, level: str = "info") -> None:
        self.events.append(MissionEvent(stamp_ns, level, node, text))
