"""Search patterns as legs of imagined-target flight and a registry of generators (the
executor that flies them is control.pattern_executor).

A pattern is a list of Legs. Each leg flies toward an imagined marker offset_px away in a fixed
body direction (the body frame at the pattern's start: 0 = forward, pi/2 = left) for a
distance or a duration. Leg timing follows the paper ("using the knowledge of the robot's
current speed and travel time", section 4.2) through control.speed.SpeedModel:

    c = k * offset_px,   v_ss = gain * sin(c * max_tilt),   duration = distance / v_ss

with k = 0.0005, gain = 17.8 m/s, max_tilt = 0.26 rad for the AR.Drone 2.0
(100 px -> 0.231 m/s, so 1 m takes 4.32 s).

Generators live in a PatternRegistry the caller owns (default_patterns() returns a fresh one
with forward, square, lawnmower, expanding_square and waypoints). Parameters may arrive as
strings from BT.CPP XML ports; the registry converts and validates them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Optional, Sequence

import numpy as np

from control.imagined import Direction, imagined_target, unit_vector
from control.speed import SpeedModel
from control.values import checked_field, number, one_of, whole

DEFAULT_OFFSET_PX = 100.0
MAX_ROWS = 1000  # a lawnmower beyond this is a units mistake, not a search


# --------------------------------------------------------------------------- legs


@dataclass(frozen=True)
class Leg:
    """One straight flight toward an imagined target.

    direction: body-frame angle at pattern start, rad (0 forward, pi/2 left); names and
        "90deg" strings are parsed by Direction.parse and stored as radians in (-pi, pi].
    distance_m / duration_s: exactly one is given; the other follows from the SpeedModel.
    offset_px: distance of the imagined target from the image centre (sets the speed).
    """

    direction: float
    distance_m: Optional[float] = None
    duration_s: Optional[float] = None
    offset_px: float = DEFAULT_OFFSET_PX

    def __post_init__(self) -> None:
        object.__setattr__(self, "direction", Direction.parse(self.direction).angle_rad)
        if (self.distance_m is None) == (self.duration_s is None):
            raise ValueError("a Leg needs exactly one of distance_m or duration_s")
        for name in ("distance_m", "duration_s"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, checked_field(self, name, lo=0.0, text=True))
        object.__setattr__(self, "offset_px", checked_field(self, "offset_px", positive=True, text=True))

    @property
    def unit(self) -> tuple[float, float]:
        """(forward, left) unit vector of the leg's direction."""
        return unit_vector(self.direction)

    def duration(self, speed: SpeedModel) -> float:
        """Seconds this leg is flown: duration_s, or distance / steady-state speed."""
        if self.duration_s is not None:
            return self.duration_s
        return speed.duration_for(self.distance_m, self.offset_px)

    def length(self, speed: SpeedModel) -> float:
        """Metres this leg covers: distance_m, or steady-state speed * duration."""
        if self.distance_m is not None:
            return self.distance_m
        return speed.speed_for_offset(self.offset_px) * self.duration_s

    def displacement(self, speed: SpeedModel) -> tuple[float, float]:
        """(forward, left) metres in the pattern-start body frame."""
        length = self.length(speed)
        fx, fy = self.unit
        return (length * fx, length * fy)

    def target(self, centre: tuple[float, float]) -> tuple[float, float]:
        """The imagined target pixel (u, v) that flies this leg."""
        return imagined_target(self.direction, self.offset_px, centre)


def total_length(legs: Iterable[Leg], speed: SpeedModel) -> float:
    """Path length in metres."""
    return float(sum(leg.length(speed) for leg in legs))


def total_duration(legs: Iterable[Leg], speed: SpeedModel) -> float:
    """Planned flight time in seconds."""
    return float(sum(leg.duration(speed) for leg in legs))


def polyline(
    legs: Sequence[Leg], speed: SpeedModel, start: tuple[float, float] = (0.0, 0.0)
) -> np.ndarray:
    """Vertices visited, shape (len(legs) + 1, 2), (forward, left) metres from the start."""
    points = np.zeros((len(legs) + 1, 2))
    points[0] = start
    for i, leg in enumerate(legs):
        points[i + 1] = points[i] + np.asarray(leg.displacement(speed))
    return points


def coverage_area(points: np.ndarray, footprint_width_m: float, resolution_m: float = 0.02) -> float:
    """Floor area (m^2) swept by a round footprint of diameter footprint_width_m along a polyline.

    Rasterised: a grid cell counts once if its centre lies within footprint_width_m / 2 of any
    segment, so overlap between passes is not double counted. A round footprint is the
    heading-independent (conservative) model of a camera that does not yaw.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if footprint_width_m <= 0 or resolution_m <= 0:
        raise ValueError("footprint_width_m and resolution_m must be positive")
    radius = footprint_width_m / 2.0
    lo = pts.min(axis=0) - radius
    hi = pts.max(axis=0) + radius
    xs = np.arange(lo[0] + resolution_m / 2, hi[0], resolution_m)
    ys = np.arange(lo[1] + resolution_m / 2, hi[1], resolution_m)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    cells = np.stack([gx.ravel(), gy.ravel()], axis=1)
    covered = np.zeros(len(cells), dtype=bool)
    segments = list(zip(pts[:-1], pts[1:])) or [(pts[0], pts[0])]
    for a, b in segments:
        ab = b - a
        denom = float(ab @ ab)
        t = np.zeros(len(cells)) if denom == 0 else np.clip((cells - a) @ ab / denom, 0.0, 1.0)
        nearest = a + t[:, None] * ab
        covered |= np.sum((cells - nearest) ** 2, axis=1) <= radius * radius
    return float(covered.sum()) * resolution_m * resolution_m


# --------------------------------------------------------------------------- parameters

_REQUIRED: Any = object()


def to_float(value: Any) -> float:
    """A finite float from a number or a numeric string (XML ports carry strings)."""
    return number(value, text=True)


def to_positive_float(value: Any) -> float:
    return number(value, positive=True, text=True)


def to_non_negative_float(value: Any) -> float:
    return number(value, lo=0.0, text=True)


def to_positive_int(value: Any) -> int:
    return whole(value, lo=1, text=True, fractionless=True)


def to_turn(value: Any) -> str:
    return one_of(value, ("left", "right"), fold=True)


def to_points(value: Any) -> tuple[tuple[float, float], ...]:
    """Waypoints as [(x, y), ...] or the XML form "x,y; x,y; ..." (metres, forward/left)."""
    if isinstance(value, str):
        chunks = [c for c in value.replace("\n", ";").split(";") if c.strip()]
        raw: list[Any] = [c.split(",") for c in chunks]
    else:
        try:
            raw = [list(p) for p in value]
        except TypeError:
            raise ValueError(f"expected a list of (x, y) points, got {value!r}") from None
    points = []
    for item in raw:
        if len(item) != 2:
            raise ValueError(f"each waypoint needs exactly two coordinates (x, y), got {item!r}")
        points.append((to_float(item[0]), to_float(item[1])))
    if not points:
        raise ValueError("expected at least one waypoint")
    return tuple(points)


@dataclass(frozen=True)
class ParamSpec:
    """One pattern parameter: its converter/validator, default (omit = required) and doc."""

    name: str
    convert: Callable[[Any], Any] = to_positive_float
    default: Any = _REQUIRED
    doc: str = ""

    @property
    def required(self) -> bool:
        return self.default is _REQUIRED


Generator = Callable[..., Sequence[Leg]]

OFFSET_PARAM = ParamSpec(
    "offset_px", to_positive_float, DEFAULT_OFFSET_PX, "imagined-target offset, px (sets the speed)"
)


@dataclass(frozen=True)
class PatternSpec:
    name: str
    generator: Generator
    params: tuple[ParamSpec, ...]
    doc: str = ""

    def param_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)


class PatternRegistry:
    """Named leg generators. Every pattern also takes offset_px (default 100)."""

    def __init__(self) -> None:
        self._specs: dict[str, PatternSpec] = {}

    def register(
        self,
        name: str,
        generator: Generator,
        params: Sequence[ParamSpec] = (),
        doc: str = "",
        *,
        replace: bool = False,
    ) -> PatternSpec:
        """Add a generator; it is called with keyword arguments for params plus offset_px."""
        if not name or not isinstance(name, str):
            raise ValueError(f"pattern name must be a non-empty string, got {name!r}")
        if name in self._specs and not replace:
            raise ValueError(f"pattern {name!r} is already registered; pass replace=True to replace it")
        specs = tuple(params)
        if not any(p.name == OFFSET_PARAM.name for p in specs):
            specs = specs + (OFFSET_PARAM,)
        names = [p.name for p in specs]
        if len(set(names)) != len(names):
            raise ValueError(f"pattern {name!r} declares a parameter twice: {names}")
        spec = PatternSpec(name, generator, specs, doc)
        self._specs[name] = spec
        return spec

    def get(self, name: str) -> PatternSpec:
        try:
            return self._specs[name]
        except KeyError:
            raise ValueError(
                f"unknown pattern {name!r}; registered patterns: {', '.join(self.names()) or 'none'}"
            ) from None

    def names(self) -> tuple[str, ...]:
        return tuple(sorted(self._specs))

    def __contains__(self, name: object) -> bool:
        return name in self._specs

    def convert_params(self, name: str, **params: Any) -> dict[str, Any]:
        """Validated, converted keyword arguments for the generator (defaults filled in)."""
        spec = self.get(name)
        known = spec.param_names()
        unknown = sorted(set(params) - set(known))
        if unknown:
            raise ValueError(
                f"pattern {name!r} has no parameter {', '.join(map(repr, unknown))}; "
                f"its parameters are: {', '.join(known)}"
            )
        out: dict[str, Any] = {}
        for p in spec.params:
            if p.name in params:
                try:
                    out[p.name] = p.convert(params[p.name])
                except ValueError as exc:
                    raise ValueError(f"pattern {name!r} parameter {p.name!r}: {exc}") from None
            elif p.required:
                raise ValueError(f"pattern {name!r} needs parameter {p.name!r} ({p.doc or 'no description'})")
            else:
                out[p.name] = p.default
        return out

    def legs(self, name: str, **params: Any) -> list[Leg]:
        """The legs of pattern name for these parameters."""
        kwargs = self.convert_params(name, **params)
        try:
            return list(self.get(name).generator(**kwargs))
        except ValueError as exc:  # generator-level checks (e.g. inconsistent params)
            raise ValueError(f"pattern {name!r}: {exc}") from None


# --------------------------------------------------------------------------- generators


def _turn_sign(turn: str) -> float:
    return 1.0 if turn == "left" else -1.0


def forward_legs(distance: float, offset_px: float = DEFAULT_OFFSET_PX) -> list[Leg]:
    """Fly straight ahead distance metres (the paper's forward search)."""
    return [Leg(0.0, distance_m=distance, offset_px=offset_px)]


def square_legs(side: float, turn: str = "left", offset_px: float = DEFAULT_OFFSET_PX) -> list[Leg]:
    """Four legs of side metres, forward first, turning 90 deg each time; ends at the start."""
    s = _turn_sign(turn)
    return [Leg(s * i * math.pi / 2, distance_m=side, offset_px=offset_px) for i in range(4)]


def lawnmower_legs(
    width: float, length: float, spacing: float, turn: str = "left", offset_px: float = DEFAULT_OFFSET_PX
) -> list[Leg]:
    """Boustrophedon over a length (forward) x width (sideways, toward turn) rectangle.

    rows = ceil(width / spacing) + 1 passes of length metres, evenly spaced width / (rows - 1)
    apart, so the spacing is never wider than asked and the last pass lies on the far edge.
    Legs: row, step, row back, step, ...; path length rows * length + width.
    """
    rows = 1 if width == 0 else math.ceil(width / spacing - 1e-9) + 1
    if rows > MAX_ROWS:
        raise ValueError(f"{rows} rows of spacing {spacing} m across {width} m is more than {MAX_ROWS}; widen the spacing")
    step = 0.0 if rows == 1 else width / (rows - 1)
    side = _turn_sign(turn) * math.pi / 2
    legs: list[Leg] = []
    for row in range(rows):
        legs.append(Leg(0.0 if row % 2 == 0 else math.pi, distance_m=length, offset_px=offset_px))
        if row < rows - 1:
            legs.append(Leg(side, distance_m=step, offset_px=offset_px))
    return legs


def expanding_square_legs(
    step: float, legs: int, turn: str = "left", offset_px: float = DEFAULT_OFFSET_PX
) -> list[Leg]:
    """IAMSAR expanding square: leg lengths step, step, 2 step, 2 step, 3 step, ... turning
    90 deg toward turn after every leg; legs is the number of legs."""
    s = _turn_sign(turn)
    return [
        Leg(s * (i % 4) * math.pi / 2, distance_m=step * (i // 2 + 1), offset_px=offset_px)
        for i in range(legs)
    ]


def waypoint_legs(points: Sequence[tuple[float, float]], offset_px: float = DEFAULT_OFFSET_PX) -> list[Leg]:
    """Straight legs through (forward, left) offsets in metres from the start; the start itself
    is implicit. Repeated points are skipped."""
    legs: list[Leg] = []
    here = (0.0, 0.0)
    for x, y in points:
        dx, dy = x - here[0], y - here[1]
        dist = math.hypot(dx, dy)
        if dist > 0:
            legs.append(Leg(math.atan2(dy, dx), distance_m=dist, offset_px=offset_px))
        here = (x, y)
    return legs


def default_patterns() -> PatternRegistry:
    """A fresh registry with the built-in patterns; callers may register their own on it."""
    reg = PatternRegistry()
    turn = ParamSpec("turn", to_turn, "left", "left (counter-clockwise) or right")
    reg.register(
        "forward",
        forward_legs,
        [ParamSpec("distance", to_non_negative_float, doc="metres ahead")],
        "Fly straight ahead.",
    )
    reg.register(
        "square",
        square_legs,
        [ParamSpec("side", doc="side length, m"), turn],
        "Square of four equal legs back to the start.",
    )
    reg.register(
        "lawnmower",
        lawnmower_legs,
        [
            ParamSpec("width", to_non_negative_float, doc="sideways extent, m"),
            ParamSpec("length", doc="row length, m"),
            ParamSpec("spacing", doc="maximum distance between rows, m"),
            turn,
        ],
        "Boustrophedon rows along forward, stepping sideways.",
    )
    reg.register(
        "expanding_square",
        expanding_square_legs,
        [ParamSpec("step", doc="first leg length and increment, m"), ParamSpec("legs", to_positive_int, doc="number of legs"), turn],
        "IAMSAR expanding square around the start.",
    )
    reg.register(
        "waypoints",
        waypoint_legs,
        [ParamSpec("points", to_points, doc='"x,y; x,y; ..." metres forward/left of the start')],
        "Straight legs through body-frame offsets from the start.",
    )
    return reg
