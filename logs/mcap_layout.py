"""An MCAP file's top-level record layout, read by record headers only: where the last
record that fits in a cut file ends (a killed writer leaves a chunk with a placeholder
length), and a reader bounded to that salvageable prefix."""

from __future__ import annotations

import io
import os
import struct
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from mcap.opcode import Opcode

from logs.errors import LogError

__all__ = ["MAGIC", "FOOTER_LEN", "Bounded", "walk_records", "complete_prefix"]

MAGIC = b"\x89MCAP0\r\n"
FOOTER_LEN = 1 + 8 + 8 + 8 + 4     # opcode, length, summary_start, summary_offset_start, crc


class Bounded(io.RawIOBase):
    """The first `limit` bytes of a file: the salvageable part of a truncated log."""

    def __init__(self, handle: Any, limit: int) -> None:
        self._handle, self._left = handle, limit

    def readable(self) -> bool:
        return True

    def read(self, size: int = -1) -> bytes:
        if size is None or size < 0 or size > self._left:
            size = self._left
        data = self._handle.read(size)
        self._left -= len(data)
        return data

    def readinto(self, buffer: Any) -> int:
        data = self.read(len(buffer))
        buffer[:len(data)] = data
        return len(data)


def walk_records(path: str | Path) -> Iterator[tuple[int, int, int]]:
    """(offset, opcode, length) of every top-level record that fits in the file, up to and
    including the footer. Reads record headers only (seeking), so it is cheap on large
    files. A chunk still being written when the process died has a placeholder length that
    runs past the end of the file: the walk stops before it."""
    size = os.path.getsize(path)
    with open(path, "rb") as f:
        if f.read(8) != MAGIC:
            raise LogError(f"{path}: not an MCAP file (bad magic)")
        offset = 8
        while offset + 9 <= size:
            f.seek(offset)
            opcode, length = struct.unpack("<BQ", f.read(9))
            if offset + 9 + length > size:
                return
            yield offset, opcode, length
            offset += 9 + length
            if opcode == Opcode.FOOTER:
                return


def complete_prefix(path: str | Path) -> tuple[int, bool]:
    """(bytes up to the end of the last record that fits in the file, footer seen)."""
    end, footer = 8, False
    for offset, opcode, length in walk_records(path):
        end = offset + 9 + length
        footer = opcode == Opcode.FOOTER
    return end, footer
