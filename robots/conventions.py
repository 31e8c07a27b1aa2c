"""How a platform's wire data relate to the interface's frames: the `conventions:` section
of a platform profile, and the pure conversions both ways.

The backends read telemetry and pictures through `Conventions` (wire -> interface); the
loopback emulators write them through the inverse functions (interface -> wire), so a test
can set the emulated drone to one convention and the profile to another and watch the
difference show (`cosearch drone check --fly` does exactly that on hardware).

Wire axes, before any convention: velocity (x, y) along the platform's documented forward
and right axes, in `velocity_unit_mps`; attitude (roll, pitch, yaw) in the aircraft
convention (roll right-down, pitch nose-up, yaw clockwise positive). The interface is FLU
(REP 103): (forward, left) velocity, attitude roll right-down, pitch nose-down, yaw
counter-clockwise positive. Pictures: the interface wants image-up = the drone's forward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from robots.interfaces import FrameView

VELOCITY_FRAMES = ("body", "heading0")
ROTATIONS_DEG = (0, 90, 180, 270)
_CV_ROTATE = {90: cv2.ROTATE_90_CLOCKWISE, 180: cv2.ROTATE_180, 270: cv2.ROTATE_90_COUNTERCLOCKWISE}
_CV_UNROTATE = {90: cv2.ROTATE_90_COUNTERCLOCKWISE, 180: cv2.ROTATE_180, 270: cv2.ROTATE_90_CLOCKWISE}


@dataclass(frozen=True)
class Conventions:
    """velocity_frame: `body` (x ahead of the drone now) or `heading0` (x along the heading
    at power-on: rotated into the body by the reported yaw); velocity_sign: (sx, sy), the
    sign of the wire x and y relative to forward and right; velocity_unit_mps: one wire
    unit in m/s; attitude_sign: (roll, pitch, yaw) wire signs relative to the aircraft
    convention; camera_rotation_deg: the clockwise rotation that turns the decoded picture
    image-up-forward; camera_crop: (x, y, width, height) of the camera view inside the
    decoded buffer, or None for the whole buffer."""

    velocity_frame: str = "body"
    velocity_sign: tuple[int, int] = (1, 1)
    velocity_unit_mps: float = 1.0
    attitude_sign: tuple[int, int, int] = (1, 1, 1)
    camera_rotation_deg: int = 0
    camera_crop: tuple[int, int, int, int] | None = None

    # Telemetry ------------------------------------------------------------------------
    def body_velocity(self, wire_x: float, wire_y: float, yaw_cw_rad: float) -> tuple[float, float]:
        """(forward, left) m/s from wire velocity; `yaw_cw_rad` is the drone's yaw
        clockwise from its power-on heading (used by the heading0 frame only)."""
        ahead = wire_x * self.velocity_sign[0] * self.velocity_unit_mps
        right = wire_y * self.velocity_sign[1] * self.velocity_unit_mps
        if self.velocity_frame == "heading0":
            c, s = math.cos(yaw_cw_rad), math.sin(yaw_cw_rad)
            ahead, right = ahead * c + right * s, -ahead * s + right * c
        return ahead, -right

    def wire_velocity(self, forward: float, left: float, yaw_cw_rad: float) -> tuple[float, float]:
        """The inverse of `body_velocity` (for emulators)."""
        ahead, right = forward, -left
        if self.velocity_frame == "heading0":
            c, s = math.cos(yaw_cw_rad), math.sin(yaw_cw_rad)
            ahead, right = ahead * c - right * s, ahead * s + right * c
        return (ahead / self.velocity_unit_mps * self.velocity_sign[0],
                right / self.velocity_unit_mps * self.velocity_sign[1])

    def flu_attitude(self, roll: float, pitch: float, yaw: float) -> tuple[float, float, float]:
        """FLU (roll, pitch, yaw) from wire aircraft-convention angles (same unit out)."""
        sr, sp, sy = self.attitude_sign
        return roll * sr, -pitch * sp, -yaw * sy

    def wire_attitude(self, roll: float, pitch: float, yaw: float) -> tuple[float, float, float]:
        """The inverse of `flu_attitude` (for emulators)."""
        sr, sp, sy = self.attitude_sign
        return roll * sr, -pitch * sp, -yaw * sy

    # Pictures -------------------------------------------------------------------------
    def view(self, buffer: np.ndarray) -> np.ndarray | None:
        """The camera view, image-up-forward, from one decoded buffer; None when the
        buffer is smaller than the crop."""
        if self.camera_crop is not None:
            x, y, w, h = self.camera_crop
            if buffer.shape[0] < y + h or buffer.shape[1] < x + w:
                return None
            buffer = buffer[y:y + h, x:x + w]
        if self.camera_rotation_deg:
            buffer = cv2.rotate(buffer, _CV_ROTATE[self.camera_rotation_deg])
        return buffer

    def view_size(self, buffer_width: int, buffer_height: int) -> tuple[int, int]:
        """(width, height) of `view` for a buffer of that size."""
        if self.camera_crop is not None:
            buffer_width, buffer_height = self.camera_crop[2], self.camera_crop[3]
        if self.camera_rotation_deg in (90, 270):
            return buffer_height, buffer_width
        return buffer_width, buffer_height

    def frame_view(self, buffer_width: int, buffer_height: int, out_width: int,
                   out_height: int) -> FrameView:
        """The crop, turn and scale that make the interface frame of a decoded buffer of that
        size: the view, its centre band at the output aspect (pixels stay square), scaled to
        the output size. A log records it, so a replay makes the same frames."""
        cx, cy, cw, ch = self.camera_crop or (0, 0, buffer_width, buffer_height)
        vw, vh = self.view_size(buffer_width, buffer_height)
        x0, y0, x1, y1 = centre_band(vw, vh, out_width, out_height)
        # the band in the turned view, mapped back onto the unturned crop (cv2.rotate's maps)
        if self.camera_rotation_deg == 90:
            x0, y0, x1, y1 = y0, ch - x1, y1, ch - x0
        elif self.camera_rotation_deg == 180:
            x0, y0, x1, y1 = cw - x1, ch - y1, cw - x0, ch - y0
        elif self.camera_rotation_deg == 270:
            x0, y0, x1, y1 = cw - y1, x0, cw - y0, x1
        return FrameView(crop=(cx + x0, cy + y0, cx + x1, cy + y1), size=(out_width, out_height),
                         rotation_deg=self.camera_rotation_deg)

    def frame(self, buffer: np.ndarray, out_width: int, out_height: int) -> np.ndarray | None:
        """The interface frame of one decoded buffer (`frame_view`); None when the buffer is
        smaller than the crop."""
        return apply_view(self.frame_view(buffer.shape[1], buffer.shape[0], out_width, out_height), buffer)

    def unrotate(self, view: np.ndarray) -> np.ndarray:
        """An image-up-forward view as the camera sends it (for emulators)."""
        if self.camera_rotation_deg:
            return cv2.rotate(view, _CV_UNROTATE[self.camera_rotation_deg])
        return view


def centre_band(width: int, height: int, out_width: int, out_height: int) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1) of the largest centred box of a width x height image with the
    output's aspect ratio."""
    band = int(round(width * out_height / out_width))
    if band <= height:                       # wider output: keep full width, crop rows
        y0 = (height - band) // 2
        return 0, y0, width, y0 + band
    cols = int(round(height * out_width / out_height))
    x0 = (width - cols) // 2
    return x0, 0, x0 + cols, height


def apply_view(view: FrameView, image: np.ndarray) -> np.ndarray | None:
    """The frame `view` makes of a decoded picture (crop, turn clockwise, resize); None when
    the picture is smaller than its crop box."""
    if view.crop is not None:
        x0, y0, x1, y1 = view.crop
        if image.shape[0] < y1 or image.shape[1] < x1:
            return None
        image = image[y0:y1, x0:x1]
    if view.rotation_deg:
        image = cv2.rotate(image, _CV_ROTATE[view.rotation_deg])
    if view.size is not None and image.shape[1::-1] != tuple(view.size):
        image = cv2.resize(image, tuple(view.size), interpolation=cv2.INTER_LINEAR)
    return np.ascontiguousarray(image)
