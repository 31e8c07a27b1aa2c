"""Conditions on the drone's safety state, for trees that must give way to it."""

from __future__ import annotations

from py_trees.common import Status

from behaviours.base import Port, convert_literal, is_reference, reference_key
from behaviours.context import BATTERY_LOW_KEY, TIME_LOW_KEY
from behaviours.mission_leaf import MissionLeaf


class BatteryOk(MissionLeaf):
    """Is the battery still good enough to go on searching?

    Ports: battery_low (bool, default {@battery_low}: the root blackboard key the safety
    supervisor, mission/supervisor.py, raises when navdata's battery falls below the
    config's battery_low_pct). SUCCESS while the flag is down (or not set), FAILURE once it
    is up. Meant as the first child of a ReactiveSequence around the search, so the search
    is halted the tick the flag rises and the tree goes on to fly home and land; the first
    FAILURE is logged as a mission event."""

    KIND = "Condition"
    PORTS = (Port("battery_low", bool, "{" + BATTERY_LOW_KEY + "}",
                  "true when the battery is low (the supervisor's flag)"),)

    def __init__(self, name: str | None = None, **ports) -> None:
        super().__init__(name, **ports)
        self._reported = False

    def update(self) -> Status:
        raw = self.raw_port("battery_low")
        # An unset key means no supervisor is watching: nothing says the battery is low.
        low = bool(self.read_key(reference_key(raw), False)) if is_reference(raw) else convert_literal(raw, bool)
        if not low:
            self.feedback_message = "battery ok"
            return Status.SUCCESS
        battery = self.observation.navdata.battery_pct
        self.feedback_message = f"battery low ({battery:.0f} %)"
        if not self._reported:
            self._reported = True
            self.log(f"battery low ({battery:.0f} %): search halted, flying home", "warning")
        return Status.FAILURE


class TimeOk(MissionLeaf):
    """Is there still time to go on searching?

    Ports: time_low (bool, default {@time_low}: the root blackboard key the runner raises
    once the mission time left is down to the return reserve, the time to fly home and
    land on the CoBot). SUCCESS while the flag is down (or not set), FAILURE once it is
    up. Used as BatteryOk is: first in a ReactiveSequence around the search, so the drone
    returns to the CoBot before the hard limit, as an aircraft returns to launch; before
    a flight, so none starts that could not come back. The first FAILURE is logged."""

    KIND = "Condition"
    PORTS = (Port("time_low", bool, "{" + TIME_LOW_KEY + "}",
                  "true when the mission time left is the return reserve (the runner's flag)"),)

    def __init__(self, name: str | None = None, **ports) -> None:
        super().__init__(name, **ports)
        self._reported = False

    def update(self) -> Status:
        raw = self.raw_port("time_low")
        low = bool(self.read_key(reference_key(raw), False)) if is_reference(raw) else convert_literal(raw, bool)
        if not low:
            self.feedback_message = "time ok"
            return Status.SUCCESS
        self.feedback_message = "mission time nearly up"
        if not self._reported:
            self._reported = True
            self.log("mission time nearly up: search halted, returning to the CoBot", "warning")
        return Status.FAILURE
