"""A world: the floor plan a simulated mission flies over, as data. The floor (size,
procedural texture), the CoBot's building map (named places and corridors between them),
markers, distractor objects, the CoBot with its landing pad, its search areas and the
`faults:` it always has. Read from YAML by robots.sim.world_file."""

from __future__ import annotations

from dataclasses import dataclass

from control.coverage import rectangle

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
