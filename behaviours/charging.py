"""Battery across many flights: is there enough for one more area, and charging on the
dock when there is not."""

from __future__ import annotations

from typing import Any

from py_trees.common import Status

from behaviours.base import Port
from behaviours.mission_leaf import MissionLeaf
from behaviours.search import PATTERN_PARAMS, check_pattern_ports
from robots.interfaces import FlightState

# Flight time an area costs beyond its pattern and the way back: take-off (2 s at the
# profile's 0.5 m/s climb), centring and the 2 s hover over a target (up to ~10 s),
# finding and centring on the pad (up to ~10 s) and landing (~2 s), rounded up.
FLIGHT_ALLOWANCE_S = 30.0


class BatteryCovers(MissionLeaf):
    """Can the battery fly one more area's search and the way back?

    Ports: pattern and its parameters (as FollowPattern's). Reads @observation (navdata's
    battery). The estimate: the pattern's legs at their steady speed, twice (out and back),
    plus FLIGHT_ALLOWANCE_S, as a share of the profile's full-battery flight time. SUCCESS
    when the battery minus that share stays at or above the reserve (the supervisor's low
    level), FAILURE otherwise or when the pattern's parameters are wrong."""

    KIND = "Condition"
    PORTS = (Port("pattern", str, description="registered pattern name"),) + PATTERN_PARAMS

    def __init__(self, name: str | None = None, **ports: Any) -> None:
        super().__init__(name, **ports)
        check_pattern_ports(self._label(), ports)

    def needed_pct(self) -> float:
        """Battery percent one more area costs (raises ValueError for bad pattern parameters)."""
        params = {k: self.port(k) for k in self.port_values() if k != "pattern"}
        legs = self.context.patterns.legs(self.port("pattern"), **params)
        speed = self.context.speed
        out_s = sum(leg.duration_s if leg.duration_s is not None
                    else speed.duration_for(leg.distance_m, leg.offset_px) for leg in legs)
        flight_s = 2.0 * out_s + FLIGHT_ALLOWANCE_S
        full_s = self.context.battery_flight_time_s
        return 0.0 if full_s is None else 100.0 * flight_s / full_s

    def update(self) -> Status:
        try:
            needed = self.needed_pct()
        except ValueError as exc:
            self.feedback_message = str(exc)
            return Status.FAILURE
        return battery_covers(self, needed, "the area")


def battery_covers(leaf: MissionLeaf, needed_pct: float, what: str) -> Status:
    """SUCCESS when the battery minus `needed_pct` keeps the reserve; else FAILURE, logged
    (the tree charges first). Shared by BatteryCovers and BatteryFor."""
    battery = leaf.observation.navdata.battery_pct
    if battery - needed_pct >= leaf.context.battery_reserve_pct:
        leaf.feedback_message = f"battery {battery:.0f} % covers {needed_pct:.1f} %"
        return Status.SUCCESS
    leaf.feedback_message = (f"battery {battery:.0f} % minus {needed_pct:.1f} % for {what} is below the "
                             f"{leaf.context.battery_reserve_pct:g} % reserve")
    leaf.log(leaf.feedback_message + ": charging first", "warning")
    return Status.FAILURE


class ChargeBattery(MissionLeaf):
    """Charge the landed drone on the CoBot's dock.

    Ports: to_pct (stop charging at this battery level, default 95). Reads @observation.
    RUNNING while the battery charges (Drone.charge), SUCCESS at the level, FAILURE when
    the drone is not landed or the backend cannot charge it. Halting it stops the charge."""

    FLIGHT_NEEDED = "landed"
    FLIGHT_AFTER = "unchanged"

    PORTS = (Port("to_pct", float, 95.0, "battery percent to charge to", minimum=1.0, maximum=100.0),)

    def initialise(self) -> None:
        self._started = self.now()
        self._error: str | None = None
        nav = self.observation.navdata
        self._airborne = nav.state != FlightState.LANDED
        if self._airborne:
            self._error = "the drone is not landed on the CoBot"
        elif nav.battery_pct < self.port("to_pct") and not self.context.drone.charge(True):
            self._error = "this drone cannot be charged by the mission (swap its battery)"
        else:
            self.log(f"charging from {nav.battery_pct:.0f} % to {self.port('to_pct'):g} %")

    def update(self) -> Status:
        if self._error is not None:
            if self._airborne:
                self.wrong_flight_state(self._error)
            else:
                self.feedback_message = self._error
            return Status.FAILURE
        battery = self.observation.navdata.battery_pct
        visit = self.context.visit
        if visit is not None:
            visit.charge_s += self.context.frame_period_s
        if battery >= self.port("to_pct"):
            self.context.drone.charge(False)
            self.log(f"charged to {battery:.0f} % in {(self.now() - self._started) * 1e-9:.0f} s")
            self.feedback_message = f"charged ({battery:.0f} %)"
            return Status.SUCCESS
        self.feedback_message = f"charging: {battery:.0f} %"
        return Status.RUNNING

    def halt(self) -> None:
        self.context.drone.charge(False)
