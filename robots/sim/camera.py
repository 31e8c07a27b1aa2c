"""The simulated bottom camera: pinhole projection of textured horizontal planes (the floor
and the CoBot's deck) from the drone's full pose, so tilt shows as perspective.

Frames: world x east, y north, z up; body FLU; the camera looks down with image up = body
forward and image right = body right (ARCHITECTURE.md). One homography per plane, so a frame costs
one `cv2.warpPerspective` of the floor plus one of the deck's bounding box when it is in view.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from robots.interfaces import Pose2D
from robots.profiles import CameraIntrinsics
from robots.sim.floorplan import OFF_FLOOR_BGR, TexturedPlane

# Body FLU -> camera (OpenCV x right, y down, z along the optical axis): x_c = -y_b,
# y_c = -x_b, z_c = -z_b.
BODY_TO_CAMERA = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


@dataclass(frozen=True)
class CameraPose:
    """Where the camera is: position (m) and attitude (rad, ZYX: yaw, then pitch, then roll).
    Positive pitch is nose down (FLU), positive roll is left side up."""

    x: float
    y: float
    z: float
    yaw: float = 0.0
    pitch: float = 0.0
    roll: float = 0.0


def body_to_world(pose: CameraPose) -> np.ndarray:
    cy, sy = math.cos(pose.yaw), math.sin(pose.yaw)
    cp, sp = math.cos(pose.pitch), math.sin(pose.pitch)
    cr, sr = math.cos(pose.roll), math.sin(pose.roll)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


def intrinsic_matrix(camera: CameraIntrinsics) -> np.ndarray:
    return np.array([[camera.fx, 0.0, camera.cx], [0.0, camera.fy, camera.cy], [0.0, 0.0, 1.0]])


def plane_homography(camera: CameraIntrinsics, pose: CameraPose, plane_z: float) -> np.ndarray:
    """3x3 H mapping plane points (X, Y, 1) at height `plane_z` to pixels (u, v, 1)."""
    world_to_cam = BODY_TO_CAMERA @ body_to_world(pose).T
    centre = np.array([pose.x, pose.y, pose.z])
    t = world_to_cam[:, 2] * plane_z - world_to_cam @ centre
    return intrinsic_matrix(camera) @ np.column_stack([world_to_cam[:, 0], world_to_cam[:, 1], t])


def project(camera: CameraIntrinsics, pose: CameraPose, x: float, y: float, z: float = 0.0
            ) -> tuple[float, float] | None:
    """Pixel of a world point, or None when it is behind the camera."""
    world_to_cam = BODY_TO_CAMERA @ body_to_world(pose).T
    p = world_to_cam @ (np.array([x, y, z]) - np.array([pose.x, pose.y, pose.z]))
    if p[2] <= 1e-9:
        return None
    return (camera.fx * p[0] / p[2] + camera.cx, camera.fy * p[1] / p[2] + camera.cy)


def cobot_plane_transform(cobot: Pose2D) -> np.ndarray:
    """(X, Y, 1) in the CoBot frame (x forward, y left) -> world (X, Y, 1)."""
    c, s = math.cos(cobot.theta), math.sin(cobot.theta)
    return np.array([[c, -s, cobot.x], [s, c, cobot.y], [0.0, 0.0, 1.0]])


class BottomCameraRenderer:
    """Renders the clean (noise-free) bottom-camera frame for a camera pose."""

    def __init__(self, camera: CameraIntrinsics, floor: TexturedPlane,
                 deck: TexturedPlane | None = None, deck_height_m: float = 0.0) -> None:
        self.camera = camera
        self.floor = floor
        self.deck = deck
        self.deck_height_m = deck_height_m
        self._size = (camera.width, camera.height)
        if deck is not None:
            assert deck.mask is not None
            # Deck corners in its own plane, to find where it lands in the image.
            h, w = deck.mask.shape
            corners = np.array([[0, 0, 1], [w - 1, 0, 1], [w - 1, h - 1, 1], [0, h - 1, 1]], float).T
            self._deck_corners = deck.texel_to_plane @ corners   # in the deck's own plane
            self._deck_radius = float(np.max(np.hypot(self._deck_corners[0], self._deck_corners[1])))
            self._deck_rgba = np.dstack([deck.image, deck.mask])

    def render(self, pose: CameraPose, cobot: Pose2D | None = None,
               out: np.ndarray | None = None) -> np.ndarray:
        h_floor = plane_homography(self.camera, pose, 0.0) @ self.floor.texel_to_plane
        # Handing OpenCV the pixel -> texel map directly is ~25 % faster than letting it invert.
        frame = cv2.warpPerspective(self.floor.image, np.linalg.inv(h_floor), self._size, dst=out,
                                    flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                    borderMode=cv2.BORDER_CONSTANT, borderValue=OFF_FLOOR_BGR)
        if (self.deck is not None and cobot is not None and pose.z > self.deck_height_m + 1e-3
                and self._deck_may_be_visible(pose, cobot)):
            self._draw_deck(frame, pose, cobot)
        return frame

    def _deck_may_be_visible(self, pose: CameraPose, cobot: Pose2D) -> bool:
        # Cheap cull: the deck is out of view when it is farther than the frame's half
        # diagonal (with a generous allowance for tilt) seen from the deck's height.
        height = pose.z - self.deck_height_m
        half_diag = 0.5 * math.hypot(self.camera.width / self.camera.fx, self.camera.height / self.camera.fy)
        reach = height * (half_diag + 0.6) + self._deck_radius
        return math.hypot(cobot.x - pose.x, cobot.y - pose.y) <= reach

    def _draw_deck(self, frame: np.ndarray, pose: CameraPose, cobot: Pose2D) -> None:
        plane_to_image = plane_homography(self.camera, pose, self.deck_height_m) @ cobot_plane_transform(cobot)
        h_deck = plane_to_image @ self.deck.texel_to_plane
        corners = plane_to_image @ self._deck_corners
        if np.any(corners[2] <= 0):
            return
        u = corners[0] / corners[2]
        v = corners[1] / corners[2]
        x0, x1 = max(0, int(math.floor(u.min()))), min(self._size[0], int(math.ceil(u.max())) + 1)
        y0, y1 = max(0, int(math.floor(v.min()))), min(self._size[1], int(math.ceil(v.max())) + 1)
        if x1 <= x0 or y1 <= y0:
            return
        shift = np.array([[1.0, 0.0, -x0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]])
        warped = cv2.warpPerspective(self._deck_rgba, np.linalg.inv(shift @ h_deck), (x1 - x0, y1 - y0),
                                     flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                     borderMode=cv2.BORDER_CONSTANT,
                                     borderValue=(0, 0, 0, 0))
        roi = frame[y0:y1, x0:x1]
        # Threshold the interpolated alpha at half, then copy under the mask (OpenCV is
        # ~10x faster at this than numpy's masked copy).
        _, mask = cv2.threshold(cv2.extractChannel(warped, 3), 127, 255, cv2.THRESH_BINARY)
        cv2.copyTo(cv2.cvtColor(warped, cv2.COLOR_BGRA2BGR), mask, roi)


def floor_footprint(camera: CameraIntrinsics, pose: CameraPose, margin_m: float = 0.0) -> np.ndarray | None:
    """The (4, 2) floor quadrilateral (world x, y) where an object `2 * margin_m` across is
    seen whole by the camera at `pose` (its attitude included), or None when the floor is
    not below the whole image (upside down, or on the floor)."""
    if pose.z <= 1e-3:
        return None
    mu, mv = margin_m * camera.fx / pose.z, margin_m * camera.fy / pose.z
    if 2 * mu >= camera.width or 2 * mv >= camera.height:
        return None
    pixels = np.array([[mu, mv, 1.0], [camera.width - mu, mv, 1.0], [camera.width - mu, camera.height - mv, 1.0],
                       [mu, camera.height - mv, 1.0]]).T
    floor = np.linalg.solve(plane_homography(camera, pose, 0.0), pixels)
    if np.any(floor[2] * np.sign(floor[2][0]) <= 0):
        return None
    return (floor[:2] / floor[2]).T
