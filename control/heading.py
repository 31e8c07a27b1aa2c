"""Frames that differ by a heading: a vector or a velocity command seen from the take-off
frame and from the drone's body after it yawed (counter-clockwise angles, FLU).

A rotation by exactly 0 returns its input unchanged, so a mission that never yaws flies
the very same floats as before heading-aware legs existed (logs replay bit for bit)."""

from __future__ import annotations

import math

from control.command import VelocityCommand


def rotate(forward: float, left: float, angle_rad: float) -> tuple[float, float]:
    """(forward, left) rotated counter-clockwise by `angle_rad`: a body-frame vector of a
    drone yawed by `angle_rad`, expressed in the frame it yawed from."""
    if angle_rad == 0.0:
        return forward, left
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return c * forward - s * left, s * forward + c * left


def rotate_command(command: VelocityCommand, angle_rad: float) -> VelocityCommand:
    """`command`'s horizontal part (vx forward, vy left) rotated by `angle_rad`; climb and
    yaw rate unchanged."""
    if angle_rad == 0.0:
        return command
    vx, vy = rotate(command.vx, command.vy, angle_rad)
    return VelocityCommand(vx, vy, command.vz, command.yaw_rate)


def heading_change(yaw_rad: float, reference_rad: float) -> float:
    """`yaw_rad` - `reference_rad` wrapped to [-pi, pi]; exactly 0 when they are equal."""
    return 0.0 if yaw_rad == reference_rad else math.remainder(yaw_rad - reference_rad, math.tau)
