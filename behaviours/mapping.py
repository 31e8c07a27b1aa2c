"""Placing what the drone sees on the building map: the flight's visual odometry is
anchored on the CoBot's pose at take-off (through the pad in the first frame), and a
centred marker's map position is that anchor composed with the odometry since."""

from __future__ import annotations

import math
from typing import Any

from py_trees.common import Status

from behaviours.base import Port, PortError, is_reference
from behaviours.context import Location, MapAnchor
from behaviours.mission_leaf import MissionLeaf
from control.coverage import inside

class AnchorOnPad(MissionLeaf):
    """Anchor this flight's visual odometry on the building map.

    Ports: marker (the CoBot's pad, default `home`); unseen (what to do when the pad is not
    in view within 1 s: `fail`, or `cobot_pose`, the default: anchor on the CoBot's pose
    itself, logged as a warning). Reads @observation, @cobot_status and the mission's
    visual odometry. Run right after TakeOff: the drone's map position is the CoBot's pose
    composed with the drone's offset from the pad seen in the frame (the take-off drift,
    which the odometry does not see during the climb, is measured, not assumed away).
    Port heading: `yaw` (the default) takes the CoBot's heading at the mission's first
    anchor and, at every later one, the drone's own navdata yaw turned onto the map by
    that first pairing: the drone lands on the deck at whatever heading it flew, and a
    firmware yaw loop on a biased gyro turns the airframe a little every flight, so after
    a few rides it no longer sits along the CoBot, while a magnetometer-fused yaw knows
    how it sits; `cobot` takes the CoBot's heading every time (the drone assumed to sit
    along it). SUCCESS once anchored; RUNNING while looking for the pad; FAILURE with
    `unseen=fail` after that second, or when the mission has no visual odometry (config
    close_legs_on: odometry). A tree that would rather find the pad than anchor on the
    CoBot's pose (half a metre off after a drifting climb) looks for it after a FAILURE
    and anchors again."""

    FLIGHT_AFTER = "unchanged"

    PORTS = (Port("marker", str, "home", "the pad on the CoBot (a marker name)"),
             Port("unseen", str, "cobot_pose", "pad not in view within 1 s: fail, or cobot_pose (anchor on the "
                                               "CoBot's pose)"),
             Port("heading", str, "yaw", "the flight's map heading: yaw (the drone's navdata yaw, paired with "
                                         "the CoBot's heading at the first anchor) or cobot (the CoBot's)"))
    WAIT_S = 1.0
    UNSEEN = ("fail", "cobot_pose")
    HEADINGS = ("yaw", "cobot")

    def __init__(self, name: str | None = None, **ports: Any) -> None:
        super().__init__(name, **ports)
        for port, allowed in (("unseen", self.UNSEEN), ("heading", self.HEADINGS)):
            value = self.raw_port(port)
            if not is_reference(value) and value not in allowed:
                raise PortError(f"{self._label()}: port {port!r} expects {' or '.join(allowed)}, got {value!r}")

    def initialise(self) -> None:
        self._start = self.now()

    def update(self) -> Status:
        odometry = self.context.odometry_position
        if odometry is None:
            self.feedback_message = "needs visual odometry (config close_legs_on: odometry)"
            return Status.FAILURE
        unseen, heading_from = self.port("unseen"), self.port("heading")
        for port, value, allowed in (("unseen", unseen, self.UNSEEN), ("heading", heading_from, self.HEADINGS)):
            if value not in allowed:
                self.feedback_message = f"port {port!r} expects {' or '.join(allowed)}, got {value!r}"
                return Status.FAILURE
        pose = self.cobot_status.pose
        found = self.detect(self.port("marker")) if self.observation.frame is not None else None
        if found is None and (self.now() - self._start) * 1e-9 < self.WAIT_S:
            self.feedback_message = "looking for the pad"
            return Status.RUNNING
        fwd, left = (0.0, 0.0)
        if found is not None:
            to_pad = self.context.metres_from_pixel(found.u, found.v, self.observation.navdata.altitude_m)
            fwd, left = -to_pad[0], -to_pad[1]
        elif unseen == "fail":
            self.feedback_message = "pad not in view"
            self.log("pad not in view after take-off", "warning")
            return Status.FAILURE
        else:
            self.log("pad not in view after take-off: anchored on the CoBot's pose", "warning")
        theta = self._map_heading(pose.theta) if heading_from == "yaw" else pose.theta
        # The pad offset is in the body frame now: the take-off frame turned by the yaw since.
        c, s = math.cos(theta + self.context.heading_rad), math.sin(theta + self.context.heading_rad)
        self.context.map_anchor = MapAnchor(pose.x + c * fwd - s * left, pose.y + s * fwd + c * left,
                                            theta, odometry)
        self.feedback_message = f"anchored at ({self.context.map_anchor.x:.2f}, {self.context.map_anchor.y:.2f}) m"
        return Status.SUCCESS

    def _map_heading(self, cobot_theta: float) -> float:
        """The take-off frame's map heading from the drone's yaw: the first anchor pairs the
        yaw with the CoBot's heading (the drone set down along it), later ones turn the yaw
        by that pairing. The CoBot's heading where the drone has no yaw."""
        context = self.context
        yaw = context.takeoff_yaw_rad
        if yaw is None:
            return cobot_theta
        if context.yaw_to_map_rad is None:
            context.yaw_to_map_rad = math.remainder(cobot_theta - yaw, math.tau)
            return cobot_theta
        theta = math.remainder(yaw + context.yaw_to_map_rad, math.tau)
        self.log(f"the drone sits {math.degrees(math.remainder(theta - cobot_theta, math.tau)):+.1f} deg off the "
                 "CoBot's heading (its yaw since the first anchor)")
        return theta


class LocateMarker(MissionLeaf):
    """Put the named marker on the building map.

    Ports: marker; area (the area searched: the report's area when the located position
    lies in none of the building map's areas, else the one it lies in). Reads @observation and the
    mission's visual odometry and map anchor (AnchorOnPad). SUCCESS when the marker is in
    this frame and is placed: map anchor composed with the odometry since take-off plus
    the marker's offset in the image (the located position is kept for result.json, /tf
    and the 3-D panel); RUNNING for up to 1 s while the marker is out of view (a dropped
    frame); FAILURE without a map anchor or after that second."""

    FLIGHT_AFTER = "unchanged"

    PORTS = (Port("marker", str, description="marker name from the mission config"),
             Port("area", str, "", "the search area, for the report"))
    WAIT_S = 1.0

    def initialise(self) -> None:
        self._start = self.now()

    def update(self) -> Status:
        anchor, odometry = self.context.map_anchor, self.context.odometry_position
        if anchor is None or odometry is None:
            self.feedback_message = "no map anchor (AnchorOnPad after TakeOff) or no visual odometry"
            return Status.FAILURE
        marker = self.port("marker")
        found = self.detect(marker) if self.observation.frame is not None else None
        if found is None:
            if (self.now() - self._start) * 1e-9 >= self.WAIT_S:
                self.feedback_message = f"{marker} not in view"
                return Status.FAILURE
            return Status.RUNNING
        fwd, left = self.context.metres_from_pixel(found.u, found.v, self.observation.navdata.altitude_m)
        x, y = anchor.to_map((odometry[0] + fwd, odometry[1] + left))
        # The area the map says the object lies in: seen from one room near another's wall
        # (the simulator has no walls) it is in that other room; else the area searched.
        area = next((name for name, a in self.context.map_areas.items() if inside(a.polygon, x, y)),
                    self.port("area") or None)
        self.context.located[marker] = Location(marker, area, x, y, self.now(), path_m=self.context.odometry_path_m)
        self.context.end_search(self.now())
        where = f" in {area!r}" if area else ""
        self.log(f"{marker} found{where} at ({x:.2f}, {y:.2f}) m")
        self.feedback_message = f"{marker} at ({x:.2f}, {y:.2f}) m"
        return Status.SUCCESS

    def searched_marker(self) -> str | None:
        return self.raw_port("marker")


class CloseLoopOnPad(MissionLeaf):
    """Close the flight's loop on the pad: correct what it put on the map for the odometry's drift.

    Ports: marker (the located marker to correct, default `target`). Run after the drone has
    centred on the pad and landed on it (the end of the way home): there the odometry says
    the drone is at map `anchor.to_map(odometry)`, while it is truly over the CoBot's pose;
    the difference is the drift accumulated over the flight's path. A marker located in this
    flight is moved back by that drift in proportion to the path flown when it was located
    (drift grows with the distance flown). Reads the map anchor, the odometry and
    @cobot_status. SUCCESS (with nothing to do when no marker was located this flight, or
    the flight has no anchor)."""

    FLIGHT_AFTER = "unchanged"

    PORTS = (Port("marker", str, "target", "the located marker to correct"),)

    def update(self) -> Status:
        anchor, odometry = self.context.map_anchor, self.context.odometry_position
        located = self.context.located.get(self.port("marker"))
        path = self.context.odometry_path_m
        if anchor is None or odometry is None or located is None or located.corrected_m or path <= 0:
            self.feedback_message = "nothing to correct"
            return Status.SUCCESS
        visit = self.context.visit
        if visit is not None and visit.took_off_ns is not None and located.stamp_ns < visit.took_off_ns:
            self.feedback_message = "located on an earlier flight"
            return Status.SUCCESS
        pose = self.cobot_status.pose
        ex, ey = (a - b for a, b in zip(anchor.to_map(odometry), (pose.x, pose.y)))
        share = min(max(located.path_m / path, 0.0), 1.0)
        x, y = located.x - share * ex, located.y - share * ey
        moved = math.hypot(x - located.x, y - located.y)
        self.context.located[located.marker] = Location(located.marker, located.area, x, y, located.stamp_ns,
                                                        located.path_m, corrected_m=max(moved, 1e-9))
        self.log(f"closed the loop on the pad: drift {math.hypot(ex, ey) * 100:.1f} cm over {path:.1f} m; "
                 f"{located.marker} moved {moved * 100:.1f} cm to ({x:.2f}, {y:.2f}) m")
        self.feedback_message = f"{located.marker} at ({x:.2f}, {y:.2f}) m"
        return Status.SUCCESS
