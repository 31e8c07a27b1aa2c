"""Fiducial markers (ArUco and AprilTag families) with OpenCV's ``cv2.aruco.ArucoDetector``.

A fiducial gives what a colour blob cannot: an identity (so two pads of one colour are told
apart) and an in-image yaw. Yaw convention: ``atan2(v1 - v0, u1 - u0)`` of the edge from
corner 0 to corner 1 (OpenCV order: the printed tag's top-left then top-right), in image
coordinates with v down. It is 0 when the tag is upright in the image and grows clockwise as
seen on screen; range (-pi, pi].

The detector parameters are tuned so that tags of >= 25 px side are found in a 640x360 frame
(3 px per cell of a 36h11 tag) while keeping the candidate search cheap.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from perception.detection import Detection

DEFAULT_DICTIONARY = "DICT_APRILTAG_36h11"


def dictionary_names() -> tuple[str, ...]:
    """Names of the predefined dictionaries this OpenCV build knows (``DICT_*``)."""
    return tuple(sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_")))


def dictionary_id(name: str) -> int:
    """OpenCV constant for a dictionary name; case-insensitive (``DICT_APRILTAG_36H11`` and
    ``DICT_APRILTAG_36h11`` are the same). Raises ValueError naming the valid choices."""
    if not isinstance(name, str):
        raise ValueError(f"Fiducial dictionary must be a name such as {DEFAULT_DICTIONARY!r}, got {name!r}.")
    wanted = name.strip().upper()
    if not wanted.startswith("DICT_"):
        wanted = "DICT_" + wanted
    for n in dictionary_names():
        if n.upper() == wanted:
            return int(getattr(cv2.aruco, n))
    raise ValueError(
        f"Unknown fiducial dictionary {name!r}; expected one of "
        f"{sorted({n.upper() for n in dictionary_names()})}."
    )


def is_apriltag_dictionary(name: str) -> bool:
    """True for the AprilTag families (``DICT_APRILTAG_*``)."""
    dictionary_id(name)  # validates
    return "APRILTAG" in name.upper()


def detector_parameters() -> cv2.aruco.DetectorParameters:
    """Detector parameters used by :class:`FiducialDetector` (a fresh object each call)."""
    p = cv2.aruco.DetectorParameters()
    # Two threshold scales (5 and 15 px windows) instead of the default three: tags of
    # 25..200 px side still binarise cleanly and the candidate search costs a third less.
    p.adaptiveThreshWinSizeMin = 5
    p.adaptiveThreshWinSizeMax = 15
    p.adaptiveThreshWinSizeStep = 10
    # A 25 px tag has a 100 px perimeter = 0.156 of a 640 px frame; 0.1 keeps margin for
    # perspective while rejecting the many tiny quads that floor texture produces.
    p.minMarkerPerimeterRate = 0.1
    # Sub-pixel corners make the centre and yaw accurate to a fraction of a pixel.
    p.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    p.cornerRefinementWinSize = 3
    return p


class FiducialDetector:
    """Finds tags of one dictionary; ``tag_id=None`` reports every id, otherwise only that one.

    Detections are sorted largest first (then by id). ``kind`` is ``apriltag`` for the
    AprilTag families and ``aruco`` otherwise; ``marker`` is ``name`` (default
    ``"<kind>:<id>"``). Confidence is 1.0 for a decoded tag (the dictionary's error correction
    already rejected doubtful codes).
    """

    def __init__(
        self,
        dictionary: str = DEFAULT_DICTIONARY,
        tag_id: int | None = None,
        name: str | None = None,
    ) -> None:
        dict_id = dictionary_id(dictionary)
        self.dictionary = dictionary
        self.kind = "apriltag" if is_apriltag_dictionary(dictionary) else "aruco"
        self._dict = cv2.aruco.getPredefinedDictionary(dict_id)
        n_ids = self.n_ids = int(self._dict.bytesList.shape[0])
        if tag_id is not None and (
            not isinstance(tag_id, (int, np.integer)) or isinstance(tag_id, bool) or not 0 <= tag_id < n_ids
        ):
            raise ValueError(f"Fiducial tag_id must be an integer 0..{n_ids - 1} for {dictionary}, got {tag_id!r}.")
        self.tag_id = None if tag_id is None else int(tag_id)
        self.name = name
        # Built once: the detector holds no per-frame state, so reuse is safe.
        self._detector = cv2.aruco.ArucoDetector(self._dict, detector_parameters())

    def __repr__(self) -> str:
        return f"FiducialDetector({self.dictionary!r}, tag_id={self.tag_id!r}, name={self.name!r})"

    def _marker_name(self, tag_id: int) -> str:
        return self.name if self.name is not None else f"{self.kind}:{tag_id}"

    def detect(self, frame: np.ndarray) -> list[Detection]:
        """Tags in a BGR or grayscale uint8 frame."""
        if frame.dtype != np.uint8 or frame.ndim not in (2, 3):
            raise ValueError(f"Fiducial detection needs a uint8 gray or BGR frame, got {frame.dtype} {frame.shape}.")
        gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY) if frame.ndim == 3 else frame
        return self.detect_gray(gray)

    def detect_gray(self, gray: np.ndarray) -> list[Detection]:
        """Tags in a grayscale uint8 frame (``Vision`` converts once for all fiducials)."""
        corners, ids, _rejected = self._detector.detectMarkers(gray)
        if ids is None or len(ids) == 0:
            return []
        out = []
        for quad, tid in zip(corners, ids.reshape(-1)):
            tid = int(tid)
            if self.tag_id is not None and tid != self.tag_id:
                continue
            c = quad.reshape(4, 2).astype(np.float64)
            # Centre = intersection of the diagonals, which is the tag's true centre under
            # perspective (the corner mean is not).
            u, v = _diagonal_intersection(c)
            yaw = math.atan2(c[1, 1] - c[0, 1], c[1, 0] - c[0, 0])
            x, y, w, h = cv2.boundingRect(quad.reshape(4, 2).astype(np.float32))
            out.append(
                Detection(
                    marker=self._marker_name(tid),
                    u=u,
                    v=v,
                    area=float(abs(cv2.contourArea(c.astype(np.float32)))),
                    bbox=(int(x), int(y), int(w), int(h)),
                    confidence=1.0,
                    kind=self.kind,  # type: ignore[arg-type]
                    tag_id=tid,
                    corners=tuple((float(p[0]), float(p[1])) for p in c),  # type: ignore[arg-type]
                    yaw=float(yaw),
                )
            )
        out.sort(key=lambda d: (-d.area, d.tag_id))
        return out


def _diagonal_intersection(c: np.ndarray) -> tuple[float, float]:
    """Intersection of segments c0-c2 and c1-c3; falls back to the corner mean if parallel."""
    p, r = c[0], c[2] - c[0]
    q, s = c[1], c[3] - c[1]
    denom = r[0] * s[1] - r[1] * s[0]
    if abs(denom) < 1e-9:
        m = c.mean(axis=0)
        return float(m[0]), float(m[1])
    t = ((q[0] - p[0]) * s[1] - (q[1] - p[1]) * s[0]) / denom
    return float(p[0] + t * r[0]), float(p[1] + t * r[1])
