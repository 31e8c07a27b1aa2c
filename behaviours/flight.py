"""Take-off, landing and hovering: the leaves that confirm themselves through navdata."""

from __future__ import annotations

from py_trees.common import Status

from behaviours.base import Port
from behaviours.mission_leaf import MissionLeaf
from control import Trajectory, VelocityCommand
from robots.interfaces import FlightState

ALTITUDE_TOLERANCE_M = 0.1
CLIMB_GAIN_PER_M = 1.5        # normalised vz per metre of altitude error
TAKEOFF_TIMEOUT_S = 15.0
LAND_TIMEOUT_S = 20.0


class TakeOff(MissionLeaf):
    """Take off and climb to `altitude` above what is below.

    Ports: altitude (m, default 1.0). Reads @observation (navdata). RUNNING until navdata
    says flying within 0.1 m of the altitude (correcting with vz once flying), SUCCESS
    then; FAILURE if the drone is not flying after 15 s."""

    FLIGHT_AFTER = "flying"

    PORTS = (Port("altitude", float, 1.0, "metres above the surface below", minimum=0.2, maximum=10.0),)

    def initialise(self) -> None:
        self._start = self.now()
        self._target = self.port("altitude")
        if self.observation.navdata.state == FlightState.LANDED:
            self.context.drone.takeoff()
            self.log(f"taking off to {self._target:.2f} m")
            # The take-off point and heading are the origin of the trajectory, of visual
            # odometry and of the frame legs fly in.
            attitude = self.observation.navdata.attitude
            self.context.takeoff_yaw_rad = attitude[2] if attitude is not None else None
            self.context.heading_rad = 0.0
            self.context.trajectory = Trajectory()
            self.context.leg_trajectory = Trajectory()
            if self.context.odometry_position is not None:
                self.context.odometry_position = (0.0, 0.0)
            self.context.odometry_path_m = 0.0
            self.context.map_anchor = None          # each flight is anchored anew (AnchorOnPad)
            if self.context.visit is not None:
                self.context.visit.took_off_ns = self._start

    def update(self) -> Status:
        nav = self.observation.navdata
        if (self.now() - self._start) * 1e-9 > TAKEOFF_TIMEOUT_S:
            self.feedback_message = f"not flying after {TAKEOFF_TIMEOUT_S:g} s (state {nav.state.value})"
            return Status.FAILURE
        if nav.state != FlightState.FLYING:
            self.feedback_message = nav.state.value
            return Status.RUNNING
        error = self._target - nav.altitude_m
        if abs(error) <= ALTITUDE_TOLERANCE_M:
            self.feedback_message = f"flying at {nav.altitude_m:.2f} m"
            if self.context.milestones.took_off_ns is None:
                self.context.milestones.took_off_ns = self.now()
            return Status.SUCCESS
        # Altitude changes are not part of the search trajectory: not recorded.
        self.command(VelocityCommand(vz=CLIMB_GAIN_PER_M * error), record=False)
        self.feedback_message = f"climbing: {nav.altitude_m:.2f} m of {self._target:.2f} m"
        return Status.RUNNING


class Land(MissionLeaf):
    """Land on whatever is below.

    No ports. Reads @observation (navdata). RUNNING until navdata says landed, then
    SUCCESS; FAILURE if not landed after 20 s."""

    FLIGHT_AFTER = "landed"

    def initialise(self) -> None:
        self._start = self.now()
        if self.observation.navdata.state != FlightState.LANDED:
            self.context.drone.land()
            self.log("landing")
            if self.context.milestones.land_commanded_ns is None:
                self.context.milestones.land_commanded_ns = self.now()

    def update(self) -> Status:
        state = self.observation.navdata.state
        if state == FlightState.LANDED:
            self.feedback_message = "landed"
            return Status.SUCCESS
        if (self.now() - self._start) * 1e-9 > LAND_TIMEOUT_S:
            self.feedback_message = f"not landed after {LAND_TIMEOUT_S:g} s"
            return Status.FAILURE
        self.feedback_message = state.value
        return Status.RUNNING


class Hover(MissionLeaf):
    """Hover for `duration` seconds of mission time, optionally holding over a marker.

    Ports: duration (s); marker (optional): while that marker is in view the drone keeps
    the paper's P control on it, as the paper's drone "hovers above the marker"; out of
    view, or with no marker, it sends the hover command (the firmware holds on its optical
    flow). RUNNING until the time has passed, then SUCCESS."""

    FLIGHT_AFTER = "unchanged"

    PORTS = (Port("duration", float, description="seconds", minimum=0.0, maximum=3600.0),
             Port("marker", str, "", "hold over this marker while it is in view (optional)"))

    def initialise(self) -> None:
        self._end = self.now() + int(self.port("duration") * 1e9)
        self._controller = self.context.make_controller()

    def update(self) -> Status:
        if self.now() >= self._end:
            return Status.SUCCESS
        marker = self.port("marker")
        found = self.detect(marker) if marker and self.observation.frame is not None else None
        if found is not None:
            nav = self.observation.navdata
            command = self._controller.command((found.u, found.v), self.context.frame_period_s, nav.altitude_m,
                                               attitude=self.frame_attitude(), velocity=nav.velocity)
            self.command(command)
        else:
            self.command(VelocityCommand.hover())
        self.feedback_message = f"hovering, {(self._end - self.now()) * 1e-9:.1f} s left"
        return Status.RUNNING
