"""What a real ARDrone video does to a clean frame: motion blur with ground speed, slow
exposure drift, sensor noise, the firmware's scaling of the sensor image to the stream,
compression artefacts, dropped and frozen frames.

The blur, exposure and sensor noise act on the frame at the sensor's resolution (the stream
divided by `scale`, robots.profiles.CameraIntrinsics.sensor_scale); the frame is then scaled
up (bilinear) to the stream size, as the drone's firmware does, and compressed. A sensor
image is a quarter of the stream's pixels, so this is also where the renderer's time goes
down. For the H.264 encoder the stream frame comes out as I420, converted to YUV at the
sensor's resolution with only the luma scaled up (robots.video.bgr_to_i420_upscaled).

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
from robots.video import bgr_to_i420, bgr_to_i420_upscaled

TILE_MARGIN = 96


@dataclass(frozen=True)
class FrameFate:
    """What happened to one frame: delivered, dropped by the link, or a repeat of the last."""

    dropped: bool
    frozen: bool


def upscale_noise_gain(scale: int) -> float:
    """How much a bilinear upscale by `scale` shrinks independent per-pixel noise (the
    ratio of standard deviations, averaged over the output pixels' sampling phases): 0.625
    for 2. Sensor noise is drawn this much stronger, so the stream keeps `sensor_sigma`."""
    phases = (np.arange(scale) + 0.5) / scale - 0.5
    frac = phases - np.floor(phases)
    variance_per_axis = float(np.mean((1.0 - frac) ** 2 + frac ** 2))
    # Separable: the variance shrinks by variance_per_axis ** 2, the deviation by its root.
    return variance_per_axis


class CameraNoise:
    """Applies one noise level to clean sensor frames and scales them to the stream,
    deterministically from its generator. height x width is the stream's size; frames given
    to `apply` are (height / scale) x (width / scale)."""

    def __init__(self, level: NoiseLevel, rng: np.random.Generator, height: int, width: int,
                 scale: int = 1) -> None:
        self.level = level
        self._rng = rng
        self._stream_size = (width, height)
        self._scale = scale
        self._height = height // scale
        self._width = width // scale
        self._gain = 1.0
        self._last: np.ndarray | None = None
        self._tile_pos: np.ndarray | None = None
        self._tile_neg: np.ndarray | None = None
        if level.sensor_sigma > 0:
            shape = (self._height + TILE_MARGIN, self._width + TILE_MARGIN, 3)
            sigma = level.sensor_sigma / upscale_noise_gain(scale)
            noise = np.rint(rng.normal(0.0, sigma, shape))
            noise = np.clip(noise, -127, 127).astype(np.int16)
            self._tile_pos = np.clip(noise, 0, 255).astype(np.uint8)
            self._tile_neg = np.clip(-noise, 0, 255).astype(np.uint8)

    def apply(self, frame: np.ndarray, blur_px: tuple[float, float] = (0.0, 0.0),
              dt_s: float = 1 / 30, *, i420: bool = False) -> tuple[np.ndarray | None, FrameFate]:
        """Noise one clean sensor frame in place and scale it to the stream; returns
        (stream frame or None if dropped, fate).

        blur_px: image motion during the exposure (du, dv) in stream pixels.
        i420: return the stream frame as planar YUV 4:2:0 (what the H.264 encoder takes,
            robots.video.i420_shape) instead of BGR; the colour conversion then runs at the
            sensor's resolution (robots.video.bgr_to_i420_upscaled), which is where the
            simulated camera saves a BGR upscale and a full-size conversion. A frozen frame
            repeats the last frame this instance delivered, so one instance keeps to one format.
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
            kx = int(round(abs(blur_px[0]) / self._scale))
            ky = int(round(abs(blur_px[1]) / self._scale))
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
        if i420 and level.jpeg_quality == 0:
            frame = bgr_to_i420_upscaled(frame, self._scale)
        else:
            if self._scale != 1:
                frame = cv2.resize(frame, self._stream_size, interpolation=cv2.INTER_LINEAR)
            if level.jpeg_quality > 0:
                ok, buf = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, level.jpeg_quality])
                frame = cv2.imdecode(buf, cv2.IMREAD_COLOR)
            if i420:
                frame = bgr_to_i420(frame)
        self._last = frame
        return frame, FrameFate(False, False)


def _gauss(u1: float, u2: float) -> float:
    """Box-Muller from two uniforms, so the draw count per frame stays fixed."""
    return math.sqrt(-2.0 * math.log(max(u1, 1e-12))) * math.cos(2.0 * math.pi * u2)
