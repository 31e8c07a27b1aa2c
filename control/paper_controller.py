"""The paper's controller (Konam et al. 2016, section 3.1, equations 1-4), as published.

    error_x = target_x - current_x                   (1)
    error_y = target_y - current_y                   (2)
    vel_x   = k * error_y                            (3)
    vel_y   = k * error_x                            (4)

with k = 0.0005 and the drone at the image centre (320, 180). In the image v points down
and u right, while vel_x is forward and vel_y left, so "move toward the marker" needs
vel_x = -k * error_y and vel_y = -k * error_x (ARCHITECTURE.md keeps the paper's gain and its
rule and states the sign). Inside the hover threshold (50 px) the command is zero: the
firmware hovers. An imagined marker is flown by the same law (section 3.2: its error stays
constant, so the velocity does).
"""

from __future__ import annotations

import math
from typing import Optional

from control.command import VelocityCommand
from control.image_controller import ControllerGains, ControlTerms, PixelPoint


class PaperController:
    """Equations 1-4: a P law on the pixel error, zero inside the hover threshold.

    Same interface as PidController (command, within_threshold, error_px, reset,
    gains, terms); only gains.kp, threshold_px, max_command and centre are used."""

    def __init__(self, gains: ControllerGains) -> None:
        self.gains = gains
        self.terms = ControlTerms()

    def reset(self) -> None:
        """A P law has no memory."""
        self.terms = ControlTerms()

    def error_px(self, target_uv: PixelPoint) -> tuple[float, float]:
        """Equations 1-2: (error_x, error_y) = target - current, pixels."""
        return (float(target_uv[0]) - self.gains.centre[0], float(target_uv[1]) - self.gains.centre[1])

    def within_threshold(self, target_uv: PixelPoint) -> bool:
        return math.hypot(*self.error_px(target_uv)) <= self.gains.threshold_px

    def command(self, target_uv: Optional[PixelPoint], dt_s: float, altitude_m: Optional[float] = None, *,
                imagined: bool = False, attitude: Optional[tuple[float, float]] = None,
                velocity: Optional[tuple[float, float]] = None,
                hover_px: Optional[float] = None) -> VelocityCommand:
        """The command for this frame; dt_s, altitude_m, imagined, attitude and velocity do not enter
        the paper's law (they are the interface's). None hovers. hover_px: this frame's hover
        radius instead of the threshold (a scaled error's, control.descent)."""
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"dt_s must be a positive finite number of seconds, got {dt_s!r}")
        if target_uv is None:
            return VelocityCommand.hover()
        error_x, error_y = self.error_px(target_uv)
        if not (math.isfinite(error_x) and math.isfinite(error_y)):
            raise ValueError(f"target_uv must be finite pixels, got {target_uv!r}")
        if math.hypot(error_x, error_y) <= (self.gains.threshold_px if hover_px is None else hover_px):
            self.terms = ControlTerms()
            return VelocityCommand.hover()
        k = self.gains.kp
        vel_x = -k * error_y + 0.0      # (3), forward; + 0.0: no -0.0 in logs
        vel_y = -k * error_x + 0.0      # (4), left
        # A normalised command cannot exceed 1: scale the pair, keeping its direction.
        peak, limit = max(abs(vel_x), abs(vel_y)), self.gains.max_command
        saturated = peak > limit
        if saturated:
            vel_x = max(-limit, min(limit, vel_x * limit / peak))
            vel_y = max(-limit, min(limit, vel_y * limit / peak))
        self.terms = ControlTerms(p=(vel_x, vel_y), saturated=saturated)
        return VelocityCommand(vx=vel_x, vy=vel_y)
