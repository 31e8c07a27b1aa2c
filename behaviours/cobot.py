"""The CoBot leaf: drive the CoBot (with the drone riding on it) to a named place."""

from __future__ import annotations

from py_trees.common import Status

from behaviours.base import Port
from behaviours.mission_leaf import MissionLeaf
from robots.interfaces import CoBotState, FlightState


class CoBotNavigate(MissionLeaf):
    """Drive the CoBot to a named place of its map, carrying the landed drone.

    Ports: goal (place name). Reads @cobot_status and @observation (the drone must be landed
    on the CoBot). RUNNING while the CoBot drives, SUCCESS on arrival at the goal, FAILURE
    if the CoBot reports failure or stops, or if the drone is not landed. Halting it
    cancels the drive."""

    FLIGHT_NEEDED = "landed"
    FLIGHT_AFTER = "unchanged"

    PORTS = (Port("goal", str, description="place on the CoBot's map"),)
    RIDES_COBOT = True

    def initialise(self) -> None:
        self._goal = self.port("goal")
        self._sent = False
        if self.observation.navdata.state != FlightState.LANDED:
            self.wrong_flight_state("the drone is not landed on the CoBot")
            return
        self.context.cobot.navigate_to(self._goal)
        self._sent = True
        self.log(f"CoBot driving to {self._goal!r}")

    def update(self) -> Status:
        if not self._sent:
            return Status.FAILURE
        status = self.cobot_status
        if status.place != self._goal:          # this tick's status predates the request
            return Status.RUNNING
        if status.state == CoBotState.ARRIVED:
            self.feedback_message = f"arrived at {self._goal!r}"
            return Status.SUCCESS
        if status.state in (CoBotState.FAILED, CoBotState.IDLE):
            self.feedback_message = f"CoBot could not reach {self._goal!r} ({status.state.value})"
            self.log(self.feedback_message, "error")
            return Status.FAILURE
        self.feedback_message = f"driving to {self._goal!r}"
        return Status.RUNNING

    def halt(self) -> None:
        self.context.cobot.cancel()
