"""Numbers that are the same on every CPU: the boundary where perception hands values to
decisions.

OpenCV picks its kernels by CPU at run time (Intel's IPP inside it, and its own SSE4 / AVX2 /
AVX-512 code paths), and their floating-point results differ in the last bits: float32 phase
correlation moved by up to 6e-4 px between the AVX-512, AVX2 and SSE4.2 paths of one wheel.
A log replayed on another CPU then diverged. Two rules keep decisions portable:

1. Floating-point kernels whose results feed a decision run under :func:`baseline_kernels`:
   OpenCV's optimisations off, so the wheel's baseline (SSE3) code runs on every x86-64 CPU.
   Integer kernels (colour conversion, INTER_AREA resize of uint8, connected components)
   are bit-exact on every path and are left alone.
2. Every value that crosses into a decision is quantised to a resolution far coarser than any
   kernel's difference and far finer than what matters (:data:`PIXEL_PER` for image
   positions, :data:`UNIT_PER` for scores in 0..1). A value that lands within
   :data:`EDGE_MARGIN` steps of a rounding edge (the rare case in which two libraries could
   round it apart) is rounded the same way but reported by :func:`on_rounding_edge`, so a
   replay can say so instead of guessing.

docs/ARCHITECTURE.md ("Determinism across machines") lists the pinned functions.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Iterator
from contextlib import contextmanager

import cv2

# Resolutions as steps per unit (exact integers): a quantised value is k / PER, the float
# nearest the decimal, so logs print it short.
# The numerics a log was recorded with (its `cosearch.run` record's "numerics"): a replay
# of a log without it runs the pre-portable kernels, unquantised.
NUMERICS = "portable-1"
PIXEL_PER = 1_000        # 1/1000 px: detection centres, corners, odometry shifts
UNIT_PER = 1_000_000     # 1e-6: scores in 0..1 (odometry quality, confidence), radians
# Float64 kernels of different libraries differ by ~1e-12 px; a value this close to an edge
# (in steps) could round either way under another library version.
EDGE_MARGIN = 1e-6

class _OptimisationSwitch:
    """OpenCV's optimisations off while any thread is inside a pinned section.

    Two switches, because OpenCV keeps them apart: the dispatch to SIMD code
    (`setUseOptimized`) is process-wide, so it is a count under a lock (one thread leaving
    its section never switches it back on under another's, and two threads' sections overlap
    instead of waiting for each other); IPP's is per thread (a thread started after another
    switched the optimisations off still runs IPP), so each section switches its own
    thread's IPP off and back."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._inside = 0
        self._restore = False
        self._ipp = threading.local()

    def enter(self) -> None:
        # This thread's IPP as it was, before setUseOptimized touches it.
        self._ipp.__dict__.setdefault("stack", []).append(cv2.ipp.useIPP())
        with self._lock:
            if self._inside == 0:
                self._restore = cv2.useOptimized()
                if self._restore:
                    cv2.setUseOptimized(False)
            self._inside += 1
        cv2.ipp.setUseIPP(False)

    def leave(self) -> None:
        with self._lock:
            self._inside -= 1
            if self._inside == 0 and self._restore:
                cv2.setUseOptimized(True)
        cv2.ipp.setUseIPP(self._ipp.stack.pop())


# setUseOptimized is process-wide, so its switch is too.
_PINNED = _OptimisationSwitch()


@contextmanager
def baseline_kernels() -> Iterator[None]:
    """Run OpenCV's floating-point kernels on the baseline code path (no IPP, no dispatched
    SIMD) for the duration, on any thread: the same bits on every x86-64 CPU for one
    OpenCV build."""
    _PINNED.enter()
    try:
        yield
    finally:
        _PINNED.leave()


def quantise(value: float, per: int) -> float:
    """`value` rounded to the nearest 1/`per` (ties to even): k / per, as a float."""
    return round(value * per) / per if math.isfinite(value) else value


def on_rounding_edge(value: float, per: int, margin: float = EDGE_MARGIN) -> bool:
    """True when `value` lies within `margin` steps of a rounding edge of 1/`per`: another
    library's last bits could round it to the neighbouring step."""
    if not math.isfinite(value):
        return False
    scaled = value * per
    return abs(scaled - math.floor(scaled) - 0.5) < margin


def quantise_px(value: float) -> float:
    """An image position (px) at 1/:data:`PIXEL_PER`."""
    return quantise(value, PIXEL_PER)


def quantise_unit(value: float) -> float:
    """A score or angle at 1/:data:`UNIT_PER`."""
    return quantise(value, UNIT_PER)
