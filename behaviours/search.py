"""Moving-target flight (paper section 4): one leg toward an imagined marker, a whole
registered search pattern, and the reversed trajectory home."""

from __future__ import annotations

from typing import Any

from py_trees.common import Status

from behaviours.base import Port, PortError, is_reference
from behaviours.mission_leaf import MissionLeaf
from control import (Direction, Leg, PatternExecutor, SegmentPlayer, Trajectory, VelocityCommand, default_patterns, rotate,
                     rotate_command)


FRAMES = ("takeoff", "heading")
FRAME_PORT = Port("frame", str, "takeoff", "the legs' frame: takeoff (the take-off heading, whatever a leaf did "
                  "to the yaw since) or heading (the heading when this flight starts)")


class _ImaginedFlight(MissionLeaf):
    """Flies a PatternExecutor's imagined targets with this mission's controller preset.

    The legs are laid out in the frame the `frame` port names and flown in it whatever the
    drone's heading: the imagined marker is placed where the leg's direction appears in
    today's camera image (MissionContext.heading_rad), so a yawed drone still flies the
    leg's direction over the floor."""

    FLIGHT_NEEDED = "flying"
    FLIGHT_AFTER = "unchanged"

    def _check_frame(self, ports: dict[str, Any]) -> None:
        if not is_reference(ports.get("frame", "")) and self.port("frame") not in FRAMES:
            raise PortError(f"{self._label()}: port 'frame' expects takeoff or heading, got {self.port('frame')!r}")

    def _start(self, legs: list[Leg]) -> None:
        self._controller = self.context.make_controller()
        # Imagined targets sit around the controller's centre, so a 100 px offset is 100 px of error.
        self._executor = PatternExecutor(legs, self.context.speed, close_on=self.context.close_legs_on,
                                         centre=self._controller.gains.centre)
        self._origin = self._chained_origin()
        self._frame_rad = self.context.heading_rad if self._leg_frame() == "heading" else 0.0

    def _leg_frame(self) -> str:
        return self.port("frame")

    def _in_leg_frame(self, forward: float, left: float) -> tuple[float, float]:
        """A take-off-frame (odometry map) vector in this flight's leg frame."""
        return rotate(forward, left, -self._frame_rad)

    def _to_camera(self, target: tuple[float, float]) -> tuple[float, float]:
        """An imagined marker laid out in the leg frame, where it appears in today's image."""
        turned = self.context.heading_rad - self._frame_rad
        if turned == 0.0:
            return target
        # About the controller's centre, where an imagined marker means "no motion".
        cu, cv = self._controller.gains.centre
        cam = self.context.camera
        forward, left = rotate((cv - target[1]) / cam.fy, (cu - target[0]) / cam.fx, -turned)
        return cu - left * cam.fx, cv - forward * cam.fy

    def _chained_origin(self) -> tuple[float, float] | None:
        """Where this flight's geometry starts on the odometry map: the planned end of the
        imagined flight that finished on the previous tick (so hand-written FlyLeg
        sequences fly the polygon they spell, not one that restarts wherever each leg
        closed), else here."""
        here = self.context.odometry_position
        previous = self.context.planned_end
        if here is None or previous is None:
            return here
        point, stamp_ns = previous
        if self.now() - stamp_ns <= 1.5 * self.context.frame_period_s * 1e9:
            return point
        return here

    def _fly(self) -> Status:
        if self.grounded():
            return Status.FAILURE
        dt = self.context.frame_period_s
        nav = self.observation.navdata
        target = self._executor.step(dt, self._measured())
        if target is None:
            self.feedback_message = f"{self._executor.state.leg_count} leg(s) flown"
            if self._origin is not None and self._executor.legs:
                end = rotate(*self._executor.planned_end, self._frame_rad)
                self.context.planned_end = ((self._origin[0] + end[0], self._origin[1] + end[1]), self.now())
            return Status.SUCCESS
        target = self._to_camera(self._hold_track(target, nav.altitude_m))
        command = self._controller.command(target, dt, nav.altitude_m, imagined=True)
        self.command(command)
        self.context.leg_trajectory.record(rotate_command(command, self.context.heading_rad), dt)
        st = self._executor.state
        self.feedback_message = (f"leg {st.leg_index + 1}/{st.leg_count} {st.phase} "
                                 f"{st.elapsed_s:.1f}/{st.leg_duration_s:.1f} s")
        return Status.RUNNING

    def _hold_track(self, target: tuple[float, float], altitude_m: float) -> tuple[float, float]:
        """With visual odometry, shift the imagined marker sideways by the cross-track
        error from the leg's planned line (through its planned start point, in pixels at
        this altitude), so the P law steers back onto the line the pattern names."""
        position = self.context.odometry_position
        leg = self._executor.current_leg
        if (self.context.close_legs_on != "odometry" or position is None or leg is None or self._origin is None
                or self._executor.state.phase != "flying"):
            return target
        start = self._executor.leg_start
        ux, uy = leg.unit
        dx, dy = self._in_leg_frame(position[0] - self._origin[0], position[1] - self._origin[1])
        dx, dy = dx - start[0], dy - start[1]
        cross = -uy * dx + ux * dy              # metres to the left of the leg's line
        shift = cross * self.context.camera.fx / max(altitude_m, 0.2)
        # Steer right of here by `cross`: body (uy, -ux) * cross, i.e. image (+ux, -uy) * shift
        # (image u = -body left, v = -body forward).
        return (target[0] + shift * ux, target[1] - shift * uy)

    def _measured(self) -> tuple[float, float] | None:
        """Visual-odometry displacement since this flight started, when legs close on it."""
        now = self.context.odometry_position
        if self.context.close_legs_on != "odometry" or now is None or self._origin is None:
            return None
        return self._in_leg_frame(now[0] - self._origin[0], now[1] - self._origin[1])


# Scripting enums for leg headings, in FlyLeg's degrees counter-clockwise from forward, so
# a script can write `heading := LEFT` and a Switch can take case_1="LEFT".
LEG_DIRECTIONS = {"FORWARD": 0, "LEFT": 90, "BACK": 180, "RIGHT": 270}


class FlyLeg(_ImaginedFlight):
    """Fly one leg toward an imagined marker `offset_px` from the image centre.

    Ports: direction (forward | back | left | right | an angle such as 45deg, counter-
    clockwise from forward), distance (m) or duration (s), exactly one of them; offset_px
    (default 100, the paper's (320, 80) for forward); frame (takeoff, the default: the
    direction is taken from the take-off heading, whatever a leaf did to the yaw since;
    heading: from the heading when the leg starts). The leg's duration for a distance is
    distance / steady-state speed at the commanded value (control.SpeedModel). Records the
    commands in the mission trajectory. RUNNING while flying, SUCCESS when the leg is done, FAILURE when the
    drone is on the ground (no TakeOff before it)."""

    PORTS = (
        Port("direction", str, "forward", "forward, back, left, right or an angle like 45deg"),
        Port("distance", float, 0.0, "metres along the leg (or set duration)", minimum=0.0, maximum=1000.0),
        Port("duration", float, 0.0, "seconds along the leg (or set distance)", minimum=0.0, maximum=3600.0),
        Port("offset_px", float, 100.0, "imagined marker's distance from the image centre", minimum=0.0,
             maximum=1000.0),
        FRAME_PORT,
    )

    def __init__(self, name: str | None = None, **ports: Any) -> None:
        super().__init__(name, **ports)
        self._check_frame(ports)
        literal = [ports.get(k) for k in ("distance", "duration") if not is_reference(ports.get(k, ""))]
        if len(literal) == 2 and (self.port("distance") > 0) == (self.port("duration") > 0):
            raise PortError(f"{self._label()}: set exactly one of 'distance' or 'duration' (> 0)")
        if not is_reference(ports.get("direction", "")):
            try:
                Direction.parse(self.port("direction"))
            except ValueError as exc:
                raise PortError(f"{self._label()}: port 'direction' {exc}") from None

    def initialise(self) -> None:
        distance, duration = self.port("distance"), self.port("duration")
        leg = Leg(Direction.parse(self.port("direction")).angle_rad,
                  distance_m=distance if distance > 0 else None,
                  duration_s=duration if duration > 0 else None,
                  offset_px=self.port("offset_px"))
        self._start([leg])

    def update(self) -> Status:
        return self._fly()


PATTERN_PARAMS = (
    Port("distance", float, 0.0, "forward: metres ahead", minimum=0.0, maximum=1000.0),
    Port("side", float, 0.0, "square: side in metres", minimum=0.0, maximum=1000.0),
    Port("width", float, 0.0, "lawnmower: width across the rows (m)", minimum=0.0, maximum=1000.0),
    Port("length", float, 0.0, "lawnmower: row length (m)", minimum=0.0, maximum=1000.0),
    Port("spacing", float, 0.0, "lawnmower: distance between rows (m)", minimum=0.0, maximum=1000.0),
    Port("step", float, 0.0, "expanding_square: first leg length (m)", minimum=0.0, maximum=1000.0),
    Port("legs", int, 0, "expanding_square: number of legs", minimum=0, maximum=1000),
    Port("turn", str, "left", "left (counter-clockwise) or right"),
    Port("points", str, "", "waypoints: 'x,y; x,y' body-frame metres from the start"),
    Port("offset_px", float, 100.0, "imagined marker's distance from the image centre", minimum=0.0,
             maximum=1000.0),
)


def check_pattern_ports(label: str, ports: dict[str, Any]) -> None:
    """Check a built-in pattern's literal parameters when the node is made, so a wrong
    tree fails when it is loaded (PortError); references are checked when they are read."""
    params = {k: v for k, v in ports.items() if k not in ("pattern", "frame")}
    pattern = ports.get("pattern")
    builtin = default_patterns()
    if not is_reference(pattern) and pattern in builtin and not any(is_reference(v) for v in params.values()):
        try:
            builtin.legs(pattern, **params)
        except ValueError as exc:
            raise PortError(f"{label}: {exc}") from None


class FollowPattern(_ImaginedFlight):
    """Fly a registered search pattern's legs one after another.

    Ports: pattern (forward | square | lawnmower | expanding_square | waypoints, or one the
    mission registered) and that pattern's parameters, e.g. pattern="expanding_square"
    step="0.5" legs="8"; only the parameters set are passed to the generator; frame as for
    FlyLeg (default takeoff). The pattern
    in flight is a small state machine (leg index, phase) shown as this node's feedback.
    RUNNING while flying, SUCCESS when the last leg ends, FAILURE for bad parameters or
    when the drone is on the ground."""

    PORTS = (Port("pattern", str, description="registered pattern name"),) + PATTERN_PARAMS + (FRAME_PORT,)

    def __init__(self, name: str | None = None, **ports: Any) -> None:
        super().__init__(name, **ports)
        self._check_frame(ports)
        check_pattern_ports(self._label(), ports)

    def initialise(self) -> None:
        params = {k: self.port(k) for k in self.port_values() if k not in ("pattern", "frame")}
        try:
            legs = self.context.patterns.legs(self.port("pattern"), **params)
        except ValueError as exc:
            self._error = str(exc)
            self.log(self._error, "error")
            return
        self._error = None
        self._start(legs)

    def update(self) -> Status:
        if self._error is not None:
            self.feedback_message = self._error
            return Status.FAILURE
        return self._fly()


class ReverseTrajectory(MissionLeaf):
    """Fly back to where the trajectory started: the paper's way home (section 4.3).

    Ports: include (all | legs, default all): the record to reverse, everything FlyLeg,
    FollowPattern and CentreOnMarker flew, or only the imagined-target legs (the paper's
    "reversing the trajectory of imagined target points"); offset_px (default 100, the
    paper's speed): how far out the imagined marker toward the start may sit when flying
    home on odometry. With the paper's open-loop legs (config close_legs_on: time) it plays
    the record (hovers left out) in reverse order with every command negated, corrected
    for the firmware's hover braking (Trajectory.reversed_braking). With close_legs_on:
    odometry it flies toward an imagined marker placed where visual odometry says the
    start is, so drift is corrected on the way. RUNNING while flying back, SUCCESS at the
    start, FAILURE on the ground. When halted (the home marker came into view) the record
    keeps only the part not yet flown back, so it still describes the way from home to
    here."""

    FLIGHT_NEEDED = "flying"
    FLIGHT_AFTER = "unchanged"

    HOME_FRAMES = 5   # frames within the controller's threshold of the estimated start
    INCLUDE = ("all", "legs")
    PORTS = (
        Port("include", str, "all", "all (legs and centring) or legs (imagined-target legs only, the paper's)"),
        Port("offset_px", float, 100.0, "odometry: the imagined marker toward the start at most this far out",
             minimum=1.0, maximum=1000.0),
    )

    def __init__(self, name: str | None = None, **ports: Any) -> None:
        super().__init__(name, **ports)
        if not is_reference(ports.get("include", "")) and self.port("include") not in self.INCLUDE:
            raise PortError(f"{self._label()}: port 'include' expects all or legs, got {self.port('include')!r}")

    def initialise(self) -> None:
        self._legs_only = self.port("include") == "legs"
        source = self.context.leg_trajectory if self._legs_only else self.context.trajectory
        self._record = source.without_hover()
        self._player = SegmentPlayer(self._record.reversed_braking(self.context.speed))
        self._controller = self.context.make_controller()
        self._near = 0
        self._use_odometry = (self.context.close_legs_on == "odometry"
                              and self.context.odometry_position is not None)
        self.context.end_search(self.now())       # the way home begins
        self.log(f"reversing {self._record.duration_s:.1f} s of trajectory"
                 + (" (legs only)" if self._legs_only else "")
                 + (" on visual odometry" if self._use_odometry else ""))

    def update(self) -> Status:
        if self.grounded():
            return Status.FAILURE
        if self._use_odometry:
            return self._home_on_odometry()
        return self._replay()

    def _home_on_odometry(self) -> Status:
        fwd, left = self.context.odometry_position
        if self.fly_toward((0.0, 0.0), self._controller, limit_px=self.port("offset_px")):
            self._near += 1
        else:
            self._near = 0
        if self._near >= self.HOME_FRAMES:
            self._set_record(Trajectory())
            self.feedback_message = "over the start (visual odometry)"
            return Status.SUCCESS
        if self._near:
            self.command(VelocityCommand.hover(), record=False)
        self.feedback_message = f"start is {-fwd:+.2f} m forward, {-left:+.2f} m left (odometry)"
        return Status.RUNNING

    def _replay(self) -> Status:
        command = self._player.step(self.context.frame_period_s)
        if command is None:
            self._set_record(Trajectory())
            self.feedback_message = "back at the start of the trajectory"
            return Status.SUCCESS
        # The record is in the take-off frame: fly it in today's heading (the path, not the commands).
        self.command(rotate_command(command, -self.context.heading_rad), record=False)
        self.feedback_message = (f"segment {self._player.index + 1}/{len(self._player.segments)}, "
                                 f"{self._player.played_s:.1f}/{self._record.duration_s:.1f} s")
        return Status.RUNNING

    def _set_record(self, trajectory: Trajectory) -> None:
        if self._legs_only:
            self.context.leg_trajectory = trajectory
        else:
            self.context.trajectory = trajectory

    def halt(self) -> None:
        if not self._use_odometry:
            self._set_record(self._record.truncated(self._player.played_s))


class GoToLastSighting(MissionLeaf):
    """Fly back to where a marker was last seen, on visual odometry.

    Ports: marker. Needs the mission's odometry (close_legs_on: odometry). RUNNING while
    flying there, FAILURE on the ground, SUCCESS over the spot (or at once when the marker was never seen or there
    is no odometry: there is nowhere better to look from)."""

    FLIGHT_NEEDED = "flying"
    FLIGHT_AFTER = "unchanged"

    PORTS = (Port("marker", str, description="marker name from the mission config"),)

    def initialise(self) -> None:
        self._controller = self.context.make_controller()
        self._spot = self.context.last_seen.get(self.port("marker"))
        if self._spot is not None and self.context.odometry_position is not None:
            self.log(f"going back to where {self.port('marker')!r} was last seen")

    def update(self) -> Status:
        if self.grounded():
            return Status.FAILURE
        if self._spot is None or self.context.odometry_position is None:
            return Status.SUCCESS
        if self.fly_toward(self._spot, self._controller):
            self.feedback_message = "over the last sighting"
            return Status.SUCCESS
        self.feedback_message = "flying to the last sighting"
        return Status.RUNNING
