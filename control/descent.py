"""Gain scheduling for centring on the way down: the paper's k was tuned at 1 m.

Pixels per metre grow as the drone descends (f / altitude), so a P law on pixel error has a
loop gain that grows with 1 / altitude and oscillates low down. Below the reference
altitude the error is fed to the controller as it would look from the reference altitude,
and so is the success threshold, which the paper's law hovers inside:

    e_scaled = e * altitude / reference_altitude
    hover_scaled = threshold * altitude / reference_altitude

(the controller then hovers exactly where the marker is within the threshold; with the
unscaled hover radius it parked the drone up to threshold / scale out, beyond the leaf's
success radius, where a steady drift held it: object_search's slow centrings).

A marker that then sits still outside the success threshold for `stuck_s` (the scaled
error inside the controller's hover band, the firmware's brake holding the drone there)
gets one frame on the unscaled error, so the drone cannot park in that band.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

PixelPoint = tuple[float, float]

REFERENCE_ALTITUDE_M = 1.0     # the altitude the paper flew and tuned k = 0.0005 at


@dataclass(frozen=True)
class DescentGains:
    reference_altitude_m: float = REFERENCE_ALTITUDE_M
    min_altitude_m: float = 0.1     # below this the scale stops shrinking
    stuck_s: float = 1.0            # this long still outside the threshold means stuck
    still_px: float = 2.0           # "still": within this many pixels of one place


class DescentScaling:
    """Scales a marker's pixel error by altitude / reference altitude during a descent,
    one call per camera frame; state: where the marker has stayed still, and for how long."""

    def __init__(self, gains: DescentGains = DescentGains()) -> None:
        self.gains = gains
        self._still: PixelPoint | None = None
        self._still_s = 0.0

    def aim(self, marker_uv: PixelPoint, centre: PixelPoint, altitude_m: float, threshold_px: float,
            dt_s: float) -> tuple[PixelPoint, float]:
        """The pixel to hand the controller this frame and its hover radius (marker_uv
        and threshold_px themselves above the reference altitude or when the marker is
        stuck outside the threshold)."""
        g = self.gains
        error = math.hypot(marker_uv[0] - centre[0], marker_uv[1] - centre[1])
        stuck = self._stuck(marker_uv, error > threshold_px, dt_s)
        if altitude_m >= g.reference_altitude_m or stuck:
            return marker_uv, threshold_px
        scale = max(altitude_m, g.min_altitude_m) / g.reference_altitude_m
        scaled = (centre[0] + (marker_uv[0] - centre[0]) * scale, centre[1] + (marker_uv[1] - centre[1]) * scale)
        return scaled, threshold_px * scale

    def _stuck(self, uv: PixelPoint, outside: bool, dt_s: float) -> bool:
        if not outside:
            self._still, self._still_s = None, 0.0
            return False
        g = self.gains
        if self._still is None or abs(uv[0] - self._still[0]) > g.still_px or abs(uv[1] - self._still[1]) > g.still_px:
            self._still, self._still_s = uv, 0.0
            return False
        self._still_s += dt_s
        return self._still_s >= g.stuck_s - 1e-9
