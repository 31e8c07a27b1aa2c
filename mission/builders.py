"""Python builders for the bundled missions: the joint CoBot + drone search, the paper's
three experiments as cosearch flies them, the same three exactly as the paper's sections
4 and 6 describe them (`paper_*`), and one search per pattern. Each returns a py_trees root built from the
same node classes the XML loads, so `export_tree(builder())` is its bundled XML.

"Until found" is ReactiveFallback(MarkerVisible, ForceFailure(pattern)): the condition is
re-checked every tick and halts the pattern the moment the marker is in view.

"While the battery lasts" is ReactiveSequence(BatteryOk, search): the safety supervisor
raises @battery_low, BatteryOk fails on that tick, the search is halted and the tree goes
on to fly home (ReverseTrajectory) and land. A marker lost on the way (a gust, someone
covering or moving it) is searched for again: RetryUntilSuccessful around re-acquiring
and centring, Fallback from the reversed trajectory to a search pattern around the end
of it; the mission fails only when those are exhausted."""

from __future__ import annotations

from collections.abc import Callable

from py_trees.behaviour import Behaviour

from behaviours import (AnchorOnPad, AreaCovered, BatteryFor, BatteryOk, BeginArea, CentreOnMarker, ChargeBattery,
                        CoBotNavigate, EndArea, FlyCoverage, FlyLeg, FollowPattern, GoToLastSighting, Hover, Land,
                        LocateMarker, MarkerCentred, MarkerVisible, PlanCoverage, CloseLoopOnPad, ReverseTrajectory, SearchAreas,
                        TakeOff, TimeOk)
from mission.bt import (Fallback, ForceFailure, ForceSuccess, Inverter, LoopString, ReactiveFallback,
                        ReactiveSequence, RetryUntilSuccessful, ScriptNode, Sequence, SubTree, Switch3,
                        attach_conditions)

HOVER_OVER_TARGET_S = 2.0
# Centring on the pad before the firmware's blind landing: on the way down to 0.45 m, where
# the 0.30 m pad overfills the AR.Drone's frame, so CentreOnMarker centres it on its known
# size and ends the descent at the highest altitude where it no longer fits (perception.
# framing). 30 px is 1.9 cm at 0.45 m; 8 frames inside it with the altitude reached means
# the drone is all but still, and the blind landing from there drifts less than from 1 m.
# Holding 1.0 m with 12 px (1.7 cm) instead, the paper's P law circled the pad: centring
# on home p95 12.0 s over seeds 0-19 of cobot_search, against 4.7 s this way (landing
# median 3.4 cm, max 6.6 cm, against 2.7 and 5.1; issue 30).
LANDING_APPROACH_M = 0.45    # CentreOnMarker descend_to
LANDING_THRESHOLD_PX = 30.0
LANDING_HOLD_FRAMES = 15
# If the reversed trajectory ends without the pad in view, look around for it.
HOME_SEARCH = {"pattern": "expanding_square", "step": 0.3, "legs": 8}
# Last resort when three of those failed (visual odometry lost a metre to a frozen camera,
# say): back to where odometry puts the start and a square reaching 0.9 m out.
HOME_SEARCH_WIDE = {"pattern": "expanding_square", "step": 0.3, "legs": 12}


def until_found(marker: str, pattern: Behaviour, name: str | None = None) -> Behaviour:
    return ReactiveFallback([MarkerVisible(name=f"{marker.capitalize()}Visible", marker=marker),
                             ForceFailure(pattern, name=f"{pattern.name}Unfound")],
                            name=name or f"Search{marker.capitalize()}")


def while_battery_ok(search: Behaviour, name: str = "SearchWhileBatteryOk") -> Behaviour:
    """`search`, halted the tick the supervisor raises @battery_low (then FAILURE)."""
    return ReactiveSequence([BatteryOk(name="BatteryOk"), search], name=name)


def land_or_return(search: Behaviour, name: str) -> Behaviour:
    """For the paper's experiments, which land where they end: `search` while the battery
    lasts, then land; if the battery runs low (or the search fails) fly back to the
    take-off point first and land there."""
    return Fallback([Sequence([while_battery_ok(search), Land(name="Land")], name="SearchAndLand"),
                     Sequence([ReverseTrajectory(name="ReverseTrajectory"), Land(name="LandAtStart")],
                              name="ReturnToStartAndLand")], name=name)


def pattern_node(pattern: str, **params) -> Behaviour:
    """A pattern as a node: a forward search is one FlyLeg, the others FollowPattern."""
    if pattern == "forward":
        return FlyLeg(name="ForwardLeg", direction="forward", distance=float(params.get("distance", 3.0)))
    return FollowPattern(name=f"{''.join(p.capitalize() for p in pattern.split('_'))}Pattern",
                         pattern=pattern, **params)


def find_and_centre(pattern: Behaviour, marker: str = "target", hover_s: float = HOVER_OVER_TARGET_S,
                   area: str | None = None, lost_timeout_s: float | None = None) -> Behaviour:
    """Search with `pattern` until the marker is seen, centre over it, then hover over it
    for `hover_s` (0: no hover). A marker lost while centring (a gust) is looked for close by
    and centred on again. With `area` the centred marker is also located on the building
    map (LocateMarker)."""
    look_around = Sequence([GoToLastSighting(name="BackToLastSighting", marker=marker),
                            FollowPattern(name="LookAroundForTarget", pattern="expanding_square", step=0.3, legs=8)],
                           name="LookForTarget")
    centre = Sequence([until_found(marker, look_around, name="ReacquireTarget"),
                       CentreOnMarker(name="CentreOnTarget", marker=marker, brake=True,
                                      **({} if lost_timeout_s is None else {"lost_timeout": lost_timeout_s}))],
                      name="AcquireTarget")
    locate = [LocateMarker(name="LocateTarget", marker=marker, area=area)] if area is not None else []
    hover = [Hover(name="HoverOverTarget", duration=hover_s, marker=marker)] if hover_s > 0 else []
    return Sequence([until_found(marker, pattern), RetryUntilSuccessful(centre, name="RetryCentre", num_attempts=3),
                     *locate, *hover], name="FindTarget")


def return_home_and_land(home: str = "home", offset_px: float = 100.0) -> Behaviour:
    """Reverse to home until the pad is seen (flying home on odometry with the imagined
    marker at most `offset_px` out), centre on it (LANDING_*) and land."""
    way_home = Fallback([until_found(home, ReverseTrajectory(name="ReverseTrajectory", offset_px=offset_px),
                                     name="ReverseUntilHome"),
                         until_found(home, FollowPattern(name="LookForHome", **HOME_SEARCH), name="SearchForHome")],
                        name="FindHome")
    # Settle over the pad before landing: still and centred, not passing through. A lost
    # pad (a gust) is looked for again rather than failing the mission.
    approach = Sequence([way_home, centre_on_home("CentreOnHome", home)], name="FindAndCentreOnHome")
    # Once the wide search has seen the pad, a pad lost while centring is looked for where
    # it was last seen, as the target is.
    look_again = Sequence([GoToLastSighting(name="BackToLastHomeSighting", marker=home),
                           FollowPattern(name="LookAroundForHome", **HOME_SEARCH)], name="LookAgainForHome")
    centre_again = Sequence([until_found(home, look_again, name="ReacquireHome"),
                             centre_on_home("CentreOnHomeAfterWideSearch", home)], name="AcquireHome")
    farther = Sequence([until_found(home, Sequence([ReverseTrajectory(name="BackToStart"),
                                                    FollowPattern(name="LookWiderForHome", **HOME_SEARCH_WIDE)],
                                                   name="LookWider"), name="SearchWiderForHome"),
                        RetryUntilSuccessful(centre_again, name="RetryCentreOnHome", num_attempts=3)],
                       name="FindHomeFarther")
    return Sequence([Fallback([RetryUntilSuccessful(approach, name="RetryHome", num_attempts=3), farther],
                              name="ReachHome"),
                     Land(name="Land")], name="ReturnHome")


def centre_on_home(name: str, home: str = "home") -> Behaviour:
    return CentreOnMarker(name=name, marker=home, threshold_px=LANDING_THRESHOLD_PX, hold_frames=LANDING_HOLD_FRAMES,
                          brake=True, descend_to=LANDING_APPROACH_M)


def cobot_search(place: str = "office", pattern: str = "forward", altitude: float = 1.0, **params) -> Behaviour:
    """The joint task: CoBot drives to `place`, the drone takes off, searches with
    `pattern` until it sees the target, centres and hovers over it, flies the reversed
    trajectory until it sees the pad, centres and lands on it. If the pattern ends without
    a sighting the drone still returns and lands, and the mission reports not found; if
    the supervisor raises @battery_low the search is halted and it goes home at once."""
    return Sequence([CoBotNavigate(name="DriveToSearchArea", goal=place),
                     TakeOff(name="TakeOff", altitude=altitude),
                     ForceSuccess(while_battery_ok(find_and_centre(pattern_node(pattern, **params))), name="SearchOnce"),
                     return_home_and_land()], name="CoBotSearch")


def centre_on_marker(altitude: float = 1.0) -> Behaviour:
    """Paper experiment 1: take off with the marker in view, centre over it, land. If the
    take-off drift carried the marker out of view (or it is lost while centring), a small
    expanding square finds it again."""
    look_around = FollowPattern(name="LookAround", pattern="expanding_square", step=0.2, legs=8)
    centre = Sequence([until_found("target", look_around),
                       CentreOnMarker(name="CentreOnTarget", marker="target", brake=True)], name="FindAndCentre")
    return Sequence([TakeOff(name="TakeOff", altitude=altitude),
                     land_or_return(RetryUntilSuccessful(centre, name="RetryCentre", num_attempts=3),
                                    name="CentreAndLand")], name="CentreOnMarker")


def forward_search(distance: float = 3.0, altitude: float = 1.0) -> Behaviour:
    """Paper experiment 2: forward search, hover above the marker, land there (with a low
    battery, or a failed search, fly back to the take-off point and land there)."""
    return Sequence([TakeOff(name="TakeOff", altitude=altitude),
                     land_or_return(find_and_centre(pattern_node("forward", distance=distance)),
                                    name="SearchAndLandThere")], name="ForwardSearch")


# cosearch's own forward-return-land (measured in docs/RESULTS.md):
# - the search leg at 5x the paper's command (an imagined marker 500 px out, 0.25: 1.15 m/s
#   steady, ~0.95 m/s when the marker enters the top of the view 0.42 m ahead at 1.35 m),
#   slow enough to stop over the marker from its first sighting (0.2 s of latency plus
#   braking at ~2 m/s^2) instead of overshooting it out of view; at that speed the 0.2 m
#   marker stays in view ~0.6 s, 18 frames at 30 fps, with 1 cm of motion blur;
# - centred over the target (50 px, 3 frames), no hover;
# - the way home on odometry at the controller's full command (1000 px out: the improved
#   PID with its 0.5 saturation, braking on the navdata velocity) until the pad is seen;
# - centring on the pad and landing as every tree does (LANDING_*).
FAST_SEARCH_OFFSET_PX = 500.0
FAST_HOME_OFFSET_PX = 1000.0


def forward_return_land(distance: float = 3.0, altitude: float = 1.0) -> Behaviour:
    """Paper experiment 3, cosearch's way: a fast forward search, centre over the target,
    return home on visual odometry until the pad is seen, centre on it tightly, land."""
    leg = FlyLeg(name="ForwardLeg", direction="forward", distance=distance, offset_px=FAST_SEARCH_OFFSET_PX)
    return Sequence([TakeOff(name="TakeOff", altitude=altitude),
                     ForceSuccess(while_battery_ok(find_and_centre(leg, hover_s=0.0)), name="SearchOnce"),
                     return_home_and_land(offset_px=FAST_HOME_OFFSET_PX)],
                    name="ForwardReturnLand")


def square_search(side: float = 2.0, place: str = "office") -> Behaviour:
    return cobot_search(place, "square", side=side)


def lawnmower_search(width: float = 1.6, length: float = 2.4, spacing: float = 0.4,
                     place: str = "office") -> Behaviour:
    return cobot_search(place, "lawnmower", width=width, length=length, spacing=spacing)


def expanding_square_search(step: float = 0.7, legs: int = 10, place: str = "office") -> Behaviour:
    return cobot_search(place, "expanding_square", step=step, legs=legs)


# The paper's protocol, exactly as sections 4 and 6 describe it (flown with configs/paper.yaml).
PAPER_THRESHOLD_PX = 50.0      # "within a threshold of 50 units of pixel distance" (6.2)
PAPER_SEARCH_M = 3.0           # the forward leg; the marker is 2.0 m ahead (6.2, 6.3)


def paper_centre(marker: str) -> Behaviour:
    """Navigation to a marker in the vision frame (4.3.1): toward its centre until it is
    within the 50 px threshold (the first frame inside counts)."""
    return CentreOnMarker(name=f"CentreOn{marker.capitalize()}", marker=marker, threshold_px=PAPER_THRESHOLD_PX,
                          hold_frames=1)


def paper_centre_on_marker(altitude: float = 1.0) -> Behaviour:
    """Paper task 1 (4.3.1, 6.1): take off from the marker (only the take-off drift moves
    it off centre), navigate to its centre, land. No search: the marker is in view."""
    return Sequence([TakeOff(name="TakeOff", altitude=altitude), paper_centre("target"), Land(name="Land")],
                    name="PaperCentreOnMarker")


def paper_forward_search(altitude: float = 1.0) -> Behaviour:
    """Paper task 2 (4.4, 6.2): forward search toward the imagined marker (320, 80) until
    the marker is seen, navigate to it until within 50 px, hover above it, land."""
    return Sequence([TakeOff(name="TakeOff", altitude=altitude),
                     until_found("target", FlyLeg(name="ForwardLeg", direction="forward", distance=PAPER_SEARCH_M)),
                     paper_centre("target"),
                     Hover(name="HoverOverTarget", duration=HOVER_OVER_TARGET_S, marker="target"),
                     Land(name="Land")], name="PaperForwardSearch")


def paper_forward_return_land(altitude: float = 1.0) -> Behaviour:
    """Paper task 3 (4.5, 6.3): forward search; "after detecting the marker" reverse the
    trajectory of imagined target points until home is seen ("equivalent to the forward
    search problem where home is another distinctively colored marker", so a reversed
    trajectory that ends short of home goes on searching backward); navigate to the home
    marker's centre (50 px) and land on it."""
    way_back = Sequence([ReverseTrajectory(name="ReverseImaginedTrajectory", include="legs"),
                         FlyLeg(name="BackwardSearch", direction="back", distance=PAPER_SEARCH_M)],
                        name="SearchBackward")
    return Sequence([TakeOff(name="TakeOff", altitude=altitude),
                     until_found("target", FlyLeg(name="ForwardLeg", direction="forward", distance=PAPER_SEARCH_M)),
                     until_found("home", way_back, name="ReverseUntilHome"),
                     paper_centre("home"),
                     Land(name="Land")], name="PaperForwardReturnLand")
def scripted_search(pattern: str = "legs", place: str = "office") -> Behaviour:
    """The joint search as a Groot2 user writes it with BT.CPP's scripting: a Script sets
    `pattern`, Switch3 runs that search (square, lawnmower, or `legs`: a LoopString over
    the leg directions forward;left;back;right, one 2 m FlyLeg each (the square pattern
    written out), counted in `legs_flown`
    by a post-condition; an expanding square for any other value) until the target is in
    view, then the usual centre, hover, return and landing."""
    leg = FlyLeg(name="FlyLeg", direction="{direction}", distance=2.0)
    attach_conditions(leg, {"_onSuccess": "legs_flown += 1"})
    legs = LoopString(leg, name="LegsAround", queue="forward;left;back;right", value="{direction}")
    choose = Switch3([FollowPattern(name="SquarePattern", pattern="square", side=2.0),
                      FollowPattern(name="LawnmowerPattern", pattern="lawnmower", width=1.6, length=2.4, spacing=0.4),
                      legs,
                      FollowPattern(name="ExpandingSquarePattern", pattern="expanding_square", step=0.7, legs=10)],
                     name="PatternByName", variable="{pattern}", case_1="square", case_2="lawnmower", case_3="legs")
    return Sequence([ScriptNode(name="ChoosePattern", code=f"pattern := '{pattern}'; legs_flown := 0"),
                     CoBotNavigate(name="DriveToSearchArea", goal=place),
                     TakeOff(name="TakeOff", altitude=1.0),
                     ForceSuccess(while_battery_ok(find_and_centre(choose)), name="SearchOnce"),
                     return_home_and_land()], name="ScriptedSearch")


# The object search flies each area's coverage plan (PlanCoverage) at 1 m, rows 10 %
# overlapped, at a 150 px imagined offset (0.35 m/s).
SEARCH_ALTITUDE_M = 1.0
COVERAGE = {"altitude": SEARCH_ALTITUDE_M, "overlap": 0.1, "offset_px": 150.0}
CHARGE_TO_PCT = 95.0
# Flights an area may take: one per battery its plan needs, plus those cut short (a low
# battery, gaps the odometry's drift left) flown again over the floor still unseen.
FLIGHTS_PER_AREA = 4


def anchor_on_pad(home: str = "home") -> Behaviour:
    """Anchor the flight on the map through the pad; when a drifting climb took the pad out
    of view, look for it (the home search's expanding square, on odometry) and anchor on
    it then, or, not found, on the CoBot's pose."""
    look = ForceSuccess(until_found(home, FollowPattern(name="LookForPad", **HOME_SEARCH), name="SearchForPad"),
                        name="LookForPadOnce")
    return Fallback([AnchorOnPad(name="AnchorOnPad", marker=home, unseen="fail"),
                     Sequence([look, AnchorOnPad(name="AnchorOnPadOrCoBot", marker=home)], name="FindPadThenAnchor")],
                    name="AnchorOnMap")


def search_area(dock: str = "dock") -> Behaviour:
    """One area of the object search (the SearchArea subtree; port area), flight after
    flight until its floor is seen or the target found: plan the rows not yet seen
    (PlanCoverage: as many as a full battery flies), charge on the dock first when the
    battery cannot fly them, drive to the area's stop, take off, anchor the odometry on
    the pad, fly the plan until the target is centred and located, fly home and land.
    No flight starts when the mission's time is nearly up (TimeOk), and a flight is
    halted for it as for a low battery. Always SUCCESS (ForceSuccess): an area left short
    of its coverage is reported (result.json's coverage), and the search goes on to the
    next area."""
    recharge = Sequence([CoBotNavigate(name="DriveToDock", goal=dock),
                         ChargeBattery(name="ChargeBattery", to_pct=CHARGE_TO_PCT)], name="Recharge")
    search = find_and_centre(FlyCoverage(name="FlyCoveragePlan", points="{points}", offset_px=COVERAGE["offset_px"]),
                            area="{area}")
    flight = Sequence([TimeOk(name="TimeForAFlight"),
                       BeginArea(name="BeginArea", area="{area}"),
                       PlanCoverage(name="PlanFlight", area="{area}", stop="{stop}", points="{points}",
                                    flight_s="{flight_s}", rows="{rows}", **COVERAGE),
                       Fallback([BatteryFor(name="BatteryForFlight", seconds="{flight_s}"), recharge],
                                name="EnoughBattery"),
                       CoBotNavigate(name="DriveToArea", goal="{stop}"),
                       TakeOff(name="TakeOff", altitude=SEARCH_ALTITUDE_M),
                       anchor_on_pad(),
                       ForceSuccess(ReactiveSequence([BatteryOk(name="BatteryOk"), TimeOk(name="TimeOk"), search],
                                                     name="SearchWhileBatteryAndTimeOk"), name="SearchOnce"),
                       return_home_and_land(),
                       CloseLoopOnPad(name="CorrectForDrift", marker="target"),
                       EndArea(name="EndArea", marker="target"),
                       Fallback([MarkerCentred(name="TargetCentred", marker="target"),
                                 AreaCovered(name="FloorSeen", area="{area}")], name="AreaDone")],
                      name="FlyOverArea")
    return ForceSuccess(RetryUntilSuccessful(flight, name="FlyUntilCovered", num_attempts=FLIGHTS_PER_AREA),
                        name="SearchOneArea")


def object_search(areas: tuple[str, ...] = ()) -> Behaviour:
    """The object-search service: SearchAreas lists the building map's areas (all of
    them, in the order the CoBot reaches them; or `areas`, in that order) into {areas}; a
    LoopString pops them into {area} and runs the SearchArea subtree for each; after an
    area the loop goes on while the target is not centred (Inverter) and stops, failing,
    once it is, so the Fallback's TargetFound decides: SUCCESS found, FAILURE when every
    area was searched without it (if_empty FAILURE): the result is `not found` when every
    area's floor was seen, `incomplete` otherwise, naming the areas left short."""
    per_area = Sequence([SubTree("SearchArea", search_area(), name="SearchThisArea", area="{area}"),
                         Inverter(MarkerCentred(name="TargetCentredHere", marker="target"), name="NotFoundYet")],
                        name="SearchNextArea")
    which = (SearchAreas(name="AreasToSearch", only=";".join(areas), order="listed", areas="{areas}") if areas
             else SearchAreas(name="AreasToSearch", areas="{areas}"))
    loop = LoopString(per_area, name="EachArea", queue="{areas}", value="{area}", if_empty="FAILURE")
    return Fallback([Sequence([which, loop], name="SearchEveryArea"),
                     MarkerCentred(name="TargetFound", marker="target")], name="ObjectSearch")


# The bundled trees: file name -> builder (mission/trees/NAME.xml == export of the builder).
BUNDLED: dict[str, Callable[[], Behaviour]] = {
    "cobot_search": cobot_search,
    "centre_on_marker": centre_on_marker,
    "forward_search": forward_search,
    "forward_return_land": forward_return_land,
    "square_search": square_search,
    "lawnmower_search": lawnmower_search,
    "expanding_square_search": expanding_square_search,
    "paper_centre_on_marker": paper_centre_on_marker,
    "paper_forward_search": paper_forward_search,
    "paper_forward_return_land": paper_forward_return_land,
    "scripted_search": scripted_search,
    "object_search": object_search,
}
