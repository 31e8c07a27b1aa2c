"""Leaves of the search that covers: which areas to search and in what order, the
coverage plan of one area (control.coverage), flying it on the building map, the battery
it needs, and whether an area's floor has been seen (MissionContext.coverage)."""

from __future__ import annotations

import math

from py_trees.common import Status

from behaviours.areas import unknown_area
from behaviours.base import Port
from behaviours.charging import FLIGHT_ALLOWANCE_S, battery_covers
from behaviours.context import MapArea, MissionContext
from behaviours.mission_leaf import MissionLeaf
from behaviours.search import _ImaginedFlight
from control import waypoint_legs
from control.coverage import CoveragePlan, Footprint, PlanError, Row, flight_length, plan_coverage, split_flights

# Every row end is a stop and a start for the imagined-target flight (braking, settling
# on the new direction): fitted to the simulator's AR.Drone, seconds per waypoint.
TURN_ALLOWANCE_S = 1.5


def split_names(text: str) -> list[str]:
    """Area names from a port: 'a;b;c' or 'a,b,c' (blanks ignored)."""
    return [n.strip() for n in text.replace(",", ";").split(";") if n.strip()]


def route_order(areas: list[MapArea], start: tuple[float, float]) -> list[MapArea]:
    """The areas in the order the CoBot reaches them: nearest stop first from `start`,
    then nearest from there (map distance; ties keep the map's order)."""
    left, order, here = list(areas), [], start
    while left:
        nearest = min(left, key=lambda a: math.dist(here, a.stop_xy))
        order.append(nearest)
        left.remove(nearest)
        here = nearest.stop_xy
    return order


def best_plan(area: MapArea, footprint: Footprint, overlap: float) -> tuple[str, CoveragePlan]:
    """(stop place, plan): the area's shortest coverage plan over the stops it has
    (PlanError when the area cannot be covered)."""
    best: tuple[str, CoveragePlan] | None = None
    for stop in area.all_stops:
        if stop.heading is None:
            continue
        plan = plan_coverage(area.polygon, stop.xy, stop.heading, footprint, overlap, area.keep_outs)
        if best is None or plan.length_m < best[1].length_m - 1e-9:
            best = (stop.place, plan)
    if best is None:
        raise PlanError(f"area {area.name!r} has no stop with a heading to lay its rows along")
    return best


def flight_seconds(stop: tuple[float, float], rows: tuple[Row, ...] | list[Row], speed: float) -> float:
    """Planned seconds of one coverage flight: out, the rows, straight back at the legs'
    steady speed (m/s), a turn allowance per waypoint, and the take-off/pad/landing allowance."""
    return flight_length(stop, list(rows)) / speed + TURN_ALLOWANCE_S * (2 * len(rows) + 1) + FLIGHT_ALLOWANCE_S


def battery_flights(plan: CoveragePlan, rows: list[Row] | tuple[Row, ...], full_s: float | None,
                    reserve_pct: float, speed: float) -> list[tuple[Row, ...]]:
    """The rows cut into flights one full battery flies out and back, keeping the reserve
    (one flight when the profile gives no battery time)."""
    if full_s is None:
        return [tuple(rows)]
    spare_s = full_s * (100.0 - reserve_pct) / 100.0 - FLIGHT_ALLOWANCE_S
    # Metres one battery flies, less a fifth for the turns between rows.
    return split_flights(plan, max(spare_s * speed * 0.8, 0.0), list(rows))


def unseen_rows(context: MissionContext, area: str, plan: CoveragePlan) -> list[Row]:
    """The plan's rows whose strip is not yet seen to the coverage target (all of them
    before the first flight; the least seen one when the area is short of the target
    although every strip reached it)."""
    grid = context.coverage.get(area)
    if grid is None:
        return list(plan.rows)
    target = context.coverage_target_pct / 100.0
    rows = [row for row in plan.rows if grid.fraction_in(row.strip) < target]
    if not rows and grid.fraction() < target and plan.rows:
        rows = [min(plan.rows, key=lambda r: grid.fraction_in(r.strip))]
    return rows


class SearchAreas(MissionLeaf):
    """Which areas the search visits, in what order.

    Ports: only (the areas to search, 'a;b;c'; default: every area of the building map);
    order (route: the order the CoBot reaches them, nearest first from where it is; or
    listed: as `only`, or the map, lists them); output areas ('a;b;c', for LoopString's
    queue). Reads the mission's map areas and @cobot_status. SUCCESS once written; FAILURE
    when `only` names an area the map does not have, or there is no area at all."""

    FLIGHT_AFTER = "unchanged"

    PORTS = (Port("only", str, "", "the areas to search, 'a;b;c' (default: all of the map's)"),
             Port("order", str, "route", "route (nearest first, as the CoBot reaches them) or listed"),
             Port("areas", str, direction="output", description="the areas in visiting order, 'a;b;c'"))

    def update(self) -> Status:
        names = split_names(self.port("only")) or list(self.context.map_areas)
        unknown = [n for n in names if n not in self.context.map_areas]
        if unknown or not names:
            return self._fail(unknown_area(self.context, unknown[0]) if unknown
                              else "the building map has no search areas")
        order = self.port("order")
        if order not in ("route", "listed"):
            return self._fail(f"port 'order' expects route or listed, got {order!r}")
        areas = [self.context.map_areas[n] for n in dict.fromkeys(names)]
        if order == "route":
            pose = self.cobot_status.pose
            areas = route_order(areas, (pose.x, pose.y))
        self.set_output("areas", ";".join(a.name for a in areas))
        self.feedback_message = "searching " + ", ".join(a.name for a in areas)
        return Status.SUCCESS

    def _fail(self, message: str) -> Status:
        self.feedback_message = message
        self.log(message, "error")
        return Status.FAILURE


class PlanCoverage(MissionLeaf):
    """Plan the next coverage flight of an area (control.coverage).

    Ports: area; altitude (m, the flight's: sets the camera footprint with the profile's
    intrinsics); overlap (share of the sweep width rows overlap by, for the odometry's
    drift); offset_px (the flight's imagined-marker offset, for its speed); outputs stop
    (the CoBot's place to serve the area from: the one of the area's stops with the
    shortest plan), points (the flight's map waypoints, 'x,y; x,y'), flight_s (its planned
    seconds, for BatteryFor) and rows (how many rows it flies). Plans the rows whose floor
    is not yet seen (all before the first flight), as many as one full battery flies out
    and back. SUCCESS once written; FAILURE when the map has no such area or it cannot be
    covered (the map check refuses such maps before flight)."""

    FLIGHT_AFTER = "unchanged"

    PORTS = (Port("area", str, description="search area of the building map"),
             Port("altitude", float, 1.0, "flight altitude (m)", minimum=0.3, maximum=10.0),
             Port("overlap", float, 0.1, "share of the sweep width neighbouring rows overlap by",
                  minimum=0.0, maximum=0.8),
             Port("offset_px", float, 150.0, "the imagined marker's offset the rows are flown at",
                  minimum=1.0, maximum=1000.0),
             Port("stop", str, direction="output", description="the CoBot's place to serve the area from"),
             Port("points", str, direction="output", description="this flight's map waypoints, 'x,y; x,y'"),
             Port("flight_s", float, direction="output", description="this flight's planned seconds"),
             Port("rows", int, direction="output", description="rows this flight flies"))

    def update(self) -> Status:
        name = self.port("area")
        area = self.context.map_areas.get(name)
        if area is None:
            return self._fail(unknown_area(self.context, name))
        try:
            stop, plan = best_plan(area, self.context.footprint(self.port("altitude")), self.port("overlap"))
        except PlanError as exc:
            return self._fail(f"area {name!r}: {exc}")
        offset = self.port("offset_px")
        self.context.search_altitude_m = self.port("altitude")
        rows = unseen_rows(self.context, name, plan)
        flight = self._first_flight(plan, rows, offset)
        points = [p for row in flight for p in (row.start, row.end)]
        self.set_output("stop", stop)
        self.set_output("points", "; ".join(f"{x:.3f},{y:.3f}" for x, y in points))
        seconds = flight_seconds(plan.stop, flight, self.context.speed.speed_for_offset(offset))
        self.set_output("flight_s", round(seconds, 3))
        self.set_output("rows", len(flight))
        more = len(rows) - len(flight)
        self.feedback_message = (f"{name}: {len(flight)} of {len(plan.rows)} rows from {stop!r}, "
                                 f"{flight_length(plan.stop, list(flight)):.1f} m, {seconds:.0f} s"
                                 + (f"; {more} rows left for later flights" if more > 0 else ""))
        self.log(self.feedback_message)
        return Status.SUCCESS

    def plans_coverage(self) -> bool:
        return True

    def _first_flight(self, plan: CoveragePlan, rows: list[Row], offset_px: float) -> tuple[Row, ...]:
        """The first of the flights the rows split into on one full battery."""
        if not rows:
            return ()
        speed = self.context.speed.speed_for_offset(offset_px)
        return battery_flights(plan, rows, self.context.battery_flight_time_s, self.context.battery_reserve_pct,
                               speed)[0]

    def _fail(self, message: str) -> Status:
        self.feedback_message = message
        self.log(message, "error")
        return Status.FAILURE


class FlyCoverage(_ImaginedFlight):
    """Fly a coverage flight's map waypoints (PlanCoverage's points) by moving-target
    navigation on the visual odometry.

    Ports: points ('x,y; x,y' map metres); offset_px (the imagined marker's offset: the
    speed). Reads the flight's map anchor (AnchorOnPad) and the odometry: the waypoints
    are placed in the take-off frame from here and flown as waypoint legs (the first from
    here to the first point). RUNNING while flying, SUCCESS after the last point; FAILURE
    on the ground, without a map anchor or odometry, or for malformed points."""

    PORTS = (Port("points", str, description="map waypoints, 'x,y; x,y'"),
             Port("offset_px", float, 150.0, "the imagined marker's offset from the image centre",
                  minimum=1.0, maximum=1000.0))

    def _leg_frame(self) -> str:
        return "takeoff"        # the points are on the map, placed through the take-off frame

    def initialise(self) -> None:
        self._error: str | None = None
        anchor, here = self.context.map_anchor, self.context.odometry_position
        if anchor is None or here is None:
            self._error = "no map anchor (AnchorOnPad after TakeOff) or no visual odometry"
            return
        try:
            points = parse_points(self.port("points"))
        except ValueError as exc:
            self._error = f"port 'points': {exc}"
            return
        c, s = math.cos(anchor.theta), math.sin(anchor.theta)
        relative = []
        for x, y in points:
            dx, dy = x - anchor.x, y - anchor.y
            fwd = c * dx + s * dy + anchor.odometry[0] - here[0]
            left = -s * dx + c * dy + anchor.odometry[1] - here[1]
            relative.append((fwd, left))
        self._start(waypoint_legs(relative, offset_px=self.port("offset_px")) if relative else [])
        self.log(f"flying {len(points)} coverage waypoints")

    def update(self) -> Status:
        if self._error is not None:
            self.feedback_message = self._error
            return Status.FAILURE
        status = self._fly()
        if status == Status.SUCCESS:
            self.context.end_search(self.now())     # the plan is flown: the way home begins
        return status


def parse_points(text: str) -> list[tuple[float, float]]:
    """'x,y; x,y' -> [(x, y), ...] (ValueError naming the bad item)."""
    points = []
    for item in (t.strip() for t in text.split(";")):
        if not item:
            continue
        parts = item.split(",")
        try:
            x, y = (float(p) for p in parts)
        except ValueError:
            raise ValueError(f"expected 'x,y' pairs separated by ';', got {item!r}") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"expected finite coordinates, got {item!r}")
        points.append((x, y))
    return points


class BatteryFor(MissionLeaf):
    """Can the battery fly `seconds` more and keep the reserve?

    Ports: seconds (a planned flight's, e.g. PlanCoverage's flight_s). Reads @observation
    (navdata's battery) and the profile's full-battery flight time. SUCCESS when the
    battery minus that share stays at or above the reserve (the supervisor's low level),
    FAILURE otherwise (logged: the tree charges first)."""

    KIND = "Condition"
    PORTS = (Port("seconds", float, description="the flight's planned seconds", minimum=0.0),)

    def update(self) -> Status:
        full_s = self.context.battery_flight_time_s
        needed = 0.0 if full_s is None else 100.0 * self.port("seconds") / full_s
        return battery_covers(self, needed, "the flight")


class AreaCovered(MissionLeaf):
    """Has the area's free floor been seen to the coverage target?

    Ports: area. Reads the floor seen on the drone's own pose estimate
    (MissionContext.coverage) and the mission's coverage target (config search.coverage_pct,
    default 98 %). SUCCESS at or above it, FAILURE below (or for an area the map lacks)."""

    KIND = "Condition"
    PORTS = (Port("area", str, description="search area of the building map"),)

    def update(self) -> Status:
        name = self.port("area")
        seen = self.context.coverage_pct(name)
        if seen is None:
            self.feedback_message = f"the building map has no search area {name!r}"
            return Status.FAILURE
        target = self.context.coverage_target_pct
        self.feedback_message = f"{name}: {seen:.1f} % seen (target {target:g} %)"
        return Status.SUCCESS if seen >= target else Status.FAILURE


COVERAGE_LEAVES: tuple[type, ...] = (SearchAreas, PlanCoverage, FlyCoverage, BatteryFor, AreaCovered)
__all__ = ["COVERAGE_LEAVES", "AreaCovered", "BatteryFor", "FlyCoverage", "PlanCoverage", "SearchAreas",
           "battery_flights", "best_plan", "flight_seconds", "route_order", "unseen_rows"]
