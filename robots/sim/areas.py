"""A world's search areas: the rooms as the user draws them, read and checked.

An area is a rectangle (`min`, `max`) or a polygon (`polygon: [[x, y], ...]`), with
optional `keep_out` parts (rectangles or polygons) the camera cannot see, and the
place or places (`place`, `places`) where the CoBot stops to serve it, at its door.
Every mistake is one sentence naming the file and the field: a polygon that crosses
itself or leaves the floor, two areas that overlap, a keep-out that covers the whole
area, a stop the CoBot cannot reach along the corridors or that is not at the area.
"""

from __future__ import annotations

from collections import deque

from shapely.geometry import Point as ShapelyPoint
from shapely.geometry import Polygon
from shapely.ops import unary_union

from robots.schema import Fields
from robots.sim.world import Area, Floor, Place

# A stop serves an area from its door: at most this far from the area's outline (m).
STOP_REACH_M = 1.0
# Overlaps smaller than this are shared walls drawn twice, not two rooms on one floor (m^2).
OVERLAP_TOLERANCE_M2 = 1e-3


def parse_areas(top: Fields, source: str, floor: Floor, places: dict[str, Place],
                corridors: tuple[tuple[str, str], ...], start: str) -> tuple[Area, ...]:
    """The `areas:` list of a world, checked against the floor, the places and the CoBot's
    corridors from its start."""
    areas: list[Area] = []
    shapes: list[Polygon] = []
    reachable = _reachable(start, corridors)
    for i, raw in enumerate(top.items("areas", [])):
        af = Fields(raw, source, f"areas[{i}]")
        name = af.string("name")
        if any(a.name == name for a in areas):
            raise af.error(f"area {name!r} is defined twice", "name")
        outline = _shape(af, floor, "the area")
        stops = _stops(af, name, places)
        room = Polygon(outline)
        keep_outs = []
        for k, raw_part in enumerate(af.items("keep_out", [])):
            kf = Fields(raw_part, source, af.where("keep_out") + f"[{k}]")
            keep_outs.append(_shape(kf, floor, "the keep-out part"))
            kf.reject_unknown()
        if keep_outs and room.difference(unary_union([Polygon(k) for k in keep_outs])).area <= 1e-6:
            raise af.error(f"the keep-out parts cover the whole of area {name!r}: nothing is left to search",
                           "keep_out")
        for place in stops:
            p = places[place]
            gap = room.exterior.distance(ShapelyPoint(p.x, p.y)) if not room.covers(ShapelyPoint(p.x, p.y)) else 0.0
            if gap > STOP_REACH_M:
                raise af.error(f"the CoBot's stop {place!r} at ({p.x:g}, {p.y:g}) is {gap:.2f} m from area {name!r}; "
                               f"a stop is at the area's door, within {STOP_REACH_M:g} m of it", _stop_key(af))
            if corridors and place != start and place not in reachable:
                raise af.error(f"the CoBot cannot reach stop {place!r} of area {name!r}: no corridor path from "
                               f"its start {start!r}", _stop_key(af))
        for j, other in enumerate(shapes):
            shared = room.intersection(other).area
            if shared > OVERLAP_TOLERANCE_M2:
                raise af.error(f"area {name!r} overlaps areas[{j}] ({areas[j].name!r}) by {shared:.2f} m^2; "
                               "an object must lie in one area", "polygon" if af.has("polygon") else "min")
        xs, ys = [p[0] for p in outline], [p[1] for p in outline]
        areas.append(Area(name, stops[0], (min(xs), min(ys)), (max(xs), max(ys)), outline=outline,
                          keep_outs=tuple(keep_outs), places=stops))
        shapes.append(room)
        af.reject_unknown()
    return tuple(areas)


def _shape(f: Fields, floor: Floor, what: str) -> tuple[tuple[float, float], ...]:
    """A rectangle (min, max) or polygon of the floor, as its vertices counter-clockwise."""
    if f.has("polygon") and (f.has("min") or f.has("max")):
        raise f.error(f"give {what} either min and max (a rectangle) or polygon, not both", "polygon")
    if f.has("polygon"):
        raw = f.items("polygon")
        if len(raw) < 3:
            raise f.error(f"a polygon needs at least 3 vertices, got {len(raw)}", "polygon")
        points = tuple(Fields({"v": v}, f.source, f.where("polygon") + f"[{i}]").numbers("v", 2)
                       for i, v in enumerate(raw))
        for i, (x, y) in enumerate(points):
            if not floor.contains(x, y):
                raise f.error(f"vertex ({x:g}, {y:g}) is off the floor (0..{floor.size[0]:g}, "
                              f"0..{floor.size[1]:g})", f"polygon[{i}]")
        shape = Polygon(points)
        if not shape.is_valid or shape.area <= 1e-6:
            raise f.error("the polygon crosses itself or encloses no floor; list its vertices in order "
                          "around it", "polygon")
        if not shape.exterior.is_ccw:
            points = points[::-1]
        return points
    lo_xy = f.numbers("min", 2, lo=0.0)
    hi_xy = f.numbers("max", 2)
    if not (lo_xy[0] < hi_xy[0] <= floor.size[0] and lo_xy[1] < hi_xy[1] <= floor.size[1]):
        raise f.error(f"expected min < max on both axes, on the floor (0..{floor.size[0]:g}, "
                      f"0..{floor.size[1]:g}), got min {list(lo_xy)} max {list(hi_xy)}")
    (x0, y0), (x1, y1) = lo_xy, hi_xy
    return ((x0, y0), (x1, y0), (x1, y1), (x0, y1))


def _stops(f: Fields, name: str, places: dict[str, Place]) -> tuple[str, ...]:
    """The area's stop places: `places` (a list), or `place` (default: the area's name)."""
    if f.has("places") and f.has("place"):
        raise f.error("give either place or places, not both", "places")
    if f.has("places"):
        raw = f.items("places")
        if not raw or not all(isinstance(p, str) for p in raw):
            raise f.error(f"expected a non-empty list of place names, got {raw!r}", "places")
        stops = tuple(raw)
    else:
        stops = (f.string("place", name),)
    for place in stops:
        if place not in places:
            raise f.error(f"unknown place {place!r} (places are: {', '.join(places)})", _stop_key(f))
        if places[place].heading is None:
            raise f.error(f"the CoBot's stop {place!r} has no heading_deg: the drone's rows are laid out "
                          "along it", _stop_key(f))
    return stops


def _stop_key(f: Fields) -> str:
    return "places" if f.has("places") else "place"


def _reachable(start: str, corridors: tuple[tuple[str, str], ...]) -> set[str]:
    graph: dict[str, list[str]] = {}
    for a, b in corridors:
        graph.setdefault(a, []).append(b)
        graph.setdefault(b, []).append(a)
    seen, queue = {start}, deque([start])
    while queue:
        for nxt in graph.get(queue.popleft(), []):
            if nxt not in seen:
                seen.add(nxt)
                queue.append(nxt)
    return seen
