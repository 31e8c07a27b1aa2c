"""BehaviorTree.CPP's FileLogger2 `.btlog` format (src/loggers/bt_file_logger_v2.cpp),
which Groot2 opens to replay a tree: written beside a run's MCAP log, and read back.

Layout, little-endian: the 18 ASCII bytes "BTCPP4-FileLogger2", a protocol byte (1), an
int32 XML size, the XML (the tree with `_uid` and `_fullpath`, as the Groot2 publisher
sends it), an int64 first time stamp (µs since the Unix epoch), then 9 bytes a
transition until the end: a 6-byte µs offset from the first time stamp, the node's uid
(uint16) and its new status (uint8: IDLE 0, RUNNING 1, SUCCESS 2, FAILURE 3).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO
from robots.errors import CosearchError

__all__ = ["MAGIC", "BtlogError", "BtlogWriter", "Btlog", "read_btlog", "pack_transition", "unpack_transitions"]

MAGIC = b"BTCPP4-FileLogger2"
PROTOCOL = 1
_RECORD = 9
MAX_XML_BYTES = 64 * 1024 * 1024


def pack_transition(offset_us: int, uid: int, status: int) -> bytes:
    """One 9-byte transition record (also Groot2's GET_TRANSITIONS body, record by record)."""
    return (max(0, int(offset_us)) & 0xFFFF_FFFF_FFFF).to_bytes(6, "little") + struct.pack("<HB", uid, status)


def unpack_transitions(body: bytes) -> tuple[tuple[int, int, int], ...]:
    """The whole 9-byte records of `body` as (µs offset, uid, status)."""
    whole = len(body) - len(body) % _RECORD
    return tuple((int.from_bytes(body[i:i + 6], "little"), *struct.unpack_from("<HB", body, i + 6))
                 for i in range(0, whole, _RECORD))


class BtlogError(CosearchError):
    """A file that is not a FileLogger2 log, in one sentence."""


class BtlogWriter:
    """Writes a .btlog: the header at once, then each transition as it comes."""

    def __init__(self, path: str | Path, xml: str, first_timestamp_us: int) -> None:
        self.path = Path(path)
        if self.path.suffix != ".btlog":
            raise BtlogError(f"{self.path}: a FileLogger2 file must end in .btlog (Groot2 opens no other)")
        data = xml.encode("utf-8")
        self.first_timestamp_us = int(first_timestamp_us)
        self._file: BinaryIO | None = open(self.path, "xb")
        self._file.write(MAGIC + bytes([PROTOCOL]) + struct.pack("<i", len(data)) + data
                         + struct.pack("<q", self.first_timestamp_us))
        self.transitions = 0

    def add(self, offset_us: int, uid: int, status: int) -> None:
        """One transition, `offset_us` after the first time stamp."""
        if self._file is None:
            raise ValueError(f"{self.path}: the .btlog is closed")
        self._file.write(pack_transition(offset_us, uid, status))
        self.transitions += 1

    def flush(self) -> None:
        if self._file is not None:
            self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> "BtlogWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class Btlog:
    xml: str
    first_timestamp_us: int
    transitions: tuple[tuple[int, int, int], ...]    # (µs offset, uid, status)


def read_btlog(path: str | Path) -> Btlog:
    """The header, XML and transitions of a .btlog; BtlogError for anything else. A file
    cut inside its last transition (a killed writer) reads up to the last whole one."""
    path = Path(path)
    try:
        with open(path, "rb") as handle:
            head = handle.read(len(MAGIC) + 1 + 4)
            if len(head) < len(MAGIC) + 5 or head[:len(MAGIC)] != MAGIC:
                raise BtlogError(f"{path}: not a FileLogger2 .btlog (it does not start with {MAGIC.decode()})")
            if head[len(MAGIC)] != PROTOCOL:
                raise BtlogError(f"{path}: FileLogger2 protocol {head[len(MAGIC)]}, expected {PROTOCOL}")
            (size,) = struct.unpack("<i", head[-4:])
            if not 0 <= size <= MAX_XML_BYTES:
                raise BtlogError(f"{path}: its XML size field says {size} bytes, expected 0 to {MAX_XML_BYTES}")
            xml = handle.read(size)
            stamp = handle.read(8)
            if len(xml) != size or len(stamp) != 8:
                raise BtlogError(f"{path}: cut short inside its header")
            body = handle.read()
    except OSError as exc:
        raise BtlogError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    try:
        text = xml.decode("utf-8")
    except UnicodeDecodeError:
        raise BtlogError(f"{path}: its tree XML is not UTF-8") from None
    return Btlog(text, struct.unpack("<q", stamp)[0], unpack_transitions(body))
