"""Placing what the drone sees on the building map: the flight's visual odometry is
anchored on the CoBot's pose at take-off (through the pad in the first frame), and a
centred marker's map position is that anchor composed with the odometry since."""

from __future__ import annotations

import math

from py_trees.common import Status

from behaviours.base import Port
from behaviours.context import Location, MapAnchor
from behaviours.mission_leaf import MissionLeaf

class AnchorOnPad(MissionLeaf):
    """Anchor this flight's visual odometry on the building map.

    Ports: marker (the CoBot's pad, default `home`). Reads @observation, @cobot_status and
    the mission's visual odometry. Run right after TakeOff: the drone's map position is the
    CoBot's pose composed with the drone's offset from the pad seen in the frame (the
    take-off drift is measured, not assumed away), heading the CoBot's. SUCCESS once
    anchored; if the pad is not in view within 1 s the anchor is the CoBot's pose itself
    (logged as a warning) and it still SUCCEEDs; FAILURE when the mission has no visual
    odometry (config close_legs_on: odometry)."""

    PORTS = (Port("marker", str, "home", "the pad on the CoBot (a marker name)"),)
    WAIT_S = 1.0

    def initialise(self) -> None:
        self._start = self.now()

    def update(self) -> Status:
        odometry = self.context.odometry_position
        if odometry is None:
            self.feedback_message = "needs visual odometry (config close_legs_on: odometry)"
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
        else:
            self.log("pad not in view after take-off: anchored on the CoBot's pose", "warning")
        c, s = math.cos(pose.theta), math.sin(pose.theta)
        self.context.map_anchor = MapAnchor(pose.x + c * fwd - s * left, pose.y + s * fwd + c * left,
                                            pose.theta, odometry)
        self.feedback_message = f"anchored at ({self.context.map_anchor.x:.2f}, {self.context.map_anchor.y:.2f}) m"
        return Status.SUCCESS


class LocateMarker(MissionLeaf):
    """Put the named marker on the building map.

    Ports: marker; area (the area searched, for the report). Reads @observation and the
    mission's visual odometry and map anchor (AnchorOnPad). SUCCESS when the marker is in
    this frame and is placed: map anchor composed with the odometry since take-off plus
    the marker's offset in the image (the located position is kept for result.json, /tf
    and the 3-D panel); RUNNING for up to 1 s while the marker is out of view (a dropped
    frame); FAILURE without a map anchor or after that second."""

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
        area = self.port("area") or None
        self.context.located[marker] = Location(marker, area, x, y, self.now())
        self.context.end_search(self.now())
        where = f" in {area!r}" if area else ""
        self.log(f"{marker} found{where} at ({x:.2f}, {y:.2f}) m")
        self.feedback_message = f"{marker} at ({x:.2f}, {y:.2f}) m"
        return Status.SUCCESS

    def searched_marker(self) -> str | None:
        return self.raw_port("marker")
