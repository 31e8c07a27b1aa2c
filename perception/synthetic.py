"""Synthetic bottom-camera frames for perception tests and benchmarks.

Deterministic for a ``numpy.random.Generator``: textured floors (carpet, tile, wood, blue-grey
carpet), coloured discs drawn at sub-pixel centres, fiducial tags at known centre, side and
rotation, and additive sensor noise. Ground truth comes from the drawing parameters, never
from a detector. Not a renderer for the simulation (that is robots/sim); just enough floor to
make detectors and odometry prove themselves.
"""

from __future__ import annotations

from statistics import NormalDist

import cv2
import numpy as np

FRAME_W = 640
FRAME_H = 360
FLOOR_KINDS: tuple[str, ...] = ("carpet", "tile", "wood", "bluegrey")

# Sub-pixel bits for cv2.circle: coordinates are drawn at 1/8 pixel.
_SHIFT = 3


def _smooth_noise(rng: np.random.Generator, h: int, w: int, sigma: float) -> np.ndarray:
    """Zero-mean, unit-std Gaussian noise low-passed at ``sigma`` pixels (float32)."""
    # Coarse noise is generated at reduced resolution and upsampled: same look, a fraction
    # of the random numbers and of the blur cost.
    f = max(1, int(sigma // 3))
    hh, ww = -(-h // f), -(-w // f)
    n = rng.standard_normal((hh, ww), dtype=np.float32)
    if sigma > 0:
        n = cv2.GaussianBlur(n, (0, 0), sigma / f)
    if f > 1:
        n = cv2.resize(n, (ww * f, hh * f), interpolation=cv2.INTER_CUBIC)[:h, :w]
    std = float(n.std())
    return n / std if std > 0 else n


def _colourise(base_bgr: tuple[float, float, float], lum: np.ndarray) -> np.ndarray:
    """Floor = base colour scaled by a luminance field (keeps hue and saturation of the base)."""
    img = np.empty(lum.shape + (3,), np.float32)
    for c in range(3):
        img[..., c] = base_bgr[c] * lum
    return np.clip(img, 0, 255).astype(np.uint8)


def floor(kind: str, rng: np.random.Generator, width: int = FRAME_W, height: int = FRAME_H) -> np.ndarray:
    """A marker-free textured floor, BGR uint8 (height, width, 3).

    carpet:   beige-grey fibres (fine noise) with mottling; strong texture for odometry.
    tile:     light tiles of ~70 px with dark grout and per-tile shade, mild speckle.
    wood:     brown planks with grain along u and plank seams (hue near orange, but dull).
    bluegrey: blue-grey carpet around BGR(150,130,120), the hue of a blue pad without its
              saturation.
    """
    h, w = height, width
    if kind == "carpet":
        lum = 1.0 + 0.12 * _smooth_noise(rng, h, w, 1.0) + 0.08 * _smooth_noise(rng, h, w, 12.0)
        base = tuple(float(x) for x in rng.uniform([110, 120, 130], [150, 155, 165]))
        return _colourise(base, lum)  # type: ignore[arg-type]
    if kind == "bluegrey":
        lum = 1.0 + 0.10 * _smooth_noise(rng, h, w, 1.0) + 0.06 * _smooth_noise(rng, h, w, 10.0)
        return _colourise((150.0, 130.0, 120.0), lum)
    if kind == "tile":
        size = int(rng.integers(60, 90))
        ox, oy = (int(x) for x in rng.integers(0, size, 2))
        yy, xx = np.mgrid[0:h, 0:w]
        ty, tx = (yy + oy) // size, (xx + ox) // size
        shade = rng.uniform(0.9, 1.05, (ty.max() + 1, tx.max() + 1)).astype(np.float32)
        lum = shade[ty, tx] + 0.04 * _smooth_noise(rng, h, w, 0.8)
        grout = ((yy + oy) % size < 3) | ((xx + ox) % size < 3)
        lum[grout] = 0.55
        base = tuple(float(x) for x in rng.uniform([185, 190, 195], [210, 215, 225]))
        return _colourise(base, lum)  # type: ignore[arg-type]
    if kind == "wood":
        plank = int(rng.integers(50, 80))
        oy = int(rng.integers(0, plank))
        yy = np.arange(h, dtype=np.float32)[:, None]
        # Grain: noise stretched along u (planks run left-right), plus a slow ring pattern.
        grain = cv2.resize(_smooth_noise(rng, h, max(4, w // 16), 0.7), (w, h), interpolation=cv2.INTER_LINEAR)
        rings = np.sin((yy + 7.0 * _smooth_noise(rng, h, w, 20.0)) * 0.35)
        lum = 1.0 + 0.10 * grain + 0.06 * rings
        seam = ((yy + oy) % plank < 2).repeat(w, axis=1)
        lum[seam] = 0.6
        base = tuple(float(x) for x in rng.uniform([70, 105, 140], [90, 125, 165]))
        return _colourise(base, lum)  # type: ignore[arg-type]
    raise ValueError(f"Unknown floor kind {kind!r}; expected one of {FLOOR_KINDS}.")


def add_noise(img: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Additive Gaussian sensor noise of ``sigma`` grey levels per pixel and channel, rounded
    to whole grey levels and clipped to uint8 (a new array).

    Each pixel's noise is independent of every other frame's. Samples are drawn as random
    bytes mapped through the 256 Gaussian quantiles (tails to +-2.9 sigma): the same noise
    for tests, four times cheaper than ``standard_normal``.
    """
    if sigma <= 0:
        return img.copy()
    dist = NormalDist(0.0, float(sigma))
    table = np.array([round(dist.inv_cdf((k + 0.5) / 256.0)) for k in range(256)], np.int16)
    noise = table[np.frombuffer(rng.bytes(img.size), np.uint8).reshape(img.shape)]
    return cv2.add(img.astype(np.int16), noise, dtype=cv2.CV_8U)


def draw_disc(
    img: np.ndarray, centre: tuple[float, float], radius: float, bgr: tuple[int, int, int]
) -> np.ndarray:
    """Filled anti-aliased disc at a sub-pixel centre (u, v) (1/8 px), drawn in place; returns img."""
    s = 1 << _SHIFT
    cv2.circle(
        img,
        (int(round(centre[0] * s)), int(round(centre[1] * s))),
        int(round(radius * s)),
        tuple(int(c) for c in bgr),
        thickness=-1,
        lineType=cv2.LINE_AA,
        shift=_SHIFT,
    )
    return img


def hsv_to_bgr(h: int, s: int, v: int) -> tuple[int, int, int]:
    """One OpenCV-convention HSV colour as a BGR triple."""
    px = cv2.cvtColor(np.array([[[h, s, v]]], np.uint8), cv2.COLOR_HSV2BGR)[0, 0]
    return (int(px[0]), int(px[1]), int(px[2]))


def tag_image(dictionary_id: int, tag_id: int, side_px: int = 240) -> np.ndarray:
    """Canonical grayscale tag (black border included) of ``side_px``."""
    d = cv2.aruco.getPredefinedDictionary(dictionary_id)
    return cv2.aruco.generateImageMarker(d, tag_id, side_px)


def draw_tag(
    img: np.ndarray,
    dictionary_id: int,
    tag_id: int,
    centre: tuple[float, float],
    side: int,
    angle_deg: float = 0.0,
    margin: float = 0.5,
) -> np.ndarray:
    """Paste a tag whose black square is ``side`` px, on a white card with a quiet zone of
    ``margin`` x side on each side, centred at the sub-pixel ``centre`` (u, v) and rotated by
    ``angle_deg`` counter-clockwise as seen on screen (cv2.getRotationMatrix2D convention).
    Drawn in place; returns img. The in-image yaw of the result (perception's convention) is
    ``-radians(angle_deg)``.
    """
    k = int(round(side))
    cells = int(cv2.aruco.getPredefinedDictionary(dictionary_id).markerSize) + 2
    # Render big, then area-average down: sharp, alias-free cells at any side length.
    tag = cv2.resize(tag_image(dictionary_id, tag_id, cells * 24), (k, k), interpolation=cv2.INTER_AREA)
    pad = int(round(margin * k))
    card = cv2.copyMakeBorder(tag, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
    if img.ndim == 3:
        card = cv2.cvtColor(card, cv2.COLOR_GRAY2BGR)
    c = (card.shape[0] - 1) / 2.0  # OpenCV pixel centres are at integer coordinates
    m = cv2.getRotationMatrix2D((c, c), angle_deg, 1.0)
    m[:, 2] += (centre[0] - c, centre[1] - c)
    # Transparent border: only the card's footprint is written into the floor.
    cv2.warpAffine(
        card, m, (img.shape[1], img.shape[0]), dst=img,
        flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_TRANSPARENT,
    )
    return img


def shifted_windows(
    big: np.ndarray, start: tuple[float, float], deltas: list[tuple[float, float]], width: int = FRAME_W, height: int = FRAME_H
) -> list[np.ndarray]:
    """Crops of ``big`` whose top-left corner follows ``start`` + cumulative ``deltas`` (u, v)
    in pixels, sub-pixel via an affine warp: a camera sliding over a floor mosaic."""
    out = []
    x, y = start
    for du, dv in [(0.0, 0.0)] + list(deltas):
        x, y = x + du, y + dv
        m = np.float64([[1, 0, -x], [0, 1, -y]])
        out.append(cv2.warpAffine(big, m, (width, height), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT))
    return out
