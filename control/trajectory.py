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


def leg_segment(leg: Leg, speed: SpeedModel) -> Segment:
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
    def from_legs(cls, legs: Iterable[Leg], speed: SpeedModel) -> "Trajectory":
        """The trajectory a leg list is planned to fly (one segment per leg)."""
        return cls(leg_segment(leg, speed) for leg in legs)

    def record(self, command: VelocityCommand, dt_s: float) -> None:
        """Log the command sent this tick, held for dt_s seconds."""
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"dt_s must be a positive finite number of seconds, got {dt_s!r}")
        self._append(command, float(dt_s))

    def record_leg(self, leg: Leg, speed: SpeedModel) -> None:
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

    def end_velocity(self, speed: SpeedModel) -> tuple[float, float]:
        """(forward, left) velocity the linear model predicts at the end of the record,
        starting from rest: the tilt (time constant tilt_tau) leads the velocity (1/drag)."""
        d, a = speed.drag, 1.0 / speed.tilt_tau
        state = [[0.0, 0.0], [0.0, 0.0]]    # per axis: (tilt speed p, velocity v)
        for seg in self._segments:
            t = seg.duration_s
            if seg.command.is_hover:         # the firmware brakes: everything decays
                brake = math.exp(-t / speed.hover_tau)
                state = [[p * brake, v * brake] for p, v in state]
                continue
            for axis, command in enumerate((seg.command.vx, seg.command.vy)):
                target = speed.steady_speed(command)
                p0, v0 = state[axis]
                # p' = a (target - p);  v' = d (p - v): exact solution over the segment.
                c = d * (p0 - target) / (d - a)
                state[axis] = [target + (p0 - target) * math.exp(-a * t),
                               target + (v0 - target - c) * math.exp(-d * t) + c * math.exp(-a * t)]
        return state[0][1], state[1][1]

    def reversed_braking(self, speed: SpeedModel) -> "Trajectory":
        """The way home for a drone whose flights end in firmware hover (ardrone_autonomy:
        an all-zero command brakes on optical flow).

        Exact time reversal returns to the start only if the drone coasts freely after both
        flights. Hover braking cuts each flight short by brake_shortfall_s x its final
        velocity, so the first reversed segment is shortened by what the outbound flight
        lost and the last one lengthened by what the way back will lose (each projected on
        the segment's direction). Horizontal motion without yaw; other records reverse
        exactly (reversed())."""
        rev = list(self.without_hover().reversed().segments)
        if not rev or any(seg.command.yaw_rate or seg.command.vz for seg in rev):
            return Trajectory(rev)
        lag = speed.brake_shortfall_s
        # The outbound flight stopped short by lag x v_f (v_f: its velocity when the hover
        # began): the first long reversed segments, which head back, fly that much less.
        # The way back will stop short by lag x v_r: the last long ones fly that much more.
        v_f = self.end_velocity(speed)
        rev = _absorb(rev, _long_segments(rev, range(len(rev))), (lag * v_f[0], lag * v_f[1]), speed, lag)
        v_r = Trajectory(rev).end_velocity(speed)
        rev = _absorb(rev, _long_segments(rev, range(len(rev) - 1, -1, -1)), (lag * v_r[0], lag * v_r[1]),
                      speed, lag)
        return Trajectory(rev)

    def without_hover(self) -> "Trajectory":
        """The record with hover segments dropped: they move nothing, so flying them back
        would only add time (and drift) to the way home."""
        return Trajectory(seg for seg in self._segments if not seg.command.is_hover)

    def truncated(self, undone_s: float) -> "Trajectory":
        """The record with its last `undone_s` seconds removed: what is left to fly back
        after part of the reversed trajectory has been played."""
        kept: list[Segment] = []
        remaining = max(0.0, self.duration_s - undone_s)
        for seg in self._segments:
            if remaining <= 1e-12:
                break
            kept.append(Segment(seg.command, min(seg.duration_s, remaining)))
            remaining -= kept[-1].duration_s
        return Trajectory(kept)

    def reversed_legs(self, speed: SpeedModel) -> list[Leg]:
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

    def polyline(self, speed: SpeedModel) -> np.ndarray:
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

    def displacement(self, speed: SpeedModel) -> tuple[float, float]:
        """Estimated (forward, left) metres from the start to the end of the record."""
        end = self.polyline(speed)[-1]
        return (float(end[0]), float(end[1]))


def _long_segments(segments: Sequence[Segment], order: Iterable[int], min_s: float = 1.0) -> list[int]:
    """The first two indices (in `order`) of segments long enough to reach speed."""
    return [i for i in order if segments[i].duration_s >= min_s][:2]


def _absorb(segments: list[Segment], indices: Sequence[int], displacement: tuple[float, float],
            speed: SpeedModel, lag_s: float) -> list[Segment]:
    """Change the durations of segments[indices] so the flight moves `displacement` more
    (steady-state speeds, least squares). A correction is never more than twice the
    braking lag, and durations never go below zero."""
    picked = list(dict.fromkeys(i for i in indices if 0 <= i < len(segments)))
    if not picked or lag_s <= 0.0:
        return segments
    columns = np.array([[speed.steady_speed(segments[i].command.vx) for i in picked],
                        [speed.steady_speed(segments[i].command.vy) for i in picked]])
    if len(picked) == 2 and abs(np.linalg.det(columns)) < 1e-9 * max(1e-12, np.abs(columns).max() ** 2):
        picked, columns = picked[:1], columns[:, :1]
    deltas, *_ = np.linalg.lstsq(columns, np.asarray(displacement, float), rcond=None)
    out = list(segments)
    for i, delta in zip(picked, deltas):
        delta = max(-2.0 * lag_s, min(2.0 * lag_s, float(delta)))
        out[i] = Segment(out[i].command, max(0.0, out[i].duration_s + delta))
    return out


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

    @property
    def played_s(self) -> float:
        """Time played so far over all segments."""
        done = sum(seg.duration_s for seg in self.segments[:self._index])
        return float(done + (self._elapsed if not self.done else 0.0))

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
