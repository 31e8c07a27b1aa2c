"""AT commands of the AR.Drone 2.0 (Parrot SDK 2.0 developer guide, chapter 6), as text.

Every command is `AT*NAME=seq[,arg...]` terminated by a carriage return, the way ARDroneLib,
ardrone_autonomy and node-ar-drone send them (the guide's prose says line feed; the drone
takes CR, which is what every working client sends). One UDP datagram may carry several
commands but at most 1024 bytes, and no command may be split across datagrams.

Arguments are decimal integers, double-quoted strings (AT*CONFIG) or single-precision
floats sent as the signed int32 whose bits are the IEEE-754 float (so -0.8 is -1085485875).

Sequence numbers: the drone executes a command only if its number is above the last one it
took; the guide says number 1 resets its counter. `ATEncoder` numbers commands from 1 and
keeps counting for the life of the link, as ARDroneLib does (also after the drone's
communication watchdog fired, where the guide's prose suggests restarting at 1).

Signs (SDK, what the drone obeys): roll > 0 tilts right, pitch > 0 lifts the nose (flies
backwards), gaz > 0 climbs, yaw > 0 spins clockwise seen from above. Our VelocityCommand is
FLU (vx forward, vy left, yaw_rate counter-clockwise), so the mapping is that of
ardrone_autonomy's cmd_vel: roll = -vy, pitch = -vx, gaz = vz, yaw = -yaw_rate.
"""

from __future__ import annotations

import math
import re
import struct
import threading
from dataclasses import dataclass

from control.command import VelocityCommand
from robots.errors import CosearchError

MAX_DATAGRAM = 1024

# AT*REF: bits 18, 20, 22, 24 and 28 must always be set; bit 9 is take-off (cleared =
# land), bit 8 toggles the emergency state (cut the motors / recover from emergency).
REF_BASE = (1 << 18) | (1 << 20) | (1 << 22) | (1 << 24) | (1 << 28)   # 290717696
REF_EMERGENCY = 1 << 8
REF_TAKEOFF = 1 << 9
REF_LAND_VALUE = REF_BASE                        # 290717696
REF_TAKEOFF_VALUE = REF_BASE | REF_TAKEOFF       # 290718208

# AT*PCMD flag bits: bit 0 enables progressive commands; 0 is the firmware's hover mode,
# which brakes on the optical-flow velocity estimate and ignores the other arguments.
PCMD_PROGRESSIVE = 1 << 0

# AT*CTRL modes (ARDRONE_CONTROL_MODE): 5 clears the command-ACK bit in navdata after an
# AT*CONFIG was taken; 4 asks for the configuration file on the control port.
CTRL_NO_CONTROL = 0
CTRL_CFG_GET = 4
CTRL_ACK = 5

# video:video_channel values (ZAP_VIDEO_CHANNEL). The AR.Drone 2.0 firmware has only the
# first two; 2 and 3 are the AR.Drone 1.0 picture-in-picture modes.
VIDEO_CHANNEL_FRONT = 0
VIDEO_CHANNEL_BOTTOM = 1


def float_bits(value: float) -> int:
    """The signed int32 with the IEEE-754 single-precision bits of `value`."""
    return struct.unpack("<i", struct.pack("<f", value))[0]


def bits_float(value: int) -> float:
    """Inverse of `float_bits`."""
    return struct.unpack("<f", struct.pack("<i", value))[0]


def _command(name: str, seq: int, *args: object) -> str:
    if seq < 1:
        raise ValueError(f"AT sequence numbers start at 1, got {seq}")
    tail = "".join(f",{a}" for a in args)
    return f"AT*{name}={seq}{tail}\r"


def at_ref(seq: int, *, takeoff: bool = False, emergency: bool = False) -> str:
    """Take off (held while flying), land (takeoff=False) or toggle the emergency state."""
    value = REF_BASE | (REF_TAKEOFF if takeoff else 0) | (REF_EMERGENCY if emergency else 0)
    return _command("REF", seq, value)


@dataclass(frozen=True)
class Pcmd:
    """AT*PCMD arguments in the SDK's own signs and ranges (-1..1, fractions of
    euler_angle_max, control_vz_max and control_yaw)."""

    flag: int = 0
    roll: float = 0.0
    pitch: float = 0.0
    gaz: float = 0.0
    yaw: float = 0.0

    @classmethod
    def from_velocity(cls, command: VelocityCommand) -> "Pcmd":
        """FLU VelocityCommand -> SDK arguments; the all-zero command is hover mode."""
        if command.is_hover:
            return cls()
        # 0.0 - x rather than -x (and x + 0.0): a zero axis goes out as +0.0, not -0.0 (0x80000000).
        return cls(PCMD_PROGRESSIVE, 0.0 - command.vy, 0.0 - command.vx, command.vz + 0.0, 0.0 - command.yaw_rate)

    def to_velocity(self) -> VelocityCommand:
        """What the drone will do, back in FLU; hover mode when progressive is off."""
        if not self.flag & PCMD_PROGRESSIVE:
            return VelocityCommand.hover()
        return VelocityCommand(vx=-self.pitch, vy=-self.roll, vz=self.gaz, yaw_rate=-self.yaw)


def at_pcmd(seq: int, pcmd: Pcmd) -> str:
    return _command("PCMD", seq, pcmd.flag, float_bits(pcmd.roll), float_bits(pcmd.pitch),
                    float_bits(pcmd.gaz), float_bits(pcmd.yaw))


def at_comwdg(seq: int) -> str:
    """Reset the communication watchdog (navdata state bit 30)."""
    return _command("COMWDG", seq)


def at_ftrim(seq: int) -> str:
    """Flat trim: tell the drone it stands level (only on the ground, before take-off)."""
    return _command("FTRIM", seq)


def at_config(seq: int, key: str, value: str) -> str:
    for text in (key, value):
        if '"' in text or "\r" in text or "\n" in text:
            raise ValueError(f"AT*CONFIG keys and values cannot contain quotes or line breaks: {text!r}")
    return _command("CONFIG", seq, f'"{key}"', f'"{value}"')


def at_ctrl(seq: int, mode: int, argument: int = 0) -> str:
    return _command("CTRL", seq, mode, argument)


class ATEncoder:
    """Numbers commands 1, 2, 3, ... across threads (one per command, not per datagram)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._last = 0

    def next_seq(self) -> int:
        with self._lock:
            self._last += 1
            return self._last

    @property
    def last_seq(self) -> int:
        return self._last

    def ref(self, *, takeoff: bool = False, emergency: bool = False) -> str:
        return at_ref(self.next_seq(), takeoff=takeoff, emergency=emergency)

    def pcmd(self, pcmd: Pcmd) -> str:
        return at_pcmd(self.next_seq(), pcmd)

    def comwdg(self) -> str:
        return at_comwdg(self.next_seq())

    def ftrim(self) -> str:
        return at_ftrim(self.next_seq())

    def config(self, key: str, value: str) -> str:
        return at_config(self.next_seq(), key, value)

    def ctrl(self, mode: int, argument: int = 0) -> str:
        return at_ctrl(self.next_seq(), mode, argument)


# Parsing: what the drone (our emulator) does with a datagram. ---------------------------

class ATParseError(CosearchError):
    """A datagram or command that is not well-formed AT text."""


@dataclass(frozen=True)
class ATCommand:
    """One parsed command: name without `AT*`, sequence number, raw argument strings
    (quoted strings keep their quotes off)."""

    name: str
    seq: int
    args: tuple[str, ...]

    def ints(self) -> tuple[int, ...]:
        try:
            return tuple(int(a) for a in self.args)
        except ValueError:
            raise ATParseError(f"AT*{self.name} takes integer arguments, got {self.args}") from None

    def pcmd(self) -> Pcmd:
        values = self.ints()
        if self.name != "PCMD" or len(values) != 5:
            raise ATParseError(f"AT*PCMD takes 5 arguments, got AT*{self.name} with {len(values)}")
        floats = [bits_float(v) for v in values[1:]]
        if not all(math.isfinite(f) for f in floats):
            raise ATParseError(f"AT*PCMD arguments must be finite floats, got {floats}")
        return Pcmd(values[0], *floats)


_COMMAND = re.compile(r'AT\*([A-Z_]+)=(-?\d+)((?:,(?:"[^"]*"|[^,"]*))*)\Z')
_ARG = re.compile(r',("([^"]*)"|[^,"]*)')


def parse_command(text: str) -> ATCommand:
    match = _COMMAND.match(text)
    if match is None:
        raise ATParseError(f"not an AT command: {text[:60]!r}")
    name, seq, tail = match.group(1), int(match.group(2)), match.group(3)
    args = tuple(m.group(2) if m.group(2) is not None else m.group(1) for m in _ARG.finditer(tail))
    return ATCommand(name, seq, args)


def parse_datagram(data: bytes) -> list[ATCommand]:
    """All commands of one datagram; raises ATParseError on the first malformed one (the
    drone drops the whole line it cannot read)."""
    if len(data) > MAX_DATAGRAM:
        raise ATParseError(f"datagram of {len(data)} bytes is over the {MAX_DATAGRAM}-byte limit")
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError:
        raise ATParseError("AT datagrams are ASCII") from None
    return [parse_command(part) for part in re.split(r"[\r\n]+", text) if part]
