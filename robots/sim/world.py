"""World files: the floor plan a simulated mission flies over.

A world is a YAML file with the floor (size, procedural texture), the CoBot's building map
(named places and corridors between them), markers, distractor objects, the CoBot with
its landing pad and, optionally, the `faults:` it always has (robots.sim.faults).
`load_world` checks every field and raises `ConfigError` with one sentence naming the
file, the field and what was expected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from control.coverage import rectangle
from robots.schema import ConfigError, Fields, load_yaml

TEXTURES = ("carpet", "tiles", "wood")
MARKER_KINDS = ("colour", "aruco", "apriltag")
MARKER_SHAPES = ("disc", "square")

# Paint as the camera sees it under office light (BGR). Detector thresholds live in
# perception/; these are the physical objects.
MARKER_PAINT = {
    "pink": (180, 105, 255),
    "red": (40, 40, 215),
    "orange": (20, 130, 250),
    "yellow": (30, 215, 235),
    "green": (70, 165, 40),
    "blue": (200, 85, 25),
}
OBJECT_PAINT = {
    "white": (235, 235, 235),
    "black": (30, 30, 30),
    "grey": (128, 128, 128),
    "brown": (40, 70, 110),
    "beige": (170, 200, 215),
    "dark_red": (60, 60, 115),   # a dark red book: below the red threshold's saturation
    "olive": (50, 110, 110),
    # A navy chair mat: saturation 70, where blue needs 110. At (85, 62, 52), saturation 99,
    # nominal noise and H.264 made it pass for the pad in 42 of 60 frames (0 of 60 now).
    "navy": (80, 66, 58),
    **MARKER_PAINT,
}
ARUCO_DICTIONARIES = ("DICT_4X4_50", "DICT_4X4_100", "DICT_5X5_100", "DICT_6X6_250",
                      "DICT_ARUCO_ORIGINAL", "DICT_APRILTAG_16h5", "DICT_APRILTAG_25h9",
                      "DICT_APRILTAG_36h10", "DICT_APRILTAG_36h11")


@dataclass(frozen=True)
class Region:
    """A rectangle of the floor with its own texture (an office carpet off a tiled corridor)."""

    texture: str
    min_xy: tuple[float, float]
    max_xy: tuple[float, float]


@dataclass(frozen=True)
class Floor:
    size: tuple[float, float]          # (x extent, y extent) in m; the floor spans [0, size]
    texture: str
    seed: int
    resolution_m: float                 # metres per texel of the rendered floor
    tint: tuple[int, int, int] | None   # BGR base colour override
    regions: tuple[Region, ...] = ()

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        return (margin <= x <= self.size[0] - margin) and (margin <= y <= self.size[1] - margin)


@dataclass(frozen=True)
class Place:
    name: str
    x: float
    y: float
    heading: float | None   # rad; the CoBot turns to it on arrival when given


@dataclass(frozen=True)
class Marker:
    name: str
    kind: str                       # colour | aruco | apriltag
    size_m: float                   # disc diameter, square side or tag side (black border)
    x: float
    y: float
    yaw: float = 0.0                # rad
    colour: str | None = None       # for kind colour
    shape: str = "disc"             # for kind colour
    tag_id: int | None = None       # for aruco / apriltag
    dictionary: str | None = None


@dataclass(frozen=True)
class Distractor:
    shape: str                      # disc | rect
    colour: tuple[int, int, int]    # BGR
    size_m: tuple[float, float]     # (length along yaw, width) or (diameter, diameter)
    x: float
    y: float
    yaw: float = 0.0


@dataclass(frozen=True)
class Pad:
    colour: str
    size_m: float                   # side of the square pad on the CoBot's deck


@dataclass(frozen=True)
class CoBotSpec:
    start: str
    speed_mps: float
    turn_rate_rad_s: float
    deck_height_m: float
    deck_diameter_m: float
    pad: Pad


@dataclass(frozen=True)
class Area:
    """A search area of the building: a room as the user draws it (an outline polygon of
    the floor; a rectangle is its four corners), with keep-out parts the camera cannot see
    (under a table), and the places the CoBot stops at to serve it (its door or doors).
    Ground truth for which area an object lies in; the tree names areas by name."""

    name: str
    place: str                                   # the first stop (the default one)
    min_xy: tuple[float, float]                  # the outline's bounding box
    max_xy: tuple[float, float]
    outline: tuple[tuple[float, float], ...] = ()
    keep_outs: tuple[tuple[tuple[float, float], ...], ...] = ()
    places: tuple[str, ...] = ()                 # every stop, `place` first

    @property
    def polygon(self) -> tuple[tuple[float, float], ...]:
        """The outline (the bounding box's corners when none was drawn)."""
        return self.outline or rectangle(self.min_xy, self.max_xy)

    def contains(self, x: float, y: float) -> bool:
        if not (self.min_xy[0] <= x <= self.max_xy[0] and self.min_xy[1] <= y <= self.max_xy[1]):
            return False
        return _inside(self.polygon, x, y)


def _inside(polygon: tuple[tuple[float, float], ...], x: float, y: float) -> bool:
    """Point in polygon (boundary included), by crossings."""
    inside = False
    n = len(polygon)
    for i in range(n):
        (x0, y0), (x1, y1) = polygon[i], polygon[(i + 1) % n]
        if min(x0, x1) <= x <= max(x0, x1) and min(y0, y1) <= y <= max(y0, y1) and \
                abs((x1 - x0) * (y - y0) - (y1 - y0) * (x - x0)) <= 1e-12:
            return True
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


@dataclass(frozen=True)
class World:
    name: str
    source: str
    floor: Floor
    places: dict[str, Place]
    corridors: tuple[tuple[str, str], ...]
    markers: tuple[Marker, ...]
    distractors: tuple[Distractor, ...]
    cobot: CoBotSpec
    description: str = ""
    faults: tuple = ()              # robots.sim.faults.Fault: faults this world always has
    areas: tuple[Area, ...] = ()    # search areas (optional)

    def area_at(self, x: float, y: float) -> str | None:
        """The name of the search area containing (x, y), if any."""
        for area in self.areas:
            if area.contains(x, y):
                return area.name
        return None

    def marker(self, name: str) -> Marker:
        for marker in self.markers:
            if marker.name == name:
                return marker
        raise KeyError(name)


def load_world(path: str | Path) -> World:
    """Read and check one world YAML file."""
    return parse_world(load_yaml(path), str(path))


def parse_world(data: object, source: str) -> World:
    top = Fields(data, source)
    name = top.string("name")
    description = top.string("description", "")

    fl = top.sub("floor")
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
    floor = Floor(size=size, texture=texture, seed=seed, resolution_m=resolution, tint=tint,
                  regions=tuple(regions))

    pf = top.sub("places")
    places: dict[str, Place] = {}
    for place_name in pf.data:
        if not isinstance(place_name, str) or not place_name:
            raise pf.error(f"place names must be non-empty strings, got {place_name!r}")
        p = pf.sub(place_name)
        x, y = p.numbers("position", 2)
        if not floor.contains(x, y):
            raise p.error(f"position ({x:g}, {y:g}) is off the floor (0..{size[0]:g}, 0..{size[1]:g})",
                          "position")
        heading = math.radians(p.number("heading_deg", lo=-360, hi=360)) if p.has("heading_deg") else None
        places[place_name] = Place(place_name, x, y, heading)
        p.reject_unknown()
    if not places:
        raise top.error("expected at least one place", "places")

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

    markers = []
    seen_names: set[str] = set()
    for i, raw in enumerate(top.items("markers", [])):
        markers.append(_marker(Fields(raw, source, f"markers[{i}]"), floor))
        if markers[-1].name in seen_names:
            raise ConfigError(f"{source}: markers[{i}].name: marker {markers[-1].name!r} is "
                              "defined twice")
        seen_names.add(markers[-1].name)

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

    cf = top.sub("cobot")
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
    from robots.sim.areas import parse_areas   # areas.py needs this module's types
    areas = parse_areas(top, source, floor, places, tuple(corridors), start)
    from robots.sim.faults import parse_world_faults   # faults.py names World only for typing
    faults = parse_world_faults(top.items("faults", []), source, [m.name for m in markers])
    top.reject_unknown()
    return World(name=name, source=source, floor=floor, places=places, corridors=tuple(corridors),
                 markers=tuple(markers), distractors=tuple(distractors), cobot=cobot,
                 description=description, faults=faults, areas=areas)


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
    import cv2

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
