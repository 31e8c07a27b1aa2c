"""Imagined targets: pixel points, possibly outside the frame, the drone is told to fly to.

Paper section 4.2: an imagined marker at a constant offset from the image centre keeps the
error constant, so the P law flies the drone at a constant velocity in that direction.

Directions are angles in the body frame (FLU, REP 103): 0 = forward, positive counter-clockwise
seen from above, so pi/2 = left, pi = back, -pi/2 = right, matching body yaw. The bottom camera
shows forward as image up (-v) and right as image right (+u), hence for an angle a and offset r

    u = cu - r * sin(a)        v = cv - r * cos(a)

forward -> (320, 80), back -> (320, 280), left -> (220, 180), right -> (420, 180) for r = 100
about the AR.Drone 2.0's image centre (320, 180). The centre is always the caller's: the
platform profile's camera knows it (robots.profiles.CameraIntrinsics).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from types import MappingProxyType
from typing import Union

# Read-only: names a FlyLeg port may carry.
_NAMED = MappingProxyType(
    {
        "forward": 0.0,
        "front": 0.0,
        "left": math.pi / 2,
        "back": math.pi,
        "backward": math.pi,
        "backwards": math.pi,
        "right": -math.pi / 2,
    }
)

_ANGLE_RE = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(deg|degrees|°|rad|radians)?\s*$")


def _wrap(angle: float) -> float:
    """Wrap to (-pi, pi] so equal directions compare equal."""
    wrapped = math.remainder(angle, 2 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def unit_vector(angle_rad: float) -> tuple[float, float]:
    """(forward, left) unit vector; exact at multiples of 90 deg so cardinal targets are integers."""
    quarter = angle_rad / (math.pi / 2)
    nearest = round(quarter)
    if abs(quarter - nearest) < 1e-12:
        return ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))[nearest % 4]
    return (math.cos(angle_rad), math.sin(angle_rad))


@dataclass(frozen=True)
class Direction:
    """A body-frame direction, angle_rad in (-pi, pi]: 0 forward, pi/2 left (counter-clockwise)."""

    angle_rad: float

    def __post_init__(self) -> None:
        angle = float(self.angle_rad)
        if not math.isfinite(angle):
            raise ValueError(f"direction angle must be finite, got {self.angle_rad!r}")
        object.__setattr__(self, "angle_rad", _wrap(angle))

    @classmethod
    def from_degrees(cls, degrees: float) -> "Direction":
        return cls(math.radians(float(degrees)))

    @classmethod
    def parse(cls, value: "DirectionLike") -> "Direction":
        """Accept a Direction, a number (radians, SI), a name (forward, back, left, right) or a
        string with a unit: "90deg", "90 degrees", "90°", "1.57rad"; a bare numeric string is
        radians, like a number."""
        if isinstance(value, Direction):
            return value
        if isinstance(value, bool):  # bool is an int; never a sensible angle
            raise ValueError(f"direction must be a name or an angle, got {value!r}")
        if isinstance(value, (int, float)):
            return cls(float(value))
        if isinstance(value, str):
            key = value.strip().lower()
            if key in _NAMED:
                return cls(_NAMED[key])
            match = _ANGLE_RE.match(key)
            if match:
                number, unit = float(match.group(1)), match.group(2)
                if unit in ("deg", "degrees", "°"):
                    return cls.from_degrees(number)
                return cls(number)
            raise ValueError(
                f"unknown direction {value!r}; use forward, back, left, right or an angle "
                "such as '90deg' or '1.57rad' (0 = forward, positive = counter-clockwise)"
            )
        raise ValueError(f"direction must be a name or an angle, got {type(value).__name__} {value!r}")

    @property
    def degrees(self) -> float:
        return math.degrees(self.angle_rad)

    @property
    def unit(self) -> tuple[float, float]:
        """(forward, left) unit vector in the body frame."""
        return unit_vector(self.angle_rad)

    def opposite(self) -> "Direction":
        return Direction(self.angle_rad + math.pi)


DirectionLike = Union[Direction, float, int, str]


def imagined_target(
    direction: DirectionLike,
    offset_px: float,
    centre: tuple[float, float],
) -> tuple[float, float]:
    """Pixel (u, v) of an imagined marker offset_px from the centre in the given direction.

    The offset may put the point outside the frame (e.g. 300 px); that is the point.
    """
    offset = float(offset_px)
    if not math.isfinite(offset) or offset < 0:
        raise ValueError(f"offset_px must be a non-negative finite number, got {offset_px!r}")
    forward, left = Direction.parse(direction).unit
    cu, cv = float(centre[0]), float(centre[1])
    # +0.0 turns -0.0 into 0.0 so logged targets read cleanly.
    return (cu - offset * left + 0.0, cv - offset * forward + 0.0)


def direction_of(target_uv: tuple[float, float], centre: tuple[float, float]) -> Direction:
    """Inverse of imagined_target: the body direction of a pixel point seen from the centre."""
    du = float(target_uv[0]) - float(centre[0])
    dv = float(target_uv[1]) - float(centre[1])
    if du == 0.0 and dv == 0.0:
        raise ValueError("the image centre has no direction")
    return Direction(math.atan2(-du, -dv))
