"""Perception speed on one core, 640x360 synthetic bottom-camera frames.

Targets: colour detection of the paper's two markers (target pink + home blue, one shared HSV
conversion) <= 1 ms per frame; visual odometry <= 3 ms per frame; fiducial detection (one
AprilTag 36h11 pad) <= 10 ms per frame, a third of the 33 ms frame period at 30 Hz. Medians
over >= 300 distinct frames with markers in view (the expensive case; an empty view is also
reported).

Run alone with ``python -m bench.bench_perception``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import cv2
import numpy as np

from perception import FiducialDetector, Vision, VisualOdometry
from perception import synthetic as sy

FRAMES = 300
PINK = (180, 105, 255)
BLUE = (200, 80, 20)


def _median_ms(fn: Callable[[int, np.ndarray], object], frames: Sequence[np.ndarray]) -> float:
    fn(-1, frames[0])  # warm-up (allocations, first-call dispatch)
    times = []
    for i, f in enumerate(frames):
        t0 = time.perf_counter()
        fn(i, f)
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e3)


def _marker_frames(rng: np.random.Generator, n: int, markers: bool) -> list[np.ndarray]:
    out = []
    for i in range(n):
        f = sy.floor(sy.FLOOR_KINDS[i % len(sy.FLOOR_KINDS)], rng)
        if markers:
            sy.draw_disc(f, (float(rng.uniform(60, 580)), float(rng.uniform(60, 300))), float(rng.uniform(15, 45)), PINK)
            sy.draw_disc(f, (float(rng.uniform(60, 580)), float(rng.uniform(60, 300))), float(rng.uniform(15, 45)), BLUE)
        out.append(sy.add_noise(f, 3.0, rng))
    return out


def _tag_frames(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    out = []
    for i in range(n):
        f = sy.floor(sy.FLOOR_KINDS[i % len(sy.FLOOR_KINDS)], rng)
        centre = (float(rng.uniform(120, 520)), float(rng.uniform(100, 260)))
        sy.draw_tag(f, cv2.aruco.DICT_APRILTAG_36h11, 3, centre, int(rng.integers(25, 120)), float(rng.uniform(-180, 180)))
        out.append(sy.add_noise(f, 3.0, rng))
    return out


def _flight_frames(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    big = sy.floor("carpet", rng, width=1200, height=360 + 8 * n + 40)
    window = [(float(rng.normal(0, 0.5)), -8.0 + float(rng.normal(0, 0.5))) for _ in range(n - 1)]
    frames = sy.shifted_windows(big, (280.0, 8.0 * n), window)
    return [sy.add_noise(f, 3.0, rng) for f in frames]


def run() -> list[dict]:
    """Rows {name, median_ms, frames, target_ms}; runs with one OpenCV thread."""
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        rng = np.random.default_rng(42)
        rows = []

        vision = Vision({"target": {"colour": "pink"}, "home": {"colour": "blue"}})
        seen = _marker_frames(rng, FRAMES, markers=True)
        ms = _median_ms(lambda i, f: vision.detect(f, i), seen)
        rows.append({"name": "perception.colour pink+blue (in view)", "median_ms": ms, "frames": len(seen), "target_ms": 1.0})
        empty = _marker_frames(rng, FRAMES, markers=False)
        ms = _median_ms(lambda i, f: vision.detect(f, i), empty)
        rows.append({"name": "perception.colour pink+blue (none)", "median_ms": ms, "frames": len(empty), "target_ms": 1.0})

        fid = FiducialDetector("DICT_APRILTAG_36h11", tag_id=3)
        tags = _tag_frames(rng, FRAMES)
        ms = _median_ms(lambda i, f: fid.detect(f), tags)
        rows.append({"name": "perception.fiducial apriltag36h11", "median_ms": ms, "frames": len(tags), "target_ms": 8.0})

        vo = VisualOdometry(700.0, 700.0, 320.0, 180.0)
        flight = _flight_frames(rng, FRAMES + 1)
        ms = _median_ms(lambda i, f: vo.update(f, 1.0), flight)
        rows.append({"name": "perception.odometry phasecorr", "median_ms": ms, "frames": len(flight), "target_ms": 3.0})
        return rows
    finally:
        cv2.setNumThreads(threads)


if __name__ == "__main__":
    for row in run():
        print(row)
