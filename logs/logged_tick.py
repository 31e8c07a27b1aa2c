"""What logs.reader gives back: one tick as the log holds it (LoggedTick) and a log's
summary (LogInfo, `cosearch log info`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from control import VelocityCommand
from logs import messages as m
from perception import Detection
from robots.interfaces import AccessUnit, CoBotStatus, LinkStatus, NavData, Observation
from robots.video import is_self_contained_keyframe


@dataclass(frozen=True)
class LoggedTick:
    """One tick as the log holds it: what the tree saw and what it did."""

    index: int
    stamp_ns: int                      # mission clock of the tick (the messages' log_time)
    frame: np.ndarray | None           # the exact frame (BGR uint8) or None (dropped, or not decoded)
    frame_state: str                   # logged | repeated | dropped | not_logged (format 1.x light mode)
    frame_stamp_ns: int                # the observation's stamp (capture time of the frame)
    navdata: NavData
    cobot_status: CoBotStatus
    command: VelocityCommand
    source: str                        # the node that issued the command ("runner": hover)
    tree_status: m.TreeStatus
    detections: dict[str, tuple[Detection, ...]]
    truth: Any = None                  # robots.sim.simulator.GroundTruth in simulation
    events: tuple[tuple[int, str, str], ...] = ()     # (level, node, text) of /log
    link: LinkStatus = LinkStatus()    # the link ages the supervisor saw (live backends)
    video: tuple[bytes, ...] = ()      # the tick's H.264 access units, as logged
    looked: bool = True                # a leaf looked at the frame (else `detections` is empty)
    # Each StateChart node's transitions on the tick: ((chart, event, source, target), ...).
    chart_transitions: tuple[tuple[str, str, str, str], ...] = ()
    # "tree", or "landing": a tick of the runner's safety landing after the tree stopped
    # (its tree_status is the tree's last), `landing_reason` saying why.
    phase: str = "tree"
    landing_reason: str = ""

    @property
    def observation(self) -> Observation:
        """The Observation the tree read on this tick (for a replay drone)."""
        return Observation(self.frame, self.frame_stamp_ns, self.navdata,
                           tuple(AccessUnit(u, is_self_contained_keyframe(u)) for u in self.video))


@dataclass
class LogInfo:
    path: str
    size_bytes: int
    indexed: bool                       # summary + footer present (a cleanly closed file)
    truncated: bool                     # cut short: read up to its last complete record
    ticks: int                          # complete ticks in the file
    start_ns: int | None
    end_ns: int | None
    topics: dict[str, int]              # topic -> messages
    schemas: dict[str, str]             # topic -> schema name
    metadata: dict[str, dict[str, str]]
    attachments: list[str]
    result: dict[str, Any] | None = None
    replayable: bool = True
    incomplete_ticks: int = 0           # trailing ticks with part of their messages (truncated)
    notes: list[str] = field(default_factory=list)
    landing_ticks: int = 0              # ticks of the runner's safety landing, after the tree's (not in `ticks`)

    @property
    def duration_s(self) -> float:
        if self.start_ns is None or self.end_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) * 1e-9

    def to_dict(self) -> dict[str, Any]:
        return {"path": self.path, "size_bytes": self.size_bytes, "indexed": self.indexed,
                "truncated": self.truncated, "ticks": self.ticks, "duration_s": self.duration_s,
                "topics": self.topics, "schemas": self.schemas, "metadata": self.metadata,
                "attachments": self.attachments, "result": self.result, "replayable": self.replayable,
                "incomplete_ticks": self.incomplete_ticks, "landing_ticks": self.landing_ticks, "notes": self.notes}
