"""py_trees leaves of the drone + CoBot mission. Each wraps perception and control and
talks to the robots only through the `robots` interfaces (via the MissionContext).

`register_mission_leaves(registry)` adds them to a mission.registry.NodeRegistry under
the node IDs of the XML contract."""

from behaviours.areas import BeginArea, EndArea, LawnmowerForArea, MarkerCentred
from behaviours.charging import BatteryCovers, ChargeBattery
from behaviours.cobot import CoBotNavigate
from behaviours.coverage import COVERAGE_LEAVES, AreaCovered, BatteryFor, FlyCoverage, PlanCoverage, SearchAreas
from behaviours.context import BLACKBOARD_KEYS, AreaVisit, Location, MapAnchor, MapArea, MapStop, MissionContext, MissionEvent, Sighting
from behaviours.flight import Hover, Land, TakeOff
from behaviours.mapping import AnchorOnPad, CloseLoopOnPad, LocateMarker
from behaviours.markers import CentreOnMarker, MarkerVisible
from behaviours.mission_leaf import MissionLeaf
from behaviours.safety import BatteryOk, TimeOk
from behaviours.search import LEG_DIRECTIONS, FlyLeg, FollowPattern, GoToLastSighting, ReverseTrajectory

MISSION_LEAVES = (CoBotNavigate, TakeOff, FlyLeg, FollowPattern, MarkerVisible, CentreOnMarker, Hover,
                  ReverseTrajectory, GoToLastSighting, Land, BatteryOk, BeginArea, EndArea, MarkerCentred,
                  AnchorOnPad, LocateMarker, BatteryCovers, ChargeBattery, LawnmowerForArea, TimeOk, CloseLoopOnPad) + COVERAGE_LEAVES


def register_mission_leaves(registry):
    """Add the mission leaves and their scripting enums (the leg directions) to `registry`
    (a mission.registry.NodeRegistry); returns it."""
    for cls in MISSION_LEAVES:
        registry.register(cls)
    registry.provide(*BLACKBOARD_KEYS)      # the runner writes them every tick
    registry.register_enums(LEG_DIRECTIONS)
    return registry


__all__ = ["MISSION_LEAVES", "AnchorOnPad", "CloseLoopOnPad", "AreaCovered", "BatteryFor", "FlyCoverage", "PlanCoverage", "SearchAreas",
           "TimeOk", "AreaVisit", "BatteryCovers", "BeginArea", "ChargeBattery", "EndArea",
           "LawnmowerForArea", "Location", "LocateMarker", "MapAnchor", "MapArea", "MapStop", "MarkerCentred", "BatteryOk", "MissionLeaf", "CentreOnMarker", "CoBotNavigate", "FlyLeg", "FollowPattern", "GoToLastSighting", "Hover", "Land",
           "MarkerVisible", "MissionContext", "MissionEvent", "ReverseTrajectory", "Sighting", "TakeOff",
           "register_mission_leaves"]
