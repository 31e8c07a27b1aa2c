"""Leaves of a search that goes from area to area: the lawnmower that covers an area of
the building map, opening and closing the record of one area visit, and asking whether
the target has been centred over."""

from __future__ import annotations

import math

from py_trees.common import Status

from behaviours.base import Port
from behaviours.context import BATTERY_LOW_KEY, TIME_LOW_KEY, AreaVisit, MapArea
from behaviours.mission_leaf import MissionLeaf


class LawnmowerForArea(MissionLeaf):
    """Size the lawnmower that covers a search area of the building map.

    Ports: area (a search area of the map, searched from the CoBot's place of that name);
    spacing (m between rows); margin (m the rows stop short of the far wall); outputs
    width, length, turn (FollowPattern's lawnmower parameters). Reads the mission's map
    areas. The area's rectangle is taken in the frame of the CoBot's stop (forward into
    the room, left): the rows run forward `length` = the room's depth minus `margin`, and
    step to the side with more floor (`turn`), as many `spacing`s as fit (`width`; 0 is a
    single row, for a narrow room). SUCCESS once written; FAILURE when the map has no such
    area, the place gives no heading, or the area lies behind the stop."""

    FLIGHT_AFTER = "unchanged"

    PORTS = (Port("area", str, description="search area of the building map"),
             Port("spacing", float, 0.8, "distance between the rows (m)"),
             Port("margin", float, 0.5, "the rows stop this far short of the far wall (m)"),
             Port("width", float, direction="output", description="lawnmower: width across the rows (m)"),
             Port("length", float, direction="output", description="lawnmower: row length (m)"),
             Port("turn", str, direction="output", description="lawnmower: the side the rows step to"))

    def update(self) -> Status:
        name = self.port("area")
        area = self.context.map_areas.get(name)
        if area is None:
            return self._fail(unknown_area(self.context, name))
        spacing, margin = self.port("spacing"), self.port("margin")
        if spacing <= 0 or margin < 0:
            return self._fail(f"spacing must be > 0 and margin >= 0, got {spacing:g} and {margin:g}")
        sized = lawnmower_for(area, spacing, margin)
        if sized is None:
            return self._fail(f"area {name!r} lies behind the CoBot's stop or the stop has no heading")
        width, length, turn = sized
        self.set_output("width", width)
        self.set_output("length", length)
        self.set_output("turn", turn)
        self.feedback_message = f"{name}: lawnmower {width:.1f} x {length:.1f} m, turning {turn}"
        return Status.SUCCESS

    def _fail(self, message: str) -> Status:
        self.feedback_message = message
        self.log(message, "error")
        return Status.FAILURE


def unknown_area(context, name: str) -> str:
    """The sentence for an area the building map does not have."""
    known = ", ".join(context.map_areas) or "none"
    return f"the building map has no search area {name!r} (its areas: {known})"


def lawnmower_for(area: MapArea, spacing: float, margin: float) -> tuple[float, float, str] | None:
    """(width, length, turn) of the lawnmower covering `area` from its stop, or None when
    the stop has no heading or the area has no depth ahead of it."""
    if area.stop_heading is None:
        return None
    c, s = math.cos(area.stop_heading), math.sin(area.stop_heading)
    ahead, lefts = [], []
    for x in (area.min_xy[0], area.max_xy[0]):
        for y in (area.min_xy[1], area.max_xy[1]):
            dx, dy = x - area.stop_xy[0], y - area.stop_xy[1]
            ahead.append(c * dx + s * dy)
            lefts.append(-s * dx + c * dy)
    length = max(ahead) - margin
    if length <= 0:
        return None
    left, right = max(max(lefts), 0.0), max(-min(lefts), 0.0)
    turn, side = ("left", left) if left >= right else ("right", right)
    rows = math.floor(side / spacing + 1e-9)     # rows past the first that stay on the floor
    return round(rows * spacing, 6), round(length, 6), turn


class BeginArea(MissionLeaf):
    """Open the record of a visit of a search area (result.json's `areas`).

    Ports: area (the area's name; the CoBot's place of the same name). SUCCESS at once,
    after closing a visit still open as `interrupted` and starting a new one with this
    tick's battery. The runner adds drive and flight time to the open visit every tick."""

    FLIGHT_AFTER = "unchanged"

    PORTS = (Port("area", str, description="search area (a place on the CoBot's map)"),)

    def update(self) -> Status:
        area = self.port("area")
        open_visit = self.context.visit
        if open_visit is not None:
            _close(open_visit, "interrupted", self.now(), self.observation.navdata.battery_pct)
        battery = self.observation.navdata.battery_pct
        self.context.area_visits.append(AreaVisit(area, self.now(), battery))
        self.log(f"searching area {area!r} (battery {battery:.0f} %)")
        self.feedback_message = f"visiting {area!r}"
        return Status.SUCCESS


class EndArea(MissionLeaf):
    """Close the record of the current area visit with its outcome.

    Ports: marker (the searched marker). Reads @battery_low and @time_low. SUCCESS at
    once: the outcome is `found` when the marker was located in this visit, `interrupted`
    when the battery or time flag is up (the search was cut short: `cut_short_by` says
    which), `not_found` otherwise; the visit keeps the area's coverage at its end. SUCCESS
    with nothing to do when no visit is open."""

    FLIGHT_AFTER = "unchanged"

    PORTS = (Port("marker", str, description="marker name from the mission config"),)

    def update(self) -> Status:
        visit = self.context.visit
        if visit is None:
            self.feedback_message = "no area visit open"
            return Status.SUCCESS
        located = self.context.located.get(self.port("marker"))
        if located is not None and located.stamp_ns >= visit.start_ns:
            outcome = "found"
        elif self.read_key(BATTERY_LOW_KEY, False):
            outcome, visit.cut_short_by = "interrupted", "battery"
        elif self.read_key(TIME_LOW_KEY, False):
            outcome, visit.cut_short_by = "interrupted", "time limit"
        else:
            outcome = "not_found"
        visit.coverage_pct = self.context.coverage_pct(visit.area)
        _close(visit, outcome, self.now(), self.observation.navdata.battery_pct)
        seen = f", {visit.coverage_pct:.1f} % of its floor seen" if visit.coverage_pct is not None else ""
        self.log(f"area {visit.area!r}: {outcome.replace('_', ' ')}{seen}")
        self.feedback_message = f"{visit.area!r}: {outcome}"
        return Status.SUCCESS


class MarkerCentred(MissionLeaf):
    """Has the drone centred over the named marker in this mission?

    Ports: marker. SUCCESS when CentreOnMarker succeeded on it, FAILURE otherwise. After a
    search of one area this is the loop's stop condition."""

    KIND = "Condition"
    PORTS = (Port("marker", str, description="marker name from the mission config"),)

    def update(self) -> Status:
        marker = self.port("marker")
        if self.context.centred_on(marker):
            self.feedback_message = f"{marker} centred"
            return Status.SUCCESS
        self.feedback_message = f"{marker} not centred"
        return Status.FAILURE

    def searched_marker(self) -> str | None:
        return self.raw_port("marker")


def _close(visit: AreaVisit, outcome: str, stamp_ns: int, battery_pct: float) -> None:
    visit.outcome = outcome
    visit.end_ns = stamp_ns
    visit.battery_end_pct = battery_pct
