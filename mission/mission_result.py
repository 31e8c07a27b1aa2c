"""What a mission's result holds (result.json, `cosearch run`'s summary, a sweep's row):
MissionResult, and the context's milestones and area visits in seconds from the start."""

from __future__ import annotations

import signal
from dataclasses import asdict, dataclass, field


@dataclass
class MissionResult:
    status: str                       # succeeded | not_found | incomplete | failed | timeout | aborted
    reason: str
    found: bool
    target_seen_px: tuple[float, float] | None
    target_seen_s: float | None
    target_seen_m: tuple[float, float] | None     # sim: where the drone was (ground truth)
    centred: bool
    landed: bool
    landed_on_cobot: bool | None
    landing_error_m: float | None
    mission_time_s: float
    ticks: int
    wall_time_s: float
    real_time_factor: float
    path_length_m: float | None
    tree_status: str
    commands_conflicting: int = 0
    events: list[dict] = field(default_factory=list)
    areas: list[dict] = field(default_factory=list)      # every area visit, in order (AreaVisit)
    found_in: str | None = None                           # the area the target was located in
    target_map_m: tuple[float, float] | None = None       # where the mission put it on the map
    target_true_m: tuple[float, float] | None = None      # sim: where it really is
    target_true_area: str | None = None                   # sim: the area it really lies in
    target_map_error_m: float | None = None
    target_located_s: float | None = None                 # when it was put on the map
    stopped_by: str | None = None                         # the signal that stopped the mission (SIGTERM, ...)
    coverage: list[dict] = field(default_factory=list)    # per search area: floor seen (mission.coverage)
    took_off_s: float | None = None                       # the first TakeOff succeeded
    land_commanded_s: float | None = None                 # the first Land commanded the landing
    # marker -> [started, centred] of each centring on it, and how long each took (s)
    centrings: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    centring_s: dict[str, list[float]] = field(default_factory=dict)

    @property
    def exit_code(self) -> int:
        """0 succeeded, 1 did not; 128 + the signal's number when a signal stopped it (130
        SIGINT, 143 SIGTERM, 129 SIGHUP), as a shell reports it."""
        if self.stopped_by is not None:
            return 128 + int(getattr(signal, self.stopped_by))
        return 0 if self.status == "succeeded" else 1

    def to_dict(self) -> dict:
        return asdict(self)


def milestones_dict(milestones, start_ns: int) -> dict:
    """The context's milestones for MissionResult: seconds from the mission start."""
    def since(ns: int | None) -> float | None:
        return None if ns is None else (ns - start_ns) * 1e-9

    centrings = {marker: [(since(a), since(b)) for a, b in spans] for marker, spans in milestones.centrings.items()}
    return {"took_off_s": since(milestones.took_off_ns), "land_commanded_s": since(milestones.land_commanded_ns),
            "centrings": centrings,
            "centring_s": {marker: [(b - a) * 1e-9 for a, b in spans] for marker, spans in milestones.centrings.items()}}


def visit_dict(visit, start_ns: int) -> dict:
    """One AreaVisit for result.json: times in seconds from the mission start."""
    return {"area": visit.area, "outcome": visit.outcome,
            "start_s": (visit.start_ns - start_ns) * 1e-9,
            "end_s": (visit.end_ns - start_ns) * 1e-9 if visit.end_ns is not None else None,
            "drive_s": visit.drive_s, "charge_s": visit.charge_s, "flight_s": visit.flight_s,
            "search_s": visit.search_s, "battery_start_pct": visit.battery_start_pct,
            "battery_end_pct": visit.battery_end_pct,
            "coverage_pct": None if visit.coverage_pct is None else round(visit.coverage_pct, 2),
            "cut_short_by": visit.cut_short_by}
