"""The drone's attitude when a camera frame was captured.

The bottom camera's frames arrive 75-120 ms after capture (the AR.Drone's H.264 link) while
the navdata attitude is current. A tilted camera shifts the floor image by
focal_px * tan(tilt) (control.image_controller.level_pixel), so levelling a frame with
the attitude of the tick that received it corrects for the wrong tilt: at the ~4 Hz roll
oscillation of a braking drone a 117 ms lag is half a period, and the correction then
doubles the tilt's image shift instead of removing it, which a PID's derivative turns into
a limit cycle over the pad. `AttitudeHistory` keeps the last second of navdata attitudes
so a frame is levelled with the attitude at its own capture stamp.
"""

from __future__ import annotations

from collections import deque

Attitude = tuple[float, float]   # (roll, pitch), rad

HISTORY_NS = 1_000_000_000       # longer than any video delay (faults add at most a few 100 ms)


class AttitudeHistory:
    """(roll, pitch) by navdata stamp, one record() per received navdata; at() interpolates
    linearly between the two records around a stamp (the oldest or newest outside them)."""

    def __init__(self, keep_ns: int = HISTORY_NS) -> None:
        self.keep_ns = keep_ns
        self._samples: deque[tuple[int, Attitude]] = deque()

    def record(self, stamp_ns: int, attitude: Attitude) -> None:
        sample = (stamp_ns, (float(attitude[0]), float(attitude[1])))
        if self._samples and stamp_ns <= self._samples[-1][0]:
            if stamp_ns == self._samples[-1][0]:
                self._samples[-1] = sample     # a re-read of the same navdata
            return
        self._samples.append(sample)
        while len(self._samples) > 2 and self._samples[1][0] <= stamp_ns - self.keep_ns:
            self._samples.popleft()

    def at(self, stamp_ns: int) -> Attitude | None:
        """The attitude at `stamp_ns`, or None before anything was recorded."""
        if not self._samples:
            return None
        newer = self._samples[-1]
        if stamp_ns >= newer[0]:
            return newer[1]
        for older in reversed(self._samples):
            if older[0] <= stamp_ns:
                (t0, a0), (t1, a1) = older, newer
                w = (stamp_ns - t0) / (t1 - t0)
                return (a0[0] + w * (a1[0] - a0[0]), a0[1] + w * (a1[1] - a0[1]))
            newer = older
        return self._samples[0][1]
