"""What the mission leaves share: the robots, the vision, the controllers' configuration,
the trajectory flown so far, and what the mission has learned (sightings, events).

The runner builds one `MissionContext` per mission and hands it to every leaf through
py_trees' `setup(context=..., now_ns=...)`. The tick's observation and CoBot status, and
the one command of the tick, go through the blackboard (`BLACKBOARD_KEYS`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from control import ImageFrameController, PaperController, PatternRegistry, SpeedModel, Trajectory, default_patterns, make_controller
from perception import Vision
from robots.interfaces import CoBot, Drone
from robots.profiles import CameraIntrinsics

# The AR.Drone 2.0's bottom camera (ardrone_autonomy's calibration), for contexts built
# without a profile (unit tests); missions pass their profile's camera.
ARDRONE2_CAMERA = CameraIntrinsics(width=640, height=360, fx=700.49, fy=701.65, cx=319.51, cy=218.74,
                                   frame_rate=30.0, exposure_s=0.010)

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
    leg_trajectory: Trajectory = field(default_factory=Trajectory)  # the imagined-target legs only
    sightings: dict[str, Sighting] = field(default_factory=dict)
    centred: dict[str, int] = field(default_factory=dict)    # marker -> mission time centred
    last_seen: dict[str, tuple[float, float]] = field(default_factory=dict)  # marker -> odometry (fwd, left) m
    events: list[MissionEvent] = field(default_factory=list)
    commands_conflicting: int = 0
    camera: CameraIntrinsics = ARDRONE2_CAMERA  # the profile's bottom camera
    # The planned end point (odometry map) of the last imagined flight and when it ended,
    # so a FlyLeg that follows on the next tick continues the polygon from there.
    planned_end: tuple[tuple[float, float], int] | None = None

    def make_controller(self, threshold_px: float | None = None) -> ImageFrameController | PaperController:
        """A fresh controller of this mission's preset, with the profile's focal length
        (and principal point, for the improved one) and optionally its own threshold."""
        overrides: dict = {"focal_px": self.camera.fx}
        if self.controller == "improved":
            # The improved controller centres the point straight below (the principal
            # point); the paper's drone is the image centre (320, 180), as published.
            overrides["centre"] = (self.camera.cx, self.camera.cy)
        if threshold_px is not None:
            overrides["threshold_px"] = threshold_px
        return make_controller(self.controller, **overrides)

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

    def log(self, stamp_ns: int, node: str, text: str, level: str = "info") -> None:
        self.events.append(MissionEvent(stamp_ns, level, node, text))
