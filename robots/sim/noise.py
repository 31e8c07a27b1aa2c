"""What a real ARDrone video does to a clean frame: motion blur with ground speed, slow
exposure drift, sensor noise, compression artefacts, dropped and frozen frames.

Sensor noise is drawn once into a tile larger than the frame; each frame takes it at a fresh
random offset (and flip), which costs two saturating adds instead of a fresh Gaussian draw
per pixel (several ms) and does not repeat visibly. Every frame consumes the same random
draws whatever happens to it, so one change of level never shifts later frames."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from robots.profiles import NoiseLevel

TILE_MARGIN = 96


@dataclass(frozen=True)
class FrameFate:
    """What happened to one frame: delivered, dropped by the link, or a repeat of the last."""

    dropped: bool
    frozen: bool


class CameraNoise:
    """Applies one noise level to clean frames, deterministically from its generator."""

    def __init__(self, level: NoiseLevel, rng: np.random.Generator, height: int, width: int) -> None:
        self.level = level
        self._rng = rng
        self._height = height
        self._width = width
        self._gain = 1.0
        self._last: np.ndarray | None = None
        self._tile_pos: np.ndarray | None = None
        self._tile_neg: np.ndarray | None = None
        if level.sensor_sigma > 0:
            shape = (height + TILE_MARGIN, width + TILE_MARGIN, 3)
            noise = np.rint(rng.normal(0.0, level.sensor_sigma, shape))
            noise = np.clip(noise, -127, 127).astype(np.int16)
            self._tile_pos = np.clip(noise, 0, 255).astype(np.uint8)
            self._tile_neg = np.clip(-noise, 0, 255).astype(np.uint8)

    def apply(self, frame: np.ndarray, blur_px: tuple[float, float] = (0.0, 0.0),
              dt_s: float = 1 / 30) -> tuple[np.ndarray | None, FrameFate]:
        """Noise one clean frame in place; returns (frame or None if dropped, fate).

        blur_px: image motion during the exposure (du, dv) in pixels.
        """
        level = self.level
        draws = self._rng.random(6)
        # Exposure: mean-reverting random walk of the gain (time constant ~4 s).
        if level.exposure_drift > 0:
            a = math.exp(-dt_s / 4.0)
            step = level.exposure_drift * math.sqrt(1 - a * a) * _gauss(draws[0], draws[1])
            self._gain = 1.0 + (self._gain - 1.0) * a + step
        dropped = draws[2] < level.drop_rate
        frozen = not dropped and self._last is not None and draws[3] < level.freeze_rate
        if dropped:
            return None, FrameFate(True, False)
        if frozen:
            return self._last.copy(), FrameFate(False, True)

        if level.motion_blur:
            kx, ky = int(round(abs(blur_px[0]))), int(round(abs(blur_px[1])))
            if kx > 1 or ky > 1:
                cv2.blur(frame, (max(kx, 1), max(ky, 1)), dst=frame)
        if self._gain != 1.0:
            cv2.convertScaleAbs(frame, dst=frame, alpha=self._gain)
        if self._tile_pos is not None:
            ox = int(draws[4] * TILE_MARGIN)
            oy = int(draws[5] * TILE_MARGIN)
            h, w = self._height, self._width
            # Offsets differ for the two halves so they never cancel into a fixed pattern.
            cv2.add(frame, self._tile_pos[oy:oy + h, ox:ox + w], dst=frame)
            cv2.subtract(frame, self._tile_neg[TILE_MARGIN - oy:TILE_MARGIN - oy + h,
                                               TILE_MARGIN - ox:TILE_MARGIN - ox + w], dst=frame)
        if level.jpeg_quality > 0:
            ok, buf = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, level.jpeg_quality])
            frame = cv2.imdecode(buf, cv2.IMREAD_COLOR)
        self._last = frame
        return frame, FrameFate(False, False)


def _gauss(u1: float, u2: float) -> float:
    """Box-Muller from two uniforms, so the draw count per frame stays fixed."""
    return math.sqrt(-2.0 * math.log(max(u1, 1e-12))) * math.cos(2.0 * math.pi * u2)
