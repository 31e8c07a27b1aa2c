"""What the mission leaves share: the robots, the vision, the controllers' configuration,
the trajectory flown so far, and what the mission has learned (sightings, events).

The runner builds one `MissionContext` per mission and hands it to every leaf through
py_trees' `setup(context=..., now_ns=...)`. The tick's observation and CoBot status, and
the one command of the tick, go through the blackboard (`BLACKBOARD_KEYS`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from control import (AttitudeHistory, PidController, PaperController, PatternRegistry, SpeedModel, Trajectory, default_patterns,
                     make_controller, rotate)
from control.coverage import Footprint, rectangle
from perception import Vision
from perception.coverage import SeenGrid, footprint_on_map
from robots.interfaces import CoBot, Drone
from robots.profiles import CameraIntrinsics

# Root-scope keys the runner writes every tick and the leaves read ("@" = root scope).
OBSERVATION_KEY = "@observation"
COBOT_STATUS_KEY = "@cobot_status"
COMMAND_KEY = "@cmd_vel"          # (VelocityCommand, issuing node name), at most one per tick
BATTERY_LOW_KEY = "@battery_low"  # bool, raised by the safety supervisor; trees may act on it
TIME_LOW_KEY = "@time_low"        # bool, raised by the runner when the mission time limit is near
# The runner's own entries: written each tick by the runner (and the command by the leaves'
# own API), read-only to scripts.
RUNNER_KEYS = frozenset({OBSERVATION_KEY, COBOT_STATUS_KEY, COMMAND_KEY, BATTERY_LOW_KEY, TIME_LOW_KEY})
BLACKBOARD_KEYS = (OBSERVATION_KEY, COBOT_STATUS_KEY, COMMAND_KEY, BATTERY_LOW_KEY, TIME_LOW_KEY)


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
    path_m: float = 0.0          # odometry path flown since the flight's anchor when it was placed
    corrected_m: float = 0.0     # how far closing the loop on the pad moved it (CloseLoopOnPad)


@dataclass(frozen=True)
class MapStop:
    """A place the CoBot stops at to serve an area: its name, map position and heading."""

    place: str
    xy: tuple[float, float]
    heading: float | None           # rad, counter-clockwise from east


@dataclass(frozen=True)
class MapArea:
    """A search area of the CoBot's building map: the room's bounding box and outline (map
    metres), its keep-out parts, and the pose the CoBot stops at to search it (its first
    place; heading None when the map gives none) with every other stop it may use."""

    name: str
    stop_xy: tuple[float, float]
    stop_heading: float | None      # rad, counter-clockwise from east
    min_xy: tuple[float, float]
    max_xy: tuple[float, float]
    outline: tuple[tuple[float, float], ...] = ()
    keep_outs: tuple[tuple[tuple[float, float], ...], ...] = ()
    stops: tuple[MapStop, ...] = ()

    @property
    def polygon(self) -> tuple[tuple[float, float], ...]:
        """The outline (the bounding box's corners when the map drew none)."""
        return self.outline or rectangle(self.min_xy, self.max_xy)

    @property
    def all_stops(self) -> tuple[MapStop, ...]:
        """Every stop, the first one first (the area's own place when the map lists none)."""
        return self.stops or (MapStop(self.name, self.stop_xy, self.stop_heading),)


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
    coverage_pct: float | None = None      # the area's floor seen when the visit ended (drone's estimate)
    cut_short_by: str | None = None        # battery | time limit, when the search was halted


@dataclass
class Milestones:
    """When the mission passed the points a clock starts or stops at (mission ns), kept by
    the leaves that pass them (the paper's clocks, result.json's centring times)."""

    took_off_ns: int | None = None             # the first TakeOff succeeded
    land_commanded_ns: int | None = None       # the first Land sent its land command
    # marker -> (started, centred) of each CentreOnMarker that centred on it, in order
    centrings: dict[str, list[tuple[int, int]]] = field(default_factory=dict)


@dataclass
class MissionContext:
    drone: Drone
    cobot: CoBot
    vision: Vision
    controller: str = "paper"                 # the preset of every leaf's controller (control.presets)
    # The platform's (its profile's speed model and bottom camera): a context has no default.
    speed: SpeedModel = field(kw_only=True)
    camera: CameraIntrinsics = field(kw_only=True)
    patterns: PatternRegistry = field(default_factory=default_patterns)
    frame_period_s: float = 1 / 30
    close_legs_on: str = "time"               # "time" (the paper) | "odometry"
    # The pixel every controller centres markers on: "principal_point" (the profile's cx,
    # cy: the point straight below the camera) or "image_centre" (the frame's centre, 320,
    # 180 on the AR.Drone: what the paper did, configs/paper.yaml).
    centre: str = "principal_point"
    odometry_position: tuple[float, float] | None = None   # integrated VO (forward, left), m
    odometry_path_m: float = 0.0    # the odometry's path length this flight (the runner adds each step)
    # Ticks whose odometry step lay on a rounding edge of its quantisation (perception.portable):
    # where a replay under another library version could round apart.
    rounding_edges: list[int] = field(default_factory=list)
    trajectory: Trajectory = field(default_factory=Trajectory)
    leg_trajectory: Trajectory = field(default_factory=Trajectory)  # the imagined-target legs only
    sightings: dict[str, Sighting] = field(default_factory=dict)
    milestones: Milestones = field(default_factory=Milestones)
    last_seen: dict[str, tuple[float, float]] = field(default_factory=dict)  # marker -> odometry (fwd, left) m
    events: list[MissionEvent] = field(default_factory=list)
    commands_conflicting: int = 0
    # The planned end point (odometry map) of the last imagined flight and when it ended,
    # so a FlyLeg that follows on the next tick continues the polygon from there.
    planned_end: tuple[tuple[float, float], int] | None = None
    # The frame legs, the odometry map and the trajectory are in: the IMU yaw when TakeOff
    # started (None before, or without attitude), and how far the drone has yawed since
    # (counter-clockwise, rad; the runner updates it every tick).
    takeoff_yaw_rad: float | None = None
    heading_rad: float = 0.0
    attitudes: AttitudeHistory = field(default_factory=AttitudeHistory)  # navdata (roll, pitch) by stamp; the runner records it
    battery_flight_time_s: float | None = None  # the profile's full-battery flight time
    battery_reserve_pct: float = 20.0           # what must be left on landing (the supervisor's low level)
    map_anchor: MapAnchor | None = None         # this flight's odometry on the building map
    # The map heading minus the navdata yaw, paired at the mission's first anchor (AnchorOnPad):
    # later flights' headings come from the drone's yaw, not from how it is assumed to sit.
    yaw_to_map_rad: float | None = None
    located: dict[str, Location] = field(default_factory=dict)
    area_visits: list[AreaVisit] = field(default_factory=list)
    map_areas: dict[str, MapArea] = field(default_factory=dict)   # the building map's search areas
    # The floor seen, per area, on the drone's own pose estimate (map anchor + odometry):
    # what a search may call covered. Built from map_areas by start_coverage().
    coverage: dict[str, SeenGrid] = field(default_factory=dict)
    # Each StateChart node's configuration, transitions and activities this tick (/chart/status).
    charts: dict[str, dict] = field(default_factory=dict)
    coverage_target_pct: float = 98.0           # an area is searched once this share of its floor is seen
    object_size_m: float = 0.2                  # the searched object's size: seen means seen whole
    search_altitude_m: float = 1.0              # the altitude coverage is planned for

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

    def start_coverage(self) -> None:
        """One empty seen-grid per map area (the runner calls this before the first tick)."""
        self.coverage = {name: SeenGrid.over(a.polygon, a.keep_outs) for name, a in self.map_areas.items()}

    def footprint(self, altitude_m: float) -> Footprint:
        """Where on the floor, around the drone, the searched object is seen whole at this
        altitude (the profile's intrinsics)."""
        cam = self.camera
        return Footprint.of_camera(cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy, altitude_m,
                                   self.object_size_m)

    def mark_seen(self, altitude_m: float) -> None:
        """Add this frame's footprint, placed by the map anchor and the odometry, to every
        area it falls on (level flight only: the runner decides when)."""
        anchor, odometry = self.map_anchor, self.odometry_position
        if anchor is None or odometry is None or not self.coverage:
            return
        footprint = self.footprint(altitude_m)
        if footprint.width_m <= 0 or footprint.length_m <= 0:
            return
        x, y = anchor.to_map(odometry)
        quad = footprint_on_map(footprint.corners(), x, y, anchor.theta + self.heading_rad)
        for grid in self.coverage.values():
            grid.mark(quad)

    def coverage_pct(self, area: str) -> float | None:
        """Per cent of an area's free floor seen so far (None for an unknown area)."""
        grid = self.coverage.get(area)
        return None if grid is None else 100.0 * grid.fraction()

    def centred_on(self, marker: str) -> bool:
        """Whether a CentreOnMarker has centred on `marker` in this mission."""
        return marker in self.milestones.centrings

    def make_controller(self, threshold_px: float | None = None) -> PidController | PaperController:
        """A fresh controller of this mission's preset, with the profile's focal length,
        the centre this mission centres on, and optionally its own threshold."""
        centre = self.camera.principal_point if self.centre == "principal_point" else self.camera.image_centre
        overrides = {} if threshold_px is None else {"threshold_px": threshold_px}
        return make_controller(self.controller, focal_px=self.camera.fx, centre=centre, **overrides)

    def metres_from_pixel(self, u: float, v: float, altitude_m: float) -> tuple[float, float]:
        """Where the floor point seen at pixel (u, v) is relative to the drone, (forward,
        left) metres, from the profile's intrinsics (image up = forward, left = left)."""
        cam = self.camera
        alt = max(altitude_m, 0.2)
        return (cam.cy - v) * alt / cam.fy, (cam.cx - u) * alt / cam.fx

    def pixel_from_metres(self, forward_m: float, left_m: float, altitude_m: float) -> tuple[float, float]:
        """The pixel at which a floor point (forward, left) metres from the drone appears."""
        cam = self.camera
        alt = max(altitude_m, 0.2)
        return cam.cx - left_m * cam.fx / alt, cam.cy - forward_m * cam.fy / alt

    def body_to_map(self, forward: float, left: float) -> tuple[float, float]:
        """A body-frame (forward, left) vector in the take-off frame (odometry map)."""
        return rotate(forward, left, self.heading_rad)

    def map_to_body(self, forward: float, left: float) -> tuple[float, float]:
        """A take-off-frame (odometry map) vector in the drone's body frame now."""
        return rotate(forward, left, -self.heading_rad)

    def log(self, stamp_ns: int, node: str, text: str, level: str = "info") -> None:
        self.events.append(MissionEvent(stamp_ns, level, node, text))
