"""Bottom-camera geometry: markers appear where the pinhole model says, to within a pixel."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from robots.sim.camera import BottomCameraRenderer, CameraPose, project
from robots.sim.floorplan import build_floor
from tests.simworld import make_world

PINK_LO, PINK_HI = (150, 100, 150), (175, 255, 255)


def pink_centroid(frame: np.ndarray) -> tuple[float, float] | None:
    mask = cv2.inRange(cv2.cvtColor(frame, cv2.COLOR_BGR2HSV), PINK_LO, PINK_HI)
    m = cv2.moments(mask, binaryImage=True)
    if m["m00"] < 20:
        return None
    return m["m10"] / m["m00"], m["m01"] / m["m00"]


@pytest.fixture(scope="module")
def marker_world():
    return make_world(markers=[{"name": "target", "kind": "colour", "colour": "pink",
                                "size": 0.12, "position": [3.0, 2.5]}])


@pytest.fixture(scope="module")
def renderer(marker_world, ardrone):
    return BottomCameraRenderer(ardrone.camera, build_floor(marker_world))


def test_footprint_at_one_metre(ardrone):
    across, along = ardrone.camera.footprint_m(1.0)
    assert across == pytest.approx(0.91, abs=0.01)
    assert along == pytest.approx(0.51, abs=0.01)
    fov = ardrone.camera.fov_deg
    assert fov[0] == pytest.approx(49, abs=0.5) and fov[1] == pytest.approx(29, abs=0.5)
    # The image corners seen from 1 m straight down land on that footprint.
    pose = CameraPose(3.0, 2.5, 1.0, yaw=0.0)
    u0, _ = project(ardrone.camera, pose, 3.0, 2.5 + across / 2)   # left edge (body +y)
    u1, _ = project(ardrone.camera, pose, 3.0, 2.5 - across / 2)
    _, v0 = project(ardrone.camera, pose, 3.0 + along / 2, 2.5)     # top edge (forward)
    assert u0 == pytest.approx(ardrone.camera.cx - 320, abs=1e-6)
    assert u1 == pytest.approx(ardrone.camera.cx + 320, abs=1e-6)
    assert v0 == pytest.approx(ardrone.camera.cy - 180, abs=1e-6)


@pytest.mark.parametrize("dx,dy,alt,yaw_deg", [
    (0.0, 0.0, 1.0, 0), (0.2, 0.0, 1.0, 0), (0.0, -0.3, 1.0, 0), (0.15, 0.25, 1.3, 0),
    (0.1, -0.1, 0.8, 37), (-0.2, 0.1, 1.5, -120), (0.3, 0.1, 1.0, 90)])
def test_marker_appears_at_predicted_pixel(renderer, ardrone, dx, dy, alt, yaw_deg):
    """The marker at a known offset from the drone appears at the pinhole projection (1 px)."""
    pose = CameraPose(3.0 - dx, 2.5 - dy, alt, yaw=math.radians(yaw_deg))
    frame = renderer.render(pose)
    seen = pink_centroid(frame)
    expected = project(ardrone.camera, pose, 3.0, 2.5)
    assert seen is not None
    assert math.dist(seen, expected) <= 1.0
    # And the offset means what the frames say: forward is image up, left is image left.
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    fwd, left = c * dx + s * dy, -s * dx + c * dy
    assert expected[1] == pytest.approx(ardrone.camera.cy - fwd * ardrone.camera.fy / alt, abs=1e-6)
    assert expected[0] == pytest.approx(ardrone.camera.cx - left * ardrone.camera.fx / alt, abs=1e-6)


def test_marker_two_metres_ahead_enters_view_where_geometry_says(renderer, ardrone):
    """At 1 m altitude a marker 2.0 m ahead is out of view; it enters when its near edge
    crosses the top of the footprint: at 2.0 - 0.256 - radius of travel."""
    radius = 0.06
    half_along = ardrone.camera.cy / ardrone.camera.fy * 1.0
    assert pink_centroid(renderer.render(CameraPose(1.0, 2.5, 1.0))) is None
    enter = 2.0 - half_along - radius
    assert pink_centroid(renderer.render(CameraPose(1.0 + enter - 0.02, 2.5, 1.0))) is None
    seen = pink_centroid(renderer.render(CameraPose(1.0 + enter + 0.02, 2.5, 1.0)))
    assert seen is not None and seen[1] < 10


def test_tilt_shows_as_perspective(renderer, ardrone):
    """Nose-down pitch turns the camera backwards: the point below moves up the image by
    fy * tan(pitch); roll left-side-up moves it right."""
    pitch = math.radians(8)
    u, v = project(ardrone.camera, CameraPose(3.0, 2.5, 1.0, pitch=pitch), 3.0, 2.5)
    assert v == pytest.approx(ardrone.camera.cy - ardrone.camera.fy * math.tan(pitch), abs=1e-6)
    seen = pink_centroid(renderer.render(CameraPose(3.0, 2.5, 1.0, pitch=pitch)))
    assert math.dist(seen, (u, v)) <= 1.5
    u, v = project(ardrone.camera, CameraPose(3.0, 2.5, 1.0, roll=math.radians(8)), 3.0, 2.5)
    assert u > ardrone.camera.cx + 90
    # A square seen tilted is no longer a square: the far side is shorter (perspective).
    near = project(ardrone.camera, CameraPose(3.0, 2.5, 1.0, pitch=pitch), 3.3, 2.6)
    far = project(ardrone.camera, CameraPose(3.0, 2.5, 1.0, pitch=pitch), 3.3, 2.4)
    near2 = project(ardrone.camera, CameraPose(3.0, 2.5, 1.0, pitch=pitch), 2.7, 2.6)
    far2 = project(ardrone.camera, CameraPose(3.0, 2.5, 1.0, pitch=pitch), 2.7, 2.4)
    assert abs(far[0] - near[0]) != pytest.approx(abs(far2[0] - near2[0]), abs=1.0)


def test_frames_have_the_contract_shape(renderer):
    frame = renderer.render(CameraPose(3.0, 2.5, 1.0))
    assert frame.shape == (360, 640, 3) and frame.dtype == np.uint8


def test_floor_is_textured_not_flat(paper_scene, office_scene):
    for scene in (paper_scene, office_scene):
        patch = scene.floor.image[200:500, 200:500].astype(float)
        assert patch.std() > 6.0      # real clutter for thresholds and odometry
        # and fine structure, not only a gradient: neighbouring texels differ
        assert np.abs(np.diff(patch, axis=1)).mean() > 2.0


@pytest.mark.parametrize("i420", [False, True])
@pytest.mark.parametrize("dx,dy,alt,yaw_deg", [(0.0, 0.0, 1.0, 0), (0.15, 0.25, 1.3, 0), (-0.2, 0.1, 1.5, -120)])
def test_stream_scaled_from_the_sensor_keeps_the_pinhole_geometry(marker_world, ardrone, dx, dy, alt, yaw_deg, i420):
    """The simulator renders the sensor's image (ardrone2: QVGA-class, sensor_scale 2) and
    scales it to the 640x360 stream, as BGR or as the I420 planes the simulated camera hands
    its encoder: the marker still lands within a pixel of the stream's pinhole projection."""
    from robots.sim.noise import CameraNoise
    from robots.video import i420_to_bgr

    cam = ardrone.camera
    assert cam.sensor_scale == 2 and (cam.sensor.width, cam.sensor.height) == (320, 180)
    sensor = BottomCameraRenderer(cam.sensor, build_floor(marker_world))
    clean = ardrone.noise_level("none")
    pose = CameraPose(3.0 - dx, 2.5 - dy, alt, yaw=math.radians(yaw_deg))
    frame, _ = CameraNoise(clean, np.random.default_rng(0), cam.height, cam.width, cam.sensor_scale
                           ).apply(sensor.render(pose), i420=i420)
    if i420:
        assert frame.shape == (540, 640)
        frame = i420_to_bgr(frame)
    assert frame.shape == (360, 640, 3)
    seen = pink_centroid(frame)
    assert seen is not None
    assert math.dist(seen, project(cam, pose, 3.0, 2.5)) <= 1.0


def test_sensor_noise_keeps_its_stream_sigma(ardrone):
    """Noise drawn at the sensor's resolution is scaled so that the upscaled stream frame is
    as noisy per pixel as noise drawn at the stream's resolution."""
    from robots.sim.noise import CameraNoise

    cam = ardrone.camera
    level = ardrone.noise_level("nominal")
    still = type(level)(**{**level.__dict__, "drop_rate": 0.0, "freeze_rate": 0.0, "exposure_drift": 0.0})

    def grey_std(scale: int) -> float:
        noise = CameraNoise(still, np.random.default_rng(3), cam.height, cam.width, scale)
        frame, _ = noise.apply(np.full((cam.height // scale, cam.width // scale, 3), 128, np.uint8))
        assert frame.shape == (cam.height, cam.width, 3)
        return float(np.std(frame[4:-4, 4:-4].astype(float)))

    assert grey_std(cam.sensor_scale) == pytest.approx(grey_std(1), rel=0.05)
