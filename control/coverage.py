"""Coverage planning: the boustrophedon path that lets the bottom camera see the whole free
floor of a room, planned on the building map from the camera's footprint.

The room is a polygon of the map (metres), minus keep-out parts the camera cannot see
(under a table). The drone takes off from the CoBot's stop, heading the stop's way, and
does not yaw: the rows run along that heading, so each row sweeps the footprint's full
width across the image (0.91 m at 1 m for the AR.Drone 2.0, where the image's height
sees 0.51 m). Rows are spaced by the sweep width times (1 - overlap), the overlap
absorbing the odometry's drift; each row is flown over exactly the stretch of floor its
strip holds, so no leg leaves the room. A plan's length against `lower_bound_m` (free
area / sweep width, the shortest path any planner could fly) is its efficiency.

`split_flights` cuts the rows into flights one battery can fly, out from the stop and
straight back. Everything here is geometry on numpy arrays and shapely polygons, with
no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon, box
from shapely.ops import unary_union

Point = tuple[float, float]


@dataclass(frozen=True)
class Footprint:
    """Where on the floor, relative to the drone (forward, left metres), an object is seen
    whole: the camera's footprint shrunk by the object's half size."""

    forward_min: float
    forward_max: float
    left_min: float
    left_max: float

    @property
    def width_m(self) -> float:
        """Across the flight direction: what one row sweeps."""
        return self.left_max - self.left_min

    @property
    def length_m(self) -> float:
        return self.forward_max - self.forward_min

    @classmethod
    def of_camera(cls, width_px: int, height_px: int, fx: float, fy: float, cx: float, cy: float,
                  altitude_m: float, object_size_m: float = 0.0) -> "Footprint":
        """The pinhole camera's floor footprint at `altitude_m` (image up = forward, left =
        left, as MissionContext.metres_from_pixel), shrunk by half the object's size on
        every side so that an object inside it is wholly in the frame."""
        half = object_size_m / 2
        return cls(forward_min=(cy - height_px) * altitude_m / fy + half, forward_max=cy * altitude_m / fy - half,
                   left_min=(cx - width_px) * altitude_m / fx + half, left_max=cx * altitude_m / fx - half)

    def corners(self) -> np.ndarray:
        """(4, 2) corners (forward, left), in order around the rectangle."""
        return np.array([(self.forward_max, self.left_max), (self.forward_max, self.left_min),
                         (self.forward_min, self.left_min), (self.forward_min, self.left_max)])


@dataclass(frozen=True)
class Row:
    """One row of a plan: flown from `start` to `end` (map metres); `strip` is the free
    floor it shows the camera (map polygon vertices)."""

    start: Point
    end: Point
    strip: tuple[Point, ...]

    @property
    def length_m(self) -> float:
        return math.dist(self.start, self.end)


@dataclass(frozen=True)
class CoveragePlan:
    """The rows covering one area from one stop, in flying order (boustrophedon)."""

    stop: Point
    heading_rad: float
    rows: tuple[Row, ...]
    free_area_m2: float
    sweep_width_m: float
    spacing_m: float

    @property
    def path(self) -> tuple[Point, ...]:
        """The vertices flown: the stop, each row's start and end, back at the stop."""
        points = [self.stop]
        for row in self.rows:
            points += [row.start, row.end]
        return tuple(points + [self.stop])

    @property
    def search_length_m(self) -> float:
        """The path from the first row's start to the last row's end."""
        pts = self.path[1:-1]
        return float(sum(math.dist(a, b) for a, b in zip(pts, pts[1:])))

    @property
    def length_m(self) -> float:
        """The whole flight: out from the stop, the rows, straight back."""
        pts = self.path
        return float(sum(math.dist(a, b) for a, b in zip(pts, pts[1:])))

    @property
    def lower_bound_m(self) -> float:
        """Free area / sweep width: no path with this footprint covers the floor in less."""
        return self.free_area_m2 / self.sweep_width_m


def rectangle(min_xy: Point, max_xy: Point) -> tuple[Point, ...]:
    """The four corners of an axis-aligned rectangle, counter-clockwise from its minimum."""
    (x0, y0), (x1, y1) = min_xy, max_xy
    return ((x0, y0), (x1, y0), (x1, y1), (x0, y1))


class PlanError(ValueError):
    """The area cannot be covered as drawn (narrower than the footprint, nothing free)."""


def free_floor(outline: Sequence[Point], keep_outs: Sequence[Sequence[Point]] = ()) -> Polygon:
    """The floor the camera can see: the room's outline minus its keep-out parts."""
    room = Polygon(outline)
    if keep_outs:
        room = room.difference(unary_union([Polygon(k) for k in keep_outs]))
    return room


def _to_frame(points: np.ndarray, origin: Point, heading: float) -> np.ndarray:
    """Map points into the stop's frame (forward along `heading`, left)."""
    c, s = math.cos(heading), math.sin(heading)
    d = points - np.asarray(origin)
    return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])


def _to_map(forward: float, left: float, origin: Point, heading: float) -> Point:
    c, s = math.cos(heading), math.sin(heading)
    return (round(origin[0] + c * forward - s * left, 6), round(origin[1] + s * forward + c * left, 6))


def _rotated(geometry, origin: Point, heading: float):
    """A shapely geometry in the stop's frame."""
    return shapely.transform(geometry, lambda xy: _to_frame(xy, origin, heading))


def plan_coverage(outline: Sequence[Point], stop: Point, heading_rad: float, footprint: Footprint,
                  overlap: float = 0.2, keep_outs: Sequence[Sequence[Point]] = ()) -> CoveragePlan:
    """The boustrophedon covering the free floor of `outline` from `stop`.

    Rows run along `heading_rad`; there are as many as it takes for strips `spacing` =
    sweep width x (1 - overlap) apart to span the room across, evenly spread, the first
    and last a half sweep inside the walls. A strip split by a keep-out becomes two rows.
    Each row flies the stretch that shows its strip's floor from end to end. The rows
    alternate direction, from whichever side makes the flight out and back shorter; a room no wider than one
    sweep is one row down its middle. PlanError when the free floor is empty."""
    if not 0.0 <= overlap < 0.9:
        raise PlanError(f"overlap must be in [0, 0.9), got {overlap:g}")
    width = footprint.width_m
    if width <= 0 or footprint.length_m <= 0:
        raise PlanError("the camera footprint is empty at this altitude for this object size")
    free = free_floor(outline, keep_outs)
    if free.is_empty or free.area <= 1e-6:
        raise PlanError("the keep-out parts cover the whole area")
    local = _rotated(free, stop, heading_rad)
    f_lo, l_lo, f_hi, l_hi = local.bounds
    across = l_hi - l_lo
    spacing = width * (1.0 - overlap)
    count = 1 if across <= width else 1 + math.ceil((across - width) / spacing - 1e-9)
    if count == 1:
        laterals = [(l_lo + l_hi) / 2]
    else:
        first, last = l_lo + width / 2, l_hi - width / 2
        laterals = [first + (last - first) * k / (count - 1) for k in range(count)]
    # Either end may be the first row: keep the order whose flight out and back is shorter.
    best: tuple[Row, ...] | None = None
    for order in (laterals, laterals[::-1]):
        rows = _rows(local, order, footprint, stop, heading_rad, f_lo, f_hi)
        if best is None or flight_length(stop, rows) < flight_length(stop, best) - 1e-9:
            best = rows
    return CoveragePlan(stop=(float(stop[0]), float(stop[1])), heading_rad=heading_rad, rows=best,
                        free_area_m2=float(free.area), sweep_width_m=width, spacing_m=spacing)


def _rows(local, laterals: list[float], footprint: Footprint, stop: Point, heading_rad: float,
          f_lo: float, f_hi: float) -> tuple[Row, ...]:
    """The rows at these laterals (stop frame), in this order, alternating direction."""
    rows: list[Row] = []
    forward_first = True
    for lateral in laterals:
        strip = local.intersection(box(f_lo - 1, lateral + footprint.left_min, f_hi + 1, lateral + footprint.left_max))
        pieces = sorted(_polygons(strip), key=lambda p: p.bounds[0])
        if not forward_first:
            pieces.reverse()
        for piece in pieces:
            lo, _, hi, _ = piece.bounds
            # Fly where the footprint's back edge sees `lo` and its front edge sees `hi`.
            a, b = lo - footprint.forward_min, hi - footprint.forward_max
            if a > b:
                a = b = (lo + hi) / 2 - (footprint.forward_min + footprint.forward_max) / 2
            if not forward_first:
                a, b = b, a
            strip_map = shapely.transform(piece, lambda xy: _from_frame(xy, stop, heading_rad))
            rows.append(Row(_to_map(a, lateral, stop, heading_rad), _to_map(b, lateral, stop, heading_rad),
                            tuple((round(x, 6), round(y, 6)) for x, y in strip_map.exterior.coords[:-1])))
        forward_first = not forward_first
    return tuple(rows)


def _from_frame(points: np.ndarray, origin: Point, heading: float) -> np.ndarray:
    c, s = math.cos(heading), math.sin(heading)
    return np.column_stack([origin[0] + c * points[:, 0] - s * points[:, 1],
                            origin[1] + s * points[:, 0] + c * points[:, 1]])


def _polygons(geometry) -> list[Polygon]:
    """The polygons of an intersection's result (a strip cut by a keep-out is several)."""
    if geometry.is_empty:
        return []
    if isinstance(geometry, Polygon):
        return [geometry] if geometry.area > 1e-6 else []
    return [g for g in getattr(geometry, "geoms", []) if isinstance(g, Polygon) and g.area > 1e-6]


def flight_length(stop: Point, rows: Sequence[Row]) -> float:
    """Out from the stop, along the rows in order, straight back (metres)."""
    points = [stop] + [p for row in rows for p in (row.start, row.end)] + [stop]
    return float(sum(math.dist(a, b) for a, b in zip(points, points[1:])))


def split_flights(plan: CoveragePlan, budget_m: float, rows: Sequence[Row] | None = None) -> list[tuple[Row, ...]]:
    """The plan's rows (or the given subset, in order) cut into consecutive flights of at
    most `budget_m` each, out from the stop and back. A row longer than a whole flight
    still gets a flight of its own (its cost is reported by the caller)."""
    flights: list[tuple[Row, ...]] = []
    current: list[Row] = []
    for row in plan.rows if rows is None else rows:
        if current and flight_length(plan.stop, current + [row]) > budget_m:
            flights.append(tuple(current))
            current = []
        current.append(row)
    if current:
        flights.append(tuple(current))
    return flights


def narrowest_width(outline: Sequence[Point]) -> float:
    """The short side of the room's minimum rotated rectangle (m): a room narrower than a
    footprint cannot be flown inside its walls."""
    rect = Polygon(outline).minimum_rotated_rectangle
    xy = np.asarray(rect.exterior.coords)
    sides = np.hypot(*np.diff(xy, axis=0).T)
    return float(sides.min())


def inside(polygon: Sequence[Point], x: float, y: float) -> bool:
    """Is the map point (x, y) in the polygon (its boundary included)?"""
    return Polygon(polygon).covers(shapely.Point(x, y))


def line_inside(a: Point, b: Point, outline: Sequence[Point], tolerance_m: float = 0.05) -> bool:
    """Does the straight flight a -> b stay inside the room (within `tolerance_m`)?"""
    return Polygon(outline).buffer(tolerance_m).covers(LineString([a, b]))
