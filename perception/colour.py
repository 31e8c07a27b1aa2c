"""Colour-blob markers (the paper's "colour thresholding for colored marker detection").

A :class:`ColourSpec` is an HSV box in OpenCV's convention (H 0..179, S and V 0..255); the hue
range wraps when ``h_lo > h_hi`` (red is 170..10). Every built-in colour gates on saturation
and value as well as hue, because hue alone is meaningless for grey pixels: a blue-grey floor
has the hue of a blue pad but a fraction of its saturation.

:class:`ColourDetector` thresholds, cleans the mask with a morphological open (drops speckle)
and close (fills glints and seams), labels connected blobs and reports each blob's centroid as
the mean of its mask pixels (the image moments m10/m00, m01/m00), which is sub-pixel accurate
for a disc. The HSV conversion is separate (:meth:`ColourDetector.detect_hsv`) so that
``Vision`` converts a frame once for all colour markers.

Speed (:class:`ReducedFrame`): candidates are found on the frame reduced by 4 in each axis
(cv2.INTER_LINEAR: each reduced pixel is the mean of the 2x2 block at the centre of its 4x4
cell; 1/16 of the pixels to convert and threshold), and only the padded box around them is
converted and detected at full resolution, so positions and areas are full-resolution
measurements. A frame is skipped only when the reduced image shows less than a quarter of
``min_area_px`` of the colour in all, i.e. when no blob could pass ``min_area_px`` at full
resolution.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import cv2
import numpy as np

from perception.detection import Detection

# A filled disc fills pi/4 of its bounding box; confidence is relative to that.
_DISC_FILL = math.pi / 4.0


@dataclass(frozen=True)
class ColourSpec:
    """An HSV box (OpenCV convention) plus blob-size and mask-cleaning parameters.

    h_lo, h_hi:   hue bounds 0..179, inclusive; ``h_lo > h_hi`` wraps through 0 (red).
    s_min, s_max: saturation bounds 0..255, inclusive.
    v_min, v_max: value bounds 0..255, inclusive.
    min_area_px:  smallest blob reported, pixels after cleaning.
    open_px:      elliptical kernel size of the morphological open, 0 or 1 = off.
    close_px:     elliptical kernel size of the morphological close, 0 or 1 = off.
    """

    h_lo: int
    h_hi: int
    s_min: int = 80
    s_max: int = 255
    v_min: int = 60
    v_max: int = 255
    min_area_px: float = 150.0
    open_px: int = 3
    close_px: int = 5

    def __post_init__(self) -> None:
        for field, value, top in (
            ("h_lo", self.h_lo, 179),
            ("h_hi", self.h_hi, 179),
            ("s_min", self.s_min, 255),
            ("s_max", self.s_max, 255),
            ("v_min", self.v_min, 255),
            ("v_max", self.v_max, 255),
        ):
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool):
                raise ValueError(f"ColourSpec.{field} must be an integer 0..{top}, got {value!r}.")
            if not 0 <= value <= top:
                raise ValueError(f"ColourSpec.{field} must be an integer 0..{top}, got {value!r}.")
        if self.s_min > self.s_max:
            raise ValueError(
                f"ColourSpec saturation range must have s_min <= s_max, got {self.s_min}..{self.s_max}."
            )
        if self.v_min > self.v_max:
            raise ValueError(
                f"ColourSpec value range must have v_min <= v_max, got {self.v_min}..{self.v_max}."
            )
        if not (isinstance(self.min_area_px, (int, float)) and self.min_area_px >= 1):
            raise ValueError(
                f"ColourSpec.min_area_px must be a number >= 1 pixel, got {self.min_area_px!r}."
            )
        for field, value in (("open_px", self.open_px), ("close_px", self.close_px)):
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or not 0 <= value <= 31:
                raise ValueError(f"ColourSpec.{field} must be an integer 0..31, got {value!r}.")

    @property
    def wraps(self) -> bool:
        """True when the hue range passes through 0/179 (two inRange calls)."""
        return self.h_lo > self.h_hi

    def contains_hsv(self, h: int, s: int, v: int) -> bool:
        """Whether one HSV pixel is inside the box (for tests and config checks)."""
        hue_ok = (self.h_lo <= h or h <= self.h_hi) if self.wraps else self.h_lo <= h <= self.h_hi
        return hue_ok and self.s_min <= s <= self.s_max and self.v_min <= v <= self.v_max


def _builtin_colours() -> Mapping[str, ColourSpec]:
    # Hue bands do not overlap, so no two built-ins claim the same pixel. Nominal markers:
    # hot pink BGR(180,105,255) = HSV(165,150,255); red BGR(40,40,220) = HSV(0,209,220);
    # blue pad BGR(200,80,20) = HSV(110,230,200); blue-grey floor BGR(150,130,120) =
    # HSV(110,51,150), rejected by s_min; pink wants S >= 90 because mauve-grey carpet
    # reaches hue ~160 at S ~70. Pink and red are split at hue 169/171: hot pink sits
    # at ~165, reds at 171..179 and 0..10. Red needs S >= 150 because reddish
    # brown wood (hue ~6, S ~120) must not read as a red marker.
    # Orange and yellow ask for more saturation and value so that brown wood (hue ~15,
    # S <= ~150, V <= ~170) stays out.
    return MappingProxyType(
        {
            "pink": ColourSpec(h_lo=140, h_hi=169, s_min=90, v_min=110),
            "red": ColourSpec(h_lo=171, h_hi=10, s_min=150, v_min=70),
            "orange": ColourSpec(h_lo=11, h_hi=21, s_min=170, v_min=140),
            "yellow": ColourSpec(h_lo=22, h_hi=38, s_min=130, v_min=120),
            "green": ColourSpec(h_lo=40, h_hi=85, s_min=100, v_min=60),
            "blue": ColourSpec(h_lo=95, h_hi=128, s_min=110, v_min=60),
        }
    )


#: Built-in named colours (read-only).
BUILTIN_COLOURS: Mapping[str, ColourSpec] = _builtin_colours()

_DICT_KEYS = ("h", "s", "v", "min_area", "open", "close")


def _pair(field: str, value: Any, top: int) -> tuple[int, int]:
    if (
        not isinstance(value, (list, tuple))
        or len(value) != 2
        or not all(isinstance(x, (int, np.integer)) and not isinstance(x, bool) for x in value)
    ):
        raise ValueError(
            f"Colour spec field '{field}' must be a list [lo, hi] of two integers 0..{top}, got {value!r}."
        )
    lo, hi = int(value[0]), int(value[1])
    if not (0 <= lo <= top and 0 <= hi <= top):
        raise ValueError(
            f"Colour spec field '{field}' must be a list [lo, hi] of two integers 0..{top}, got {value!r}."
        )
    if field != "h" and lo > hi:
        raise ValueError(f"Colour spec field '{field}' must have lo <= hi, got {value!r}.")
    return lo, hi


def colour_spec(value: str | Mapping[str, Any] | ColourSpec) -> ColourSpec:
    """Parse a marker's colour value: a built-in name (``"pink"``), a ColourSpec, or a dict
    ``{h: [lo, hi], s: [lo, hi], v: [lo, hi], min_area: N, open: k, close: k}`` where only
    ``h`` is required (hue wraps when lo > hi). Raises ValueError with one sentence naming the
    offending field and what was expected."""
    if isinstance(value, ColourSpec):
        return value
    if isinstance(value, str):
        key = value.strip().lower()
        if key not in BUILTIN_COLOURS:
            raise ValueError(
                f"Unknown colour name {value!r}; expected one of {sorted(BUILTIN_COLOURS)} "
                "or a dict {h: [lo, hi], s: [lo, hi], v: [lo, hi], min_area: N}."
            )
        return BUILTIN_COLOURS[key]
    if not isinstance(value, Mapping):
        raise ValueError(
            f"Colour spec must be a colour name or a dict {{h: [lo, hi], s: [lo, hi], v: [lo, hi], "
            f"min_area: N}}, got {type(value).__name__} {value!r}."
        )
    unknown = [k for k in value if k not in _DICT_KEYS]
    if unknown:
        raise ValueError(
            f"Colour spec has unknown field {unknown[0]!r}; expected only {list(_DICT_KEYS)}."
        )
    if "h" not in value:
        raise ValueError("Colour spec field 'h' is missing; expected a list [lo, hi] of hues 0..179.")
    h_lo, h_hi = _pair("h", value["h"], 179)
    s_min, s_max = _pair("s", value.get("s", [80, 255]), 255)
    v_min, v_max = _pair("v", value.get("v", [60, 255]), 255)
    min_area = value.get("min_area", 150)
    if (
        not isinstance(min_area, (int, float, np.integer, np.floating))
        or isinstance(min_area, bool)
        or not math.isfinite(float(min_area))
        or min_area < 1
    ):
        raise ValueError(f"Colour spec field 'min_area' must be a number >= 1 (pixels), got {min_area!r}.")
    kernels = {}
    for field, default in (("open", 3), ("close", 5)):
        k = value.get(field, default)
        if not isinstance(k, (int, np.integer)) or isinstance(k, bool) or not 0 <= k <= 31:
            raise ValueError(f"Colour spec field '{field}' must be an integer kernel size 0..31, got {k!r}.")
        kernels[field] = int(k)
    return ColourSpec(
        h_lo=h_lo,
        h_hi=h_hi,
        s_min=s_min,
        s_max=s_max,
        v_min=v_min,
        v_max=v_max,
        min_area_px=float(min_area),
        open_px=kernels["open"],
        close_px=kernels["close"],
    )


def to_hsv(frame_bgr: np.ndarray) -> np.ndarray:
    """BGR uint8 frame -> HSV uint8 (OpenCV convention, H 0..179)."""
    _check_bgr(frame_bgr)
    return cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2HSV)


def _check_bgr(frame_bgr: np.ndarray) -> None:
    if frame_bgr.ndim != 3 or frame_bgr.shape[2] != 3 or frame_bgr.dtype != np.uint8:
        raise ValueError(
            f"Colour detection needs a BGR uint8 frame of shape (h, w, 3), got {frame_bgr.dtype} {frame_bgr.shape}."
        )


def _kernel(size: int) -> np.ndarray | None:
    if size <= 1:
        return None
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))


class ColourDetector:
    """Finds blobs of one colour. ``detect`` returns the largest blob (or all of them, largest
    first, with ``all_blobs=True``) as :class:`Detection` with kind ``colour``.

    Confidence is a heuristic in 0..1: how disc-like the blob fills its bounding box
    (fill / (pi/4), capped at 1) times how far above the minimum area it is (area / (4 *
    min_area), capped at 1), so a speck barely over the threshold or a thin streak scores low.
    """

    def __init__(self, name: str, spec: ColourSpec | str | Mapping[str, Any]) -> None:
        self.name = name
        self.spec = colour_spec(spec)
        s = self.spec
        # Bounds and kernels built once; inRange wants arrays of the image's dtype.
        if s.wraps:
            self._ranges = (
                (np.array([s.h_lo, s.s_min, s.v_min], np.uint8), np.array([179, s.s_max, s.v_max], np.uint8)),
                (np.array([0, s.s_min, s.v_min], np.uint8), np.array([s.h_hi, s.s_max, s.v_max], np.uint8)),
            )
        else:
            self._ranges = (
                (np.array([s.h_lo, s.s_min, s.v_min], np.uint8), np.array([s.h_hi, s.s_max, s.v_max], np.uint8)),
            )
        self._open = _kernel(s.open_px)
        self._close = _kernel(s.close_px)

    def __repr__(self) -> str:
        return f"ColourDetector({self.name!r}, {self.spec!r})"

    def raw_mask(self, hsv: np.ndarray) -> np.ndarray:
        """Thresholded mask (uint8 0/255) before cleaning."""
        (lo, hi), *rest = self._ranges
        m = cv2.inRange(hsv, lo, hi)
        for lo2, hi2 in rest:
            m = cv2.bitwise_or(m, cv2.inRange(hsv, lo2, hi2))
        return m

    def clean(self, m: np.ndarray) -> np.ndarray:
        """Morphological open then close of a binary mask."""
        if self._open is not None:
            m = cv2.morphologyEx(m, cv2.MORPH_OPEN, self._open)
        if self._close is not None:
            m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, self._close)
        return m

    def mask(self, hsv: np.ndarray) -> np.ndarray:
        """Cleaned binary mask (uint8 0/255) of the colour in an HSV frame."""
        return self.clean(self.raw_mask(hsv))

    def detect(self, frame_bgr: np.ndarray, all_blobs: bool = False) -> list[Detection]:
        """Blobs of this colour in a BGR uint8 frame (found on the reduced frame, measured
        at full resolution; see :class:`ReducedFrame`)."""
        return ReducedFrame(frame_bgr).detect(self, all_blobs=all_blobs)

    def detect_hsv(self, hsv: np.ndarray, all_blobs: bool = False) -> list[Detection]:
        """Blobs of this colour in an already converted HSV frame (see :func:`to_hsv`)."""
        raw = self.raw_mask(hsv)
        # Cleaning and labelling cost more than thresholding, so skip empty masks (the
        # common case while searching) and work only in the bounding box of the raw pixels,
        # padded so that the open/close near the box edge sees the same zeros it would in
        # the full frame (result identical to cleaning the whole mask).
        if cv2.countNonZero(raw) == 0:
            return []
        bx, by, bw, bh = cv2.boundingRect(raw)
        pad = 2 * (self.spec.open_px + self.spec.close_px) + 2
        x0, y0 = max(0, bx - pad), max(0, by - pad)
        x1, y1 = min(raw.shape[1], bx + bw + pad), min(raw.shape[0], by + bh + pad)
        roi = self.clean(raw[y0:y1, x0:x1])
        if cv2.countNonZero(roi) < self.spec.min_area_px:
            return []
        n, _labels, stats, centroids = cv2.connectedComponentsWithStatsWithAlgorithm(
            roi, 8, cv2.CV_32S, cv2.CCL_GRANA
        )
        if n <= 1:
            return []
        areas = stats[1:, cv2.CC_STAT_AREA]
        keep = np.flatnonzero(areas >= self.spec.min_area_px) + 1
        if keep.size == 0:
            return []
        # Largest first; the stable sort keeps label order for equal areas (deterministic).
        keep = keep[np.argsort(-stats[keep, cv2.CC_STAT_AREA], kind="stable")]
        if not all_blobs:
            keep = keep[:1]
        out = []
        min_area = self.spec.min_area_px
        for i in keep:
            x, y, w, h, area = (int(a) for a in stats[i])
            fill = area / float(w * h)
            conf = min(1.0, fill / _DISC_FILL) * min(1.0, area / (4.0 * min_area))
            out.append(
                Detection(
                    marker=self.name,
                    u=float(centroids[i, 0]) + x0,
                    v=float(centroids[i, 1]) + y0,
                    area=float(area),
                    bbox=(x + x0, y + y0, w, h),
                    confidence=float(conf),
                    kind="colour",
                )
            )
        return out


REDUCTION = 4


class ReducedFrame:
    """One BGR frame prepared for several colour detectors: its HSV at 1/REDUCTION resolution
    (converted once, shared) to find where each colour may be, then full-resolution HSV of
    just those boxes for the measurement."""

    def __init__(self, frame_bgr: np.ndarray) -> None:
        _check_bgr(frame_bgr)
        self.frame = frame_bgr
        h, w = frame_bgr.shape[:2]
        small = cv2.resize(frame_bgr, (max(1, w // REDUCTION), max(1, h // REDUCTION)),
                           interpolation=cv2.INTER_LINEAR)
        self.small_hsv = cv2.cvtColor(small, cv2.COLOR_BGR2HSV)

    def candidates(self, detector: ColourDetector) -> tuple[int, int, int, int] | None:
        """Full-resolution box (x0, y0, x1, y1) around every reduced pixel of the detector's
        colour, padded for the mask cleaning; None when too few to make a blob."""
        raw = detector.raw_mask(self.small_hsv)
        if cv2.countNonZero(raw) * REDUCTION**2 * 4 < detector.spec.min_area_px:
            return None     # not even a quarter of the smallest blob: nothing to measure
        x0, y0, bw, bh = cv2.boundingRect(raw)
        x1, y1 = x0 + bw, y0 + bh
        # detect_hsv pads its own box by this much; pad by more, so that inside our box it
        # cleans exactly what it would clean in the whole frame.
        pad = 2 * (detector.spec.open_px + detector.spec.close_px) + 2 + 2 * REDUCTION
        h, w = self.frame.shape[:2]
        return (max(0, int(x0) * REDUCTION - pad), max(0, int(y0) * REDUCTION - pad),
                min(w, int(x1) * REDUCTION + pad), min(h, int(y1) * REDUCTION + pad))

    def detect(self, detector: ColourDetector, all_blobs: bool = False) -> list[Detection]:
        """The detector's blobs, measured at full resolution inside its candidate box."""
        box = self.candidates(detector)
        if box is None:
            return []
        x0, y0, x1, y1 = box
        found = detector.detect_hsv(cv2.cvtColor(self.frame[y0:y1, x0:x1], cv2.COLOR_BGR2HSV), all_blobs=all_blobs)
        if not (x0 or y0):
            return found
        return [dataclasses.replace(d, u=d.u + x0, v=d.v + y0, bbox=(d.bbox[0] + x0, d.bbox[1] + y0, *d.bbox[2:]))
                for d in found]
