"""Groot2's wire protocol as BehaviorTree.CPP 4.10 speaks it
(include/behaviortree_cpp/loggers/groot2_protocol.h, src/loggers/groot2_publisher.cpp):
pure encoding and decoding, no sockets.

Every exchange is a ZeroMQ multipart request and reply on a REP socket; breakpoint
notices go out on a PUB socket at the next port. The first frame of a request is its
6-byte header: protocol (uint8, 2), type (one ASCII letter), a request id (uint32 LE).
A reply's first frame is the request's header (protocol forced to 2) plus the server's
16-byte tree UUID; its second frame, when there is one, is the body. A request that cannot
be served is answered ["error", one sentence] instead.
"""

from __future__ import annotations

import json
import random
import struct
from dataclasses import dataclass
from enum import Enum
from typing import Any

from logs.btlog import pack_transition
from robots.errors import CosearchError

__all__ = ["PROTOCOL_ID", "RequestType", "RequestHeader", "ProtocolError", "Hook", "reply_header",
           "tree_uuid", "transitions_body", "STATUS_NAMES", "status_of"]

PROTOCOL_ID = 2
REQUEST_HEADER_SIZE = 6
REPLY_HEADER_SIZE = 22


class RequestType(Enum):
    FULLTREE = "T"            # the tree's XML (with _uid and _fullpath) and its TreeNodesModel
    STATUS = "S"              # the status buffer: (uid uint16, status uint8) per node
    BLACKBOARD = "B"          # body "name;name": MessagePack of {name: {key: value}}
    HOOK_INSERT = "I"         # body: a hook, or a list of hooks, as JSON
    HOOK_REMOVE = "R"         # body: {"uid", "position"}
    BREAKPOINT_REACHED = "N"  # published: a breakpoint holds the tick at node uid
    BREAKPOINT_UNLOCK = "U"   # body: {"uid", "position", "desired_status", "remove_when_done"}
    HOOKS_DUMP = "D"          # the hooks, as a JSON list
    REMOVE_ALL_HOOKS = "A"
    DISABLE_ALL_HOOKS = "X"
    TOGGLE_RECORDING = "r"    # body "start" (replies the wall time in µs) or "stop"
    GET_TRANSITIONS = "t"     # the transitions recorded since the last call, 9 bytes each


class ProtocolError(CosearchError):
    """A request that cannot be served; its text is the error reply's second frame."""


@dataclass(frozen=True)
class RequestHeader:
    type: RequestType
    unique_id: int
    protocol: int = PROTOCOL_ID

    def pack(self) -> bytes:
        return struct.pack("<BBI", self.protocol, ord(self.type.value), self.unique_id)

    @classmethod
    def unpack(cls, frame: bytes) -> "RequestHeader":
        if len(frame) != REQUEST_HEADER_SIZE:
            raise ProtocolError("wrong request header")
        protocol, letter, unique_id = struct.unpack("<BBI", frame)
        try:
            kind = RequestType(chr(letter))
        except ValueError:
            raise ProtocolError("Request not recognized") from None
        return cls(kind, unique_id, protocol)


def reply_header(request: RequestHeader, uuid: bytes) -> bytes:
    """The reply's first frame: the request's header, protocol 2, then the tree UUID."""
    return RequestHeader(request.type, request.unique_id).pack() + uuid


def tree_uuid(rng: random.Random) -> bytes:
    """16 random bytes with the version (4) and variant (10) bits BT.CPP sets."""
    out = bytearray(rng.getrandbits(8) for _ in range(16))
    out[8] = (out[8] & 0xBF) | 0x80
    out[6] = (out[6] & 0x4F) | 0x40
    return bytes(out)


def transitions_body(transitions: list[tuple[int, int, int]]) -> bytes:
    """GET_TRANSITIONS' body: the .btlog's 9-byte records (µs since the recording began,
    uid, new status), one a transition."""
    return b"".join(pack_transition(*t) for t in transitions)


STATUS_NAMES = {"IDLE": 0, "RUNNING": 1, "SUCCESS": 2, "FAILURE": 3, "SKIPPED": 4}


def status_of(text: Any, field: str) -> int:
    """A status named in a hook's JSON (BT.CPP convertFromString<NodeStatus>)."""
    if not isinstance(text, str) or text not in STATUS_NAMES:
        raise ProtocolError(f"{field}: expected one of {', '.join(STATUS_NAMES)}, got {text!r}")
    return STATUS_NAMES[text]


@dataclass
class Hook:
    """A breakpoint (mode 0: the tick waits at the node until Groot2 unlocks it) or a
    replacement (mode 1: the node returns `desired_status` without running), before
    (position 0) or after (1) the node's tick. `once`: removed after it fired."""

    uid: int
    position: int = 0
    mode: int = 0
    enabled: bool = True
    once: bool = False
    desired_status: int = STATUS_NAMES["SKIPPED"]
    ready: bool = False        # an unlocked breakpoint

    @classmethod
    def from_json(cls, data: Any) -> "Hook":
        if not isinstance(data, dict):
            raise ProtocolError("a hook is a JSON object")
        try:
            hook = cls(uid=_int(data["uid"], "uid", 0, 0xFFFF), position=_int(data["position"], "position", 0, 1),
                       mode=_int(data["mode"], "mode", 0, 1), enabled=_bool(data["enabled"], "enabled"),
                       once=_bool(data["once"], "once"),
                       desired_status=status_of(data["desired_status"], "desired_status"))
        except KeyError as exc:
            raise ProtocolError(f"a hook needs the field {exc.args[0]!r}") from None
        return hook

    def update(self, other: "Hook") -> None:
        self.position, self.mode, self.enabled, self.once = other.position, other.mode, other.enabled, other.once
        self.desired_status = other.desired_status

    def to_json(self) -> dict[str, Any]:
        name = next(k for k, v in STATUS_NAMES.items() if v == self.desired_status)
        return {"enabled": self.enabled, "uid": self.uid, "mode": self.mode, "once": self.once,
                "desired_status": name, "position": self.position}


def _int(value: Any, field: str, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ProtocolError(f"{field}: expected an integer from {low} to {high}, got {value!r}")
    return value


def _bool(value: Any, field: str) -> bool:
    if not isinstance(value, bool):
        raise ProtocolError(f"{field}: expected true or false, got {value!r}")
    return value


def parse_json(frame: bytes) -> Any:
    try:
        return json.loads(frame.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise ProtocolError(f"the request's body is not JSON ({exc})") from None
