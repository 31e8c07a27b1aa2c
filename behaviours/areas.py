"""Leaves of a search that goes from area to area: opening and closing the record of
one area visit, and asking whether the target has been centred over."""

from __future__ import annotations

from py_trees.common import Status

from behaviours.base import Port
from behaviours.context import BATTERY_LOW_KEY, AreaVisit
from behaviours.mission_leaf import MissionLeaf


class BeginArea(MissionLeaf):
    """Open the record of a visit of a search area (result.json's `areas`).

    Ports: area (the area's name; the CoBot's place of the same name). SUCCESS at once,
    after closing a visit still open as `interrupted` and starting a new one with this
    tick's battery. The runner adds drive and flight time to the open visit every tick."""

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

    Ports: marker (the searched marker). Reads @battery_low. SUCCESS at once: the outcome
    is `found` when the marker was located in this visit, `interrupted` when the battery
    flag is up (the search was cut short), `not_found` otherwise. SUCCESS with nothing to
    do when no visit is open."""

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
            outcome = "interrupted"
        else:
            outcome = "not_found"
        _close(visit, outcome, self.now(), self.observation.navdata.battery_pct)
        self.log(f"area {visit.area!r}: {outcome.replace('_', ' ')}")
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
        if marker in self.context.centred:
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
