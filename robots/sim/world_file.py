"""World files: reading and checking a world's YAML (robots.sim.world is the data).

`load_world` checks every field and raises `ConfigError` with one sentence naming the
file, the field and what was expected: the floor, the building map, the markers, the
CoBot and its pad, the search areas (robots.sim.areas) and the faults (robots.sim.faults).
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2

from robots.schema import ConfigError, Fields, load_yaml
from robots.sim.areas import parse_areas
from robots.sim.faults import parse_world_faults
from robots.sim.world import (ARUCO_DICTIONARIES, MARKER_KINDS, MARKER_PAINT, MARKER_SHAPES, OBJECT_PAINT, TEXTURES,
                              CoBotSpec, Distractor, Floor, Marker, Pad, Place, Region, World)

__all__ = ["load_world", "parse_world"]


def load_world(path: str | Path) -> World:
    """Read and check one world YAML file."""
    return parse_world(load_yaml(path), str(path))


def parse_world(data: object, source: str) -> World:
    """A World from a world file's parsed YAML, every field checked (ConfigError: one
    sentence naming `source`, the field and what was expected)."""
    top = Fields(data, source)
    name = top.string("name")
    description = top.string("description", "")
    floor = _floor(top.sub("floor"), source)
    places = _places(top, floor)
    corridors = _corridors(top, source, places)
    markers = _markers(top, source, floor)
    distractors = _distractors(top, source, floor)
    cobot = _cobot(top.sub("cobot"), places)
    areas = parse_areas(top, source, floor, places, corridors, cobot.start)
    faults = parse_world_faults(top.items("faults", []), source, [m.name for m in markers])
    top.reject_unknown()
    return World(name=name, source=source, floor=floor, places=places, corridors=corridors,
                 markers=markers, distractors=distractors, cobot=cobot,
                 description=description, faults=faults, areas=areas)


def _floor(fl: Fields, source: str) -> Floor:
    size = fl.numbers("size", 2, lo=0.5, hi=200.0)
    texture = fl.string("texture", choices=TEXTURES)
    seed = fl.integer("seed", 0, lo=0, hi=2**32 - 1)
    resolution = fl.number("resolution", 0.003, lo=0.001, hi=0.05)
    if size[0] * size[1] / resolution**2 > 60e6:
        raise fl.error(f"floor of {size[0]:g} x {size[1]:g} m at {resolution:g} m per texel needs "
                       "more than 60 million texels; use a coarser resolution or a smaller floor",
                       "resolution")
    tint = _bgr(fl, "tint") if fl.has("tint") else None
    regions = []
    for i, raw in enumerate(fl.items("regions", [])):
        rf = Fields(raw, source, fl.where("regions") + f"[{i}]")
        lo_xy = rf.numbers("min", 2, lo=0.0)
        hi_xy = rf.numbers("max", 2)
        if not (lo_xy[0] < hi_xy[0] <= size[0] and lo_xy[1] < hi_xy[1] <= size[1]):
            raise rf.error(f"expected min < max on both axes, on the floor (0..{size[0]:g}, 0..{size[1]:g}), "
                           f"got min {list(lo_xy)} max {list(hi_xy)}")
        regions.append(Region(rf.string("texture", choices=TEXTURES), lo_xy, hi_xy))
        rf.reject_unknown()
    fl.reject_unknown()
    return Floor(size=size, texture=texture, seed=seed, resolution_m=resolution, tint=tint, regions=tuple(regions))


def _places(top: Fields, floor: Floor) -> dict[str, Place]:
    """The CoBot's named places, each on the floor, with an optional heading."""
    pf = top.sub("places")
    places: dict[str, Place] = {}
    for place_name in pf.data:
        if not isinstance(place_name, str) or not place_name:
            raise pf.error(f"place names must be non-empty strings, got {place_name!r}")
        p = pf.sub(place_name)
        x, y = p.numbers("position", 2)
        if not floor.contains(x, y):
            raise p.error(f"position ({x:g}, {y:g}) is off the floor (0..{floor.size[0]:g}, 0..{floor.size[1]:g})",
                          "position")
        heading = math.radians(p.number("heading_deg", lo=-360, hi=360)) if p.has("heading_deg") else None
        places[place_name] = Place(place_name, x, y, heading)
        p.reject_unknown()
    if not places:
        raise top.error("expected at least one place", "places")
    return places


def _corridors(top: Fields, source: str, places: dict[str, Place]) -> tuple[tuple[str, str], ...]:
    """The corridors of the building map: pairs of two different known places."""
    corridors = []
    for i, edge in enumerate(top.items("corridors", [])):
        where = f"corridors[{i}]"
        if (not isinstance(edge, list) or len(edge) != 2
                or not all(isinstance(e, str) for e in edge)):
            raise ConfigError(f"{source}: {where}: expected a pair of place names, like [dock, hall]")
        for end in edge:
            if end not in places:
                raise ConfigError(f"{source}: {where}: unknown place {end!r} (places are: "
                                  f"{', '.join(places)})")
        if edge[0] == edge[1]:
            raise ConfigError(f"{source}: {where}: a corridor joins two different places, "
                              f"got {edge[0]!r} twice")
        corridors.append((edge[0], edge[1]))
    return tuple(corridors)


def _markers(top: Fields, source: str, floor: Floor) -> tuple[Marker, ...]:
    markers: list[Marker] = []
    seen_names: set[str] = set()
    for i, raw in enumerate(top.items("markers", [])):
        markers.append(_marker(Fields(raw, source, f"markers[{i}]"), floor))
        if markers[-1].name in seen_names:
            raise ConfigError(f"{source}: markers[{i}].name: marker {markers[-1].name!r} is "
                              "defined twice")
        seen_names.add(markers[-1].name)
    return tuple(markers)


def _distractors(top: Fields, source: str, floor: Floor) -> tuple[Distractor, ...]:
    distractors = []
    for i, raw in enumerate(top.items("distractors", [])):
        df = Fields(raw, source, f"distractors[{i}]")
        shape = df.string("shape", choices=("disc", "rect"))
        colour = _bgr(df, "colour", OBJECT_PAINT)
        if shape == "disc":
            d = df.number("size", lo=0.01, hi=10)
            dsize = (d, d)
        else:
            dsize = df.numbers("size", 2, lo=0.01, hi=10)
        x, y = df.numbers("position", 2)
        if not floor.contains(x, y):
            raise df.error(f"position ({x:g}, {y:g}) is off the floor", "position")
        distractors.append(Distractor(shape, colour, dsize, x, y,
                                      math.radians(df.number("yaw_deg", 0.0, lo=-360, hi=360))))
        df.reject_unknown()
    return tuple(distractors)


def _cobot(cf: Fields, places: dict[str, Place]) -> CoBotSpec:
    """The CoBot: where it starts, how it drives, its deck and the pad on it."""
    start = cf.string("start")
    if start not in places:
        raise cf.error(f"unknown place {start!r} (places are: {', '.join(places)})", "start")
    padf = cf.sub("pad")
    pad_colour = padf.string("colour", choices=tuple(MARKER_PAINT))
    deck = cf.number("deck_diameter", 0.55, lo=0.2, hi=2.0)
    pad = Pad(pad_colour, padf.number("size", 0.3, lo=0.05, hi=2.0))
    padf.reject_unknown()
    if pad.size_m * math.sqrt(2) > deck + 1e-9:
        raise cf.error(f"a pad of {pad.size_m:g} m does not fit on a deck of {deck:g} m "
                       "(the square's diagonal must be <= the deck diameter)", "pad.size")
    cobot = CoBotSpec(start=start, speed_mps=cf.number("speed", 0.75, lo=0.05, hi=3.0),
                      turn_rate_rad_s=cf.number("turn_rate", 1.0, lo=0.05, hi=6.0),
                      deck_height_m=cf.number("deck_height", 0.35, lo=0.0, hi=2.0),
                      deck_diameter_m=deck, pad=pad)
    cf.reject_unknown()
    return cobot


def _marker(mf: Fields, floor: Floor) -> Marker:
    name = mf.string("name")
    kind = mf.string("kind", choices=MARKER_KINDS)
    size = mf.number("size", lo=0.02, hi=5.0)
    x, y = mf.numbers("position", 2)
    half = size / 2
    if not floor.contains(x, y, margin=half):
        raise mf.error(f"marker {name!r} at ({x:g}, {y:g}) with size {size:g} m is off the floor "
                       f"(0..{floor.size[0]:g}, 0..{floor.size[1]:g})", "position")
    yaw = math.radians(mf.number("yaw_deg", 0.0, lo=-360, hi=360))
    if kind == "colour":
        colour = mf.string("colour")
        if colour not in MARKER_PAINT:
            raise mf.error(f"unknown colour {colour!r} (expected one of {', '.join(MARKER_PAINT)})",
                           "colour")
        marker = Marker(name, kind, size, x, y, yaw, colour=colour,
                        shape=mf.string("shape", "disc", choices=MARKER_SHAPES))
    else:
        default_dict = "DICT_APRILTAG_36h11" if kind == "apriltag" else "DICT_4X4_50"
        dictionary = mf.string("dictionary", default_dict, choices=ARUCO_DICTIONARIES)
        if kind == "apriltag" and not dictionary.startswith("DICT_APRILTAG"):
            raise mf.error(f"an apriltag needs an AprilTag dictionary, got {dictionary!r}", "dictionary")
        tag_id = mf.integer("id", lo=0, hi=_dictionary_size(dictionary) - 1)
        marker = Marker(name, kind, size, x, y, yaw, tag_id=tag_id, dictionary=dictionary)
    mf.reject_unknown()
    return marker


def _dictionary_size(name: str) -> int:
    """How many tags a (whitelisted) OpenCV dictionary holds: a larger id cannot be painted."""
    return int(cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name)).bytesList.shape[0])


def _bgr(f: Fields, key: str, names: dict | None = None) -> tuple[int, int, int]:
    value = f.raw(key)
    if isinstance(value, str):
        if names is None or value not in names:
            choices = f"one of {', '.join(names)} or " if names else ""
            raise f.error(f"expected {choices}a [b, g, r] list, got {value!r}", key)
        return names[value]
    triple = f.numbers(key, 3, lo=0, hi=255)
    return tuple(int(round(c)) for c in triple)  # type: ignore[return-value]
