"""The simulated bottom camera's stream, from a pose sample to the receiver's picture: the
render at the sensor's resolution, the camera noise and the firmware's scaling
(robots.sim.noise), the drone's H.264 encoder and the receiver's decoder (robots.video).

A frame depends only on its pose sample and the stream's own state (the noise generator,
the encoder and the decoder), never on the drone's live state, so the encoding half may run
on the camera thread of robots.sim.frame_ahead while the decoding half runs on the tick's."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from perception.portable import baseline_kernels
from robots.interfaces import AccessUnit, Pose2D
from robots.profiles import NoiseLevel, PlatformProfile
from robots.sim.camera import BottomCameraRenderer, CameraPose
from robots.sim.noise import CameraNoise, FrameFate
from robots.video import H264Decoder, H264Encoder


@dataclass(frozen=True)
class PoseSample:
    """Where the drone was at `stamp_ns` (a frame's capture), and the CoBot."""

    stamp_ns: int
    pose: CameraPose
    body_velocity: tuple[float, float]   # ground velocity (forward, left), m/s
    cobot: Pose2D


class CameraStream:
    """One drone's camera stream. `surface_below(x, y, cobot)` is the height of what lies
    under (x, y) with the CoBot at `cobot` (its deck or the floor)."""

    def __init__(self, profile: PlatformProfile, noise: NoiseLevel, renderer: BottomCameraRenderer,
                 rng: np.random.Generator, surface_below: Callable[[float, float, Pose2D], float]) -> None:
        cam = profile.camera
        self.camera = cam
        self.renderer = renderer
        self.noise = CameraNoise(noise, rng, cam.height, cam.width, cam.sensor_scale)
        # The camera ends in the drone's H.264 encoder; the tree sees the decoded frame.
        self.encoder = H264Encoder.for_camera(cam.width, cam.height, cam.frame_rate, profile.codec)
        self.decoder = H264Decoder()
        self._surface_below = surface_below

    def picture(self, sample: PoseSample) -> tuple[np.ndarray | None, FrameFate]:
        """The camera's picture of a pose sample, noised and scaled to the stream (I420), or
        None when the camera noise drops it."""
        cam = self.camera
        height = max(sample.pose.z - self._surface_below(sample.pose.x, sample.pose.y, sample.cobot), 0.05)
        blur = (sample.body_velocity[1] * cam.exposure_s * cam.fx / height,
                sample.body_velocity[0] * cam.exposure_s * cam.fy / height)
        # The picture's float kernels (warps, colour matrix, gain, JPEG) on OpenCV's baseline
        # path: a seed gives the same pixels on every CPU (perception.portable).
        with baseline_kernels():
            frame = self.renderer.render(sample.pose, sample.cobot)
            # The noise runs on every frame, faulted or not, so its draws never shift.
            # The stream frame comes as I420, the encoder's input (no BGR upscale and conversion).
            return self.noise.apply(frame, blur, 1.0 / cam.frame_rate, i420=True)

    def encoded(self, sample: PoseSample) -> tuple[PoseSample, FrameFate, AccessUnit | None]:
        """The frame of a pose sample through the camera noise and the drone's encoder (no
        faults); None for a frame the noise dropped."""
        frame, fate = self.picture(sample)
        return sample, fate, (self.encoder.encode_access_unit(frame) if frame is not None else None)

    def decoded(self, unit: AccessUnit) -> tuple[np.ndarray, tuple[AccessUnit, ...]]:
        """The receiver's picture of one access unit (read-only), and the unit."""
        decoded = self.decoder.decode_access_unit(unit.data)
        if len(decoded) != 1:
            raise RuntimeError(f"the simulated camera's H.264 decoder returned {len(decoded)} frames "
                               "for one access unit (expected 1)")
        decoded[0].setflags(write=False)
        return decoded[0], (unit,)

    def through_codec(self, frame: np.ndarray) -> tuple[np.ndarray, tuple[AccessUnit, ...]]:
        """Encode a frame as the drone's firmware does and decode it as the receiver does.
        A dropped frame never reaches here: the AR.Drone 2.0 streams over TCP, so a frame
        the link cannot carry is one the firmware skipped, not a hole in the stream."""
        return self.decoded(self.encoder.encode_access_unit(frame))
