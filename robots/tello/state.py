"""The Tello EDU's SDK 3.0 state string and the unit/frame arithmetic on it: the parser, the
NavData it makes under the profile's conventions, and the `rc` command string.

Pure functions over bytes and dataclasses (no sockets): robots/tello/drone.py uses them,
the tests feed them captured and hand-made strings."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from control.command import VelocityCommand
from robots.conventions import Conventions
from robots.interfaces import FlightState, NavData
from robots.errors import CosearchError

MAX_TOF_CM = 1000                 # SDK: `tof?` reads 30..1000 cm; larger values are out of range
RC_LIMIT = 100                    # SDK: `rc` stick values are -100..100

# The state string ------------------------------------------------------------------------
class TelloStateError(CosearchError):
    """A state datagram that is not a well-formed SDK 3.0 state string."""


@dataclass(frozen=True)
class TelloState:
    """Every field of the SDK 3.0 state string, in the SDK's own units.

    mid: mission pad id (-2 detection off, -1 none seen); x, y, z: cm from the pad
    (-200 off, -100 none seen); mpry: the pad's (pitch, roll, yaw) in degrees; all five
    None when the string has no mission-pad fields (the SDK's form with pads disabled);
    pitch, roll, yaw: attitude in degrees; vgx, vgy, vgz: speed (unit per the profile's
    conventions); templ, temph:
    lowest and highest board temperature in deg C; tof: time-of-flight distance to the
    surface below in cm; h: height above the take-off point in cm; bat: battery %;
    baro: barometric altitude (m); time: motor-on time in s; agx, agy, agz: acceleration
    in 0.001 g."""

    pitch: int
    roll: int
    yaw: int
    vgx: int
    vgy: int
    vgz: int
    templ: int
    temph: int
    tof: int
    h: int
    bat: int
    baro: float
    time: int
    agx: float
    agy: float
    agz: float
    mid: int | None = None
    x: int | None = None
    y: int | None = None
    z: int | None = None
    mpry: tuple[int, int, int] | None = None


_PAD_FIELDS = ("mid", "x", "y", "z", "mpry")
_STATE_FIELDS = tuple(f.name for f in fields(TelloState) if f.name not in _PAD_FIELDS)
_FLOAT_FIELDS = {"baro", "agx", "agy", "agz"}


def _number(key: str, text: str, kind: type) -> int | float:
    try:
        value = kind(text)
    except ValueError:
        noun = "a number" if kind is float else "an integer"
        raise TelloStateError(f"state field {key!r} is not {noun}: {text!r}") from None
    if kind is float and not math.isfinite(value):
        raise TelloStateError(f"state field {key!r} is not finite: {text!r}")
    return value


def parse_state(data: bytes) -> TelloState:
    """Parse one state datagram (`mid:-2;x:-200;...;agz:-1001.00;\\r\\n`).

    Fields may come in any order and unknown keys are ignored (newer firmware may add some);
    the mission-pad fields may be absent all together (pads disabled: djitellopy parses
    whatever keys come); a missing, repeated or non-numeric field raises TelloStateError
    naming it."""
    try:
        text = bytes(data).decode("ascii")
    except UnicodeDecodeError:
        raise TelloStateError("state datagram is not ASCII text") from None
    text = text.strip()
    if not text:
        raise TelloStateError("state datagram is empty")
    values: dict[str, str] = {}
    for item in text.split(";"):
        item = item.strip()
        if not item:
            continue   # the trailing ';'
        key, sep, value = item.partition(":")
        if not sep or not key:
            raise TelloStateError(f"state item {item[:40]!r} is not key:value")
        if key in values:
            raise TelloStateError(f"state field {key!r} appears twice")
        values[key] = value.strip()
    pads = [key for key in _PAD_FIELDS if key in values]
    missing = [key for key in _STATE_FIELDS if key not in values]
    if pads:
        missing += [key for key in _PAD_FIELDS if key not in values]
    if missing:
        raise TelloStateError(f"state string lacks field{'s' if len(missing) > 1 else ''} "
                              f"{', '.join(missing)}")
    parsed: dict[str, object] = {}
    for key in _STATE_FIELDS + (_PAD_FIELDS if pads else ()):
        if key == "mpry":
            parts = values[key].split(",")
            if len(parts) != 3:
                raise TelloStateError(f"state field 'mpry' needs three integers, got {values[key]!r}")
            parsed[key] = tuple(int(_number("mpry", part.strip(), int)) for part in parts)
        else:
            parsed[key] = _number(key, values[key], float if key in _FLOAT_FIELDS else int)
    return TelloState(**parsed)


# Units and frames ------------------------------------------------------------------------
def body_velocity(state: TelloState, conventions: Conventions) -> tuple[float, float]:
    """(forward, left) in m/s from vgx/vgy and yaw under the profile's conventions."""
    sign = conventions.attitude_sign[2]    # the yaw the heading0 frame is rotated by, clockwise
    return conventions.body_velocity(state.vgx, state.vgy, math.radians(state.yaw * sign))


def altitude_m(state: TelloState) -> float:
    """Height above the surface below: the ToF reading, or `h` when it is out of range."""
    if 0 < state.tof <= MAX_TOF_CM:
        return state.tof * 0.01
    return max(0.0, state.h * 0.01)


def navdata_from_state(state: TelloState, flight_state: FlightState, conventions: Conventions) -> NavData:
    """NavData (SI units, FLU attitude) from one state string."""
    attitude = conventions.flu_attitude(math.radians(state.roll), math.radians(state.pitch),
                                        math.radians(state.yaw))
    return NavData(altitude_m=altitude_m(state), battery_pct=float(state.bat), state=flight_state,
                   velocity=body_velocity(state, conventions), attitude=attitude)


def rc_command(command: VelocityCommand) -> str:
    """`rc a b c d` for a normalised command: a right, b forward, c up, d clockwise."""
    def stick(value: float) -> int:
        return max(-RC_LIMIT, min(RC_LIMIT, int(round(value * RC_LIMIT))))
    # VelocityCommand is FLU: vy left-positive and yaw_rate counter-clockwise-positive,
    # the opposite of the Tello's a (right) and d (clockwise).
    return (f"rc {stick(-command.vy)} {stick(command.vx)} {stick(command.vz)} "
            f"{stick(-command.yaw_rate)}")
