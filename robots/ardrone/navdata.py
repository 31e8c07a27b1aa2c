"""Navdata of the AR.Drone 2.0 (Parrot SDK 2.0 developer guide, chapter 7): parsing and,
for emulators and tests, building the UDP packets the drone sends from port 5554.

A packet is little-endian: header 0x55667788 or 0x55667789 (uint32; node-ar-drone accepts
both, and firmware that sends the second exists), drone state (uint32 of bit flags),
sequence number (uint32), vision flag (uint32), then options, each `tag uint16, size uint16`
(size counts these 4 bytes) and a payload. The last option is the checksum (tag 0xFFFF,
size 8): the uint32 sum of every byte before it. In navdata_demo mode the drone sends the
demo option (tag 0, 148 bytes) 15 times a second; before it is configured (bootstrap) it
sends only the header and the checksum.

Units and signs on the wire (SDK frame: x forward, y right, z down): theta (pitch, > 0 nose
up), phi (roll, > 0 right side down) and psi (yaw, > 0 clockwise) in milli-degrees;
altitude in millimetres (the guide says centimetres; the 2.0 firmware sends mm, as
ardrone_autonomy and node-ar-drone read it); vx, vy, vz in mm/s along x, y, z. `NavData`
is FLU (REP 103) in SI units, so roll = phi, pitch = -theta, yaw = -psi, left = -vy; this
is ardrone_autonomy's conversion (rotY = -theta, rotZ = -psi, vy = -vy), and what the
ardrone2 profile's `conventions:` say; a profile that says otherwise is honoured.

Options other than demo keep their raw payloads; `NavdataPacket.option(name)` decodes one
(robots/ardrone/options.py).
"""

from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass, field

from robots.conventions import Conventions
from robots.interfaces import FlightState, NavData
from robots.ardrone.errors import NavdataError
from robots.ardrone.options import OPTION_TAGS, option_fields

NAVDATA_HEADER = 0x55667788
NAVDATA_HEADERS = (0x55667788, 0x55667789)   # node-ar-drone's NAVDATA_HEADER1 and 2
# The SDK's reading of the demo option: body frame, mm/s, aircraft-convention angles.
SDK_CONVENTIONS = Conventions(velocity_unit_mps=0.001)
TAG_DEMO = 0
TAG_CHECKSUM = 0xFFFF
HEADER_SIZE = 16
OPTION_HEADER_SIZE = 4
CHECKSUM_OPTION_SIZE = 8
DEMO_OPTION_SIZE = 148
NAVDATA_INIT = b"\x01\x00\x00\x00"     # what the client sends to port 5554 to get navdata

_HEADER = struct.Struct("<IIII")
_OPTION = struct.Struct("<HH")
# ctrl_state, vbat_flying_percentage, theta, phi, psi, altitude, vx, vy, vz, num_frames,
# detection_camera_rot (3x3), detection_camera_trans (3), detection_tag_index,
# detection_camera_type, drone_camera_rot (3x3), drone_camera_trans (3).
_DEMO = struct.Struct("<IIfffifffI9f3fII9f3f")
assert _DEMO.size + OPTION_HEADER_SIZE == DEMO_OPTION_SIZE


class DroneStateBits(enum.IntFlag):
    """ardrone_state_mask_t (ARDroneLib config.h): the second uint32 of every packet."""

    FLYING = 1 << 0
    VIDEO_ENABLED = 1 << 1
    VISION_ENABLED = 1 << 2
    ANGULAR_SPEED_CONTROL = 1 << 3     # 0: euler angles control
    ALTITUDE_CONTROL = 1 << 4
    USER_FEEDBACK_START = 1 << 5       # start button state
    COMMAND_ACK = 1 << 6               # an AT*CONFIG was received; clear with AT*CTRL=5
    CAMERA_READY = 1 << 7
    TRAVELLING = 1 << 8
    USB_READY = 1 << 9
    NAVDATA_DEMO = 1 << 10             # only the demo option is sent
    NAVDATA_BOOTSTRAP = 1 << 11        # no option is sent (not yet configured)
    MOTORS_PROBLEM = 1 << 12
    COM_LOST = 1 << 13
    SOFTWARE_FAULT = 1 << 14
    LOW_BATTERY = 1 << 15
    USER_EMERGENCY_LANDING = 1 << 16
    TIMER_ELAPSED = 1 << 17
    MAGNETO_NEEDS_CALIBRATION = 1 << 18
    ANGLES_OUT_OF_RANGE = 1 << 19
    TOO_MUCH_WIND = 1 << 20
    ULTRASOUND_DEAF = 1 << 21
    CUTOUT_DETECTED = 1 << 22
    PIC_VERSION_OK = 1 << 23
    ATCODEC_THREAD_ON = 1 << 24
    NAVDATA_THREAD_ON = 1 << 25
    VIDEO_THREAD_ON = 1 << 26
    ACQUISITION_THREAD_ON = 1 << 27
    CTRL_WATCHDOG = 1 << 28            # control loop late (> 5 ms)
    ADC_WATCHDOG = 1 << 29
    COM_WATCHDOG = 1 << 30             # no AT command for > 50 ms; clear with AT*COMWDG
    EMERGENCY = 1 << 31


class ControlState(enum.IntEnum):
    """CTRL_STATES: the major state in the upper 16 bits of the demo's ctrl_state."""

    DEFAULT = 0
    INIT = 1
    LANDED = 2
    FLYING = 3
    HOVERING = 4
    TEST = 5
    TRANS_TAKEOFF = 6
    TRANS_GOTOFIX = 7
    TRANS_LANDING = 8
    TRANS_LOOPING = 9


class FlyingMinorState(enum.IntEnum):
    """Minor states (lower 16 bits) while FLYING / HOVERING."""

    OK = 0
    LOST_ALT = 1
    LOST_ALT_GO_DOWN = 2
    ALT_OUT_ZONE = 3
    COMBINED_YAW = 4
    BRAKE = 5
    NO_VISION = 6


FLIGHT_STATE = {
    ControlState.DEFAULT: FlightState.LANDED,
    ControlState.INIT: FlightState.LANDED,
    ControlState.LANDED: FlightState.LANDED,
    ControlState.TEST: FlightState.LANDED,
    ControlState.FLYING: FlightState.FLYING,
    ControlState.HOVERING: FlightState.FLYING,
    ControlState.TRANS_GOTOFIX: FlightState.FLYING,     # settling into hover after take-off
    ControlState.TRANS_LOOPING: FlightState.FLYING,
    ControlState.TRANS_TAKEOFF: FlightState.TAKING_OFF,
    ControlState.TRANS_LANDING: FlightState.LANDING,
}

_IDENTITY3 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class NavdataDemo:
    """navdata_demo_t, every field, in the drone's own units and signs."""

    ctrl_state: int                  # major << 16 | minor
    battery_pct: int                 # vbat_flying_percentage, 0..100
    theta_mdeg: float                # pitch, > 0 nose up
    phi_mdeg: float                  # roll, > 0 right side down
    psi_mdeg: float                  # yaw, > 0 clockwise, -180000..180000
    altitude_mm: int
    vx_mmps: float                   # forward
    vy_mmps: float                   # right
    vz_mmps: float                   # down
    num_frames: int = 0              # streamed frame index
    detection_camera_rot: tuple[float, ...] = _IDENTITY3      # deprecated by Parrot, kept
    detection_camera_trans: tuple[float, float, float] = (0.0, 0.0, 0.0)
    detection_tag_index: int = 0
    detection_camera_type: int = 0
    drone_camera_rot: tuple[float, ...] = _IDENTITY3
    drone_camera_trans: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def control_state(self) -> ControlState | int:
        major = self.ctrl_state >> 16
        try:
            return ControlState(major)
        except ValueError:
            return major

    @property
    def minor_state(self) -> int:
        return self.ctrl_state & 0xFFFF

    @property
    def flight_state(self) -> FlightState:
        return FLIGHT_STATE.get(self.control_state, FlightState.LANDED)

    def pack(self) -> bytes:
        """The whole option: tag, size and payload."""
        body = _DEMO.pack(self.ctrl_state, self.battery_pct, self.theta_mdeg, self.phi_mdeg, self.psi_mdeg,
                          self.altitude_mm, self.vx_mmps, self.vy_mmps, self.vz_mmps, self.num_frames,
                          *self.detection_camera_rot, *self.detection_camera_trans, self.detection_tag_index,
                          self.detection_camera_type, *self.drone_camera_rot, *self.drone_camera_trans)
        return _OPTION.pack(TAG_DEMO, DEMO_OPTION_SIZE) + body

    @classmethod
    def unpack(cls, payload: bytes) -> "NavdataDemo":
        if len(payload) != _DEMO.size:
            raise NavdataError(f"demo option payload is {len(payload)} bytes, expected {_DEMO.size}")
        v = _DEMO.unpack(payload)
        demo = cls(ctrl_state=v[0], battery_pct=v[1], theta_mdeg=v[2], phi_mdeg=v[3], psi_mdeg=v[4],
                   altitude_mm=v[5], vx_mmps=v[6], vy_mmps=v[7], vz_mmps=v[8], num_frames=v[9],
                   detection_camera_rot=tuple(v[10:19]), detection_camera_trans=tuple(v[19:22]),
                   detection_tag_index=v[22], detection_camera_type=v[23],
                   drone_camera_rot=tuple(v[24:33]), drone_camera_trans=tuple(v[33:36]))
        demo._validate()
        return demo

    def _validate(self) -> None:
        # A packet with a good checksum can still carry nonsense (a buggy firmware or an
        # emulator); a NaN here would reach the controllers, so reject it.
        if self.battery_pct > 100:
            raise NavdataError(f"battery percentage {self.battery_pct} is over 100")
        for name in ("theta_mdeg", "phi_mdeg", "psi_mdeg", "vx_mmps", "vy_mmps", "vz_mmps"):
            if not math.isfinite(getattr(self, name)):
                raise NavdataError(f"demo field {name} is not a finite number")

    # FLU <-> SDK ---------------------------------------------------------------------------
    def to_navdata(self, conventions: Conventions = SDK_CONVENTIONS) -> NavData:
        """The interface's NavData: FLU, metres, m/s, radians."""
        mdeg = math.pi / 180_000.0
        roll, pitch, yaw = conventions.flu_attitude(self.phi_mdeg * mdeg, self.theta_mdeg * mdeg,
                                                    self.psi_mdeg * mdeg)
        yaw_cw = self.psi_mdeg * mdeg * conventions.attitude_sign[2]
        return NavData(altitude_m=max(0.0, self.altitude_mm / 1000.0),
                       battery_pct=float(self.battery_pct),
                       state=self.flight_state,
                       velocity=conventions.body_velocity(self.vx_mmps, self.vy_mmps, yaw_cw),
                       attitude=(roll, pitch, yaw))

    @classmethod
    def from_flu(cls, *, control_state: ControlState, altitude_m: float, battery_pct: float,
                 roll: float, pitch: float, yaw: float, forward_mps: float, left_mps: float,
                 up_mps: float = 0.0, minor_state: int = 0, num_frames: int = 0,
                 conventions: Conventions = SDK_CONVENTIONS) -> "NavdataDemo":
        """What the drone would report for an FLU state (the inverse of `to_navdata`)."""
        deg = 180_000.0 / math.pi
        wire_roll, wire_pitch, wire_yaw = conventions.wire_attitude(roll, pitch, math.remainder(yaw, math.tau))
        vx, vy = conventions.wire_velocity(forward_mps, left_mps, -math.remainder(yaw, math.tau))
        return cls(ctrl_state=(int(control_state) << 16) | minor_state,
                   battery_pct=int(max(0.0, min(100.0, battery_pct))),
                   theta_mdeg=wire_pitch * deg, phi_mdeg=wire_roll * deg, psi_mdeg=wire_yaw * deg,
                   altitude_mm=int(round(altitude_m * 1000.0)),
                   vx_mmps=vx, vy_mmps=vy, vz_mmps=-up_mps / conventions.velocity_unit_mps,
                   num_frames=num_frames)


@dataclass(frozen=True)
class NavdataPacket:
    """One parsed packet: every header field, the demo option (None in bootstrap mode),
    the raw payloads of the other options by tag, and the checksum it carried."""

    header: int
    state: DroneStateBits
    sequence: int
    vision_flag: int
    demo: NavdataDemo | None
    checksum: int
    options: dict[int, bytes] = field(default_factory=dict)

    def has(self, bit: DroneStateBits) -> bool:
        return bool(self.state & bit)

    def to_navdata(self, conventions: Conventions = SDK_CONVENTIONS) -> NavData | None:
        return self.demo.to_navdata(conventions) if self.demo is not None else None

    def option(self, name: str) -> dict[str, float | tuple] | None:
        """The fields of an option by name (robots.ardrone.options), None if not sent."""
        tag = OPTION_TAGS[name]
        return option_fields(tag, self.options[tag]) if tag in self.options else None


def navdata_checksum(data: bytes) -> int:
    """The SDK checksum: the sum of the bytes, as a uint32."""
    return sum(data) & 0xFFFFFFFF


def parse_navdata(data: bytes) -> NavdataPacket:
    """Parse and validate one packet; raises NavdataError on anything malformed."""
    if len(data) < HEADER_SIZE + CHECKSUM_OPTION_SIZE:
        raise NavdataError(f"packet of {len(data)} bytes is shorter than a header and a checksum")
    header, state, sequence, vision = _HEADER.unpack_from(data, 0)
    if header not in NAVDATA_HEADERS:
        raise NavdataError(f"bad header 0x{header:08x} (expected 0x55667788 or 0x55667789)")
    offset = HEADER_SIZE
    demo: NavdataDemo | None = None
    options: dict[int, bytes] = {}
    while True:
        if offset + OPTION_HEADER_SIZE > len(data):
            raise NavdataError("packet ends without a checksum option")
        tag, size = _OPTION.unpack_from(data, offset)
        if size < OPTION_HEADER_SIZE or offset + size > len(data):
            raise NavdataError(f"option 0x{tag:04x} at byte {offset} has an impossible size {size}")
        payload = bytes(data[offset + OPTION_HEADER_SIZE:offset + size])
        if tag == TAG_CHECKSUM:
            if size != CHECKSUM_OPTION_SIZE:
                raise NavdataError(f"checksum option has size {size}, expected {CHECKSUM_OPTION_SIZE}")
            if offset + size != len(data):
                raise NavdataError(f"{len(data) - offset - size} bytes follow the checksum option")
            carried = struct.unpack("<I", payload)[0]
            expected = navdata_checksum(data[:offset])
            if carried != expected:
                raise NavdataError(f"checksum mismatch: packet says {carried}, bytes sum to {expected}")
            break
        if tag in options or (tag == TAG_DEMO and demo is not None):
            raise NavdataError(f"option 0x{tag:04x} appears twice")
        if tag == TAG_DEMO:
            demo = NavdataDemo.unpack(payload)
        else:
            options[tag] = payload
        offset += size
    return NavdataPacket(header, DroneStateBits(state), sequence, vision, demo, carried, options)


def build_navdata(state: int, sequence: int, vision_flag: int = 0, demo: NavdataDemo | None = None,
                  options: list[tuple[int, bytes]] | None = None) -> bytes:
    """A packet as the drone sends it, checksum included (for emulators and tests)."""
    parts = [_HEADER.pack(NAVDATA_HEADER, state & 0xFFFFFFFF, sequence & 0xFFFFFFFF, vision_flag)]
    if demo is not None:
        parts.append(demo.pack())
    for tag, payload in options or []:
        parts.append(_OPTION.pack(tag, len(payload) + OPTION_HEADER_SIZE) + payload)
    body = b"".join(parts)
    return body + _OPTION.pack(TAG_CHECKSUM, CHECKSUM_OPTION_SIZE) + struct.pack("<I", navdata_checksum(body))
