"""What was actually flown, and the way home: the paper's "reversing the trajectory of
imagined target points" (section 4.3).

A Trajectory is the list of commands sent, each held for its duration, recorded every tick,
including the motion while centring on a marker. Consecutive identical commands merge into
one Segment to keep the record small (an imagined-target leg is one segment).

Reversal is exact time reversal of the record: segments in reverse order, each with every
axis negated (vx, vy, vz, yaw_rate) and the same duration. Negating yaw_rate too means each
reversed segment is flown with the heading the drone had when it flew the original, so the
negated body velocity is the negated floor velocity even if the drone yawed. For a drone
that starts and ends at rest, a linear velocity model returns exactly to the start whatever
the order; the order matters only through the small sin(tilt) nonlinearity, and replaying in
reverse order retraces the path (the home marker is met where it was left).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Optional, Sequence

import numpy as np

from control.command import VelocityCommand
from control.patterns import Leg
from control.speed import SpeedModel


@dataclass(frozen=True)
class Segment:
    """A command held for duration_s seconds."""

    command: VelocityCommand
    duration_s: float

    def __post_init__(self) -> None:
        value = float(self.duration_s)
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"Segment.duration_s must be a non-negative finite number, got {self.duration_s!r}")
        object.__setattr__(self, "duration_s", value)

    def reversed(self) -> "Segment":
        c = self.command
        # +0.0 so a zero axis stays 0.0 rather than -0.0.
        return Segment(VelocityCommand(-c.vx + 0.0, -c.vy + 0.0, -c.vz + 0.0, -c.yaw_rate + 0.0), self.duration_s)


def leg_segment(leg: Leg, speed: SpeedModel = SpeedModel()) -> Segment:
    """The command an imagined-target leg flies (paper P law, speed.k_per_px) and its duration."""
    c = speed.command_for_offset(leg.offset_px)
    fx, fy = leg.unit
    return Segment(VelocityCommand(c * fx + 0.0, c * fy + 0.0), leg.duration(speed))


class Trajectory:
    """An append-only record of (command, duration), merged into segments."""

    def __init__(self, segments: Iterable[Segment] = ()) -> None:
        self._segments: list[Segment] = []
        for seg in segments:
            self._append(seg.command, seg.duration_s)

    @classmethod
    def from_legs(cls, legs: Iterable[Leg], speed: SpeedModel = SpeedModel()) -> "Trajectory":
        """The trajectory a leg list is planned to fly (one segment per leg)."""
        return cls(leg_segment(leg, speed) for leg in legs)

    def record(self, command: VelocityCommand, dt_s: float) -> None:
        """Log the command sent this tick, held for dt_s seconds."""
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"dt_s must be a positive finite number of seconds, got {dt_s!r}")
        self._append(command, float(dt_s))

    def record_leg(self, leg: Leg, speed: SpeedModel = SpeedModel()) -> None:
        seg = leg_segment(leg, speed)
        self._append(seg.command, seg.duration_s)

    def clear(self) -> None:
        self._segments.clear()

    def _append(self, command: VelocityCommand, duration_s: float) -> None:
        if duration_s <= 0:
            return
        if self._segments and self._segments[-1].command == command:
            last = self._segments[-1]
            self._segments[-1] = Segment(command, last.duration_s + duration_s)
        else:
            self._segments.append(Segment(command, duration_s))

    @property
    def segments(self) -> tuple[Segment, ...]:
        return tuple(self._segments)

    def __len__(self) -> int:
        return len(self._segments)

    @property
    def duration_s(self) -> float:
        return float(sum(s.duration_s for s in self._segments))

    def reversed(self) -> "Trajectory":
        """The way home: reverse order, every axis negated, same durations."""
        return Trajectory(seg.reversed() for seg in reversed(self._segments))

    def reversed_legs(self, speed: SpeedModel = SpeedModel()) -> list[Leg]:
        """The way home as imagined-target legs (for FlyLeg-style playback).

        Each reversed segment becomes a leg toward its command's direction, with the offset
        that makes the P law command the same magnitude (offset = |c| / k_per_px) and the
        same duration. Zero-command (hover) segments are dropped: an imagined leg cannot
        hover, and hovering contributes no steady-state displacement. Only horizontal,
        non-yawing records can be expressed as legs; use reversed() for exact replay.
        """
        legs = []
        for seg in self.reversed().segments:
            c = seg.command
            if c.yaw_rate != 0.0 or c.vz != 0.0:
                raise ValueError("reversed_legs() needs a record without yaw or climb; use reversed() to replay it")
            magnitude = math.hypot(c.vx, c.vy)
            if magnitude == 0.0:
                continue
            legs.append(
                Leg(math.atan2(c.vy, c.vx), duration_s=seg.duration_s, offset_px=magnitude / speed.k_per_px)
            )
        return legs

    def polyline(self, speed: SpeedModel = SpeedModel()) -> np.ndarray:
        """Estimated positions at segment boundaries, shape (len + 1, 2), (forward, left)
        metres in the body frame at the start, flying each axis at its steady-state speed
        (transients are ignored; they cancel once the drone is at rest again)."""
        points = np.zeros((len(self._segments) + 1, 2))
        heading = 0.0
        for i, seg in enumerate(self._segments):
            c = seg.command
            v_body = np.array([speed.steady_speed(c.vx), speed.steady_speed(c.vy)])
            omega = c.yaw_rate * speed.max_yaw_rate
            t = seg.duration_s
            if omega == 0.0:
                ch, sh = math.cos(heading), math.sin(heading)
                integral = t * np.array([[ch, -sh], [sh, ch]])
            else:
                # Integral of the rotation R(heading + omega * s) for s in [0, t].
                def anti(a: float) -> np.ndarray:
                    return np.array([[math.sin(a), math.cos(a)], [-math.cos(a), math.sin(a)]])

                integral = (anti(heading + omega * t) - anti(heading)) / omega
            points[i + 1] = points[i] + integral @ v_body
            heading += omega * t
        return points

    def displacement(self, speed: SpeedModel = SpeedModel()) -> tuple[float, float]:
        """Estimated (forward, left) metres from the start to the end of the record."""
        end = self.polyline(speed)[-1]
        return (float(end[0]), float(end[1]))


class SegmentPlayer:
    """Plays segments one tick at a time: step(dt_s) -> command for the next dt_s, or None
    when finished. Fractions of a tick carry over so total time matches the record."""

    def __init__(self, segments: Sequence[Segment] | Trajectory) -> None:
        self.segments: tuple[Segment, ...] = (
            segments.segments if isinstance(segments, Trajectory) else tuple(segments)
        )
        self.reset()

    def reset(self) -> None:
        self._index = 0
        self._elapsed = 0.0
        self._carry = 0.0

    @property
    def done(self) -> bool:
        return self._index >= len(self.segments)

    @property
    def index(self) -> int:
        return self._index

    @property
    def elapsed_s(self) -> float:
        """Time played in the current segment."""
        return self._elapsed

    def step(self, dt_s: float) -> Optional[VelocityCommand]:
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"dt_s must be a positive finite number of seconds, got {dt_s!r}")
        while not self.done and self._elapsed + self._carry + dt_s / 2 >= self.segments[self._index].duration_s:
            self._carry = self._elapsed + self._carry - self.segments[self._index].duration_s
            self._index += 1
            self._elapsed = 0.0
        if self.done:
            return None
        self._elapsed += dt_s
        return self.segments[self._index].command
