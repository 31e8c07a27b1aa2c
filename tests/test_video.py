"""The camera's H.264 stream: the fixed colour conversion, a deterministic encoder, keyframes
that carry their parameter sets, a bitrate near the profile's, and the profile's codec keys."""

from __future__ import annotations

import hashlib

import cv2
import numpy as np
import pytest

from control.command import VelocityCommand
from robots.profiles import parse_profile
from robots.schema import ConfigError, load_yaml
from robots.sim.simulator import Simulation
from robots.video import (
    H264Decoder,
    H264Encoder,
    bgr_to_i420,
    bgr_to_i420_upscaled,
    i420_shape,
    i420_to_bgr,
    is_self_contained_keyframe,
    nal_unit_types,
)


def bt601_limited_to_bgr(y: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The standard's formula (Rec. ITU-R BT.601, 8-bit limited range), chroma repeated."""
    cb = np.repeat(np.repeat(u, 2, 0), 2, 1).astype(float) - 128
    cr = np.repeat(np.repeat(v, 2, 0), 2, 1).astype(float) - 128
    luma = (y.astype(float) - 16) * 1.164
    bgr = np.dstack([luma + 2.018 * cb, luma - 0.813 * cr - 0.391 * cb, luma + 1.596 * cr])
    return np.clip(np.rint(bgr), 0, 255).astype(np.uint8)


def test_colour_conversion_is_bt601_limited_range_and_pinned():
    rng = np.random.default_rng(0)
    h, w = 64, 96
    y = rng.integers(16, 236, (h, w), dtype=np.uint8)
    u = rng.integers(16, 241, (h // 2, w // 2), dtype=np.uint8)
    v = rng.integers(16, 241, (h // 2, w // 2), dtype=np.uint8)
    planes = np.concatenate([y.ravel(), u.ravel(), v.ravel()]).reshape(h * 3 // 2, w)
    # Fixed-point coefficients: at most one grey level from the real-valued formula.
    assert np.abs(i420_to_bgr(planes).astype(int) - bt601_limited_to_bgr(y, u, v)).max() <= 1
    assert hashlib.sha256(i420_to_bgr(planes).tobytes()).hexdigest()[:16] == "d636f290c7fd5329"
    # Out-of-range codes too (a decoder may emit them): the same bytes, the same pixels.
    wild = rng.integers(0, 256, (h * 3 // 2, w), dtype=np.uint8)
    assert hashlib.sha256(i420_to_bgr(wild).tobytes()).hexdigest()[:16] == "6f3a2cb7dc13b670"
    # Black, white and mid grey survive the round trip through the encoder's conversion.
    for level in (0, 128, 255):
        flat = np.full((4, 4, 3), level, np.uint8)
        assert np.abs(i420_to_bgr(bgr_to_i420(flat)).astype(int) - level).max() <= 1


def test_sensor_frames_convert_at_the_sensor_resolution_as_the_stream_would():
    """The simulated camera converts to YUV at the sensor's resolution and scales the planes
    up: flat colours give the codes of converting the scaled-up BGR frame, and luma follows
    the BGR upscale to within a code."""
    for bgr in ((0, 0, 0), (255, 255, 255), (128, 128, 128), (30, 200, 90), (255, 0, 255), (40, 40, 220)):
        flat = np.full((18, 32, 3), bgr, np.uint8)
        planes = bgr_to_i420_upscaled(flat, 2)
        assert planes.shape == i420_shape(36, 64)
        assert np.abs(planes.astype(int) - bgr_to_i420(np.full((36, 64, 3), bgr, np.uint8))).max() <= 1
        assert np.abs(i420_to_bgr(planes).astype(int) - np.array(bgr)).max() <= 1
    rng = np.random.default_rng(4)
    sensor = cv2.GaussianBlur(rng.integers(0, 256, (90, 160, 3), dtype=np.uint8), (5, 5), 1.5)
    through_bgr = bgr_to_i420(cv2.resize(sensor, (320, 180), interpolation=cv2.INTER_LINEAR))
    assert np.abs(bgr_to_i420_upscaled(sensor, 2)[:180].astype(int) - through_bgr[:180]).max() <= 1
    for scale in (1, 3):
        assert bgr_to_i420_upscaled(sensor[:30, :40], scale).shape == i420_shape(30 * scale, 40 * scale)


def test_the_reused_encoder_picture_gives_the_bytes_of_a_fresh_one():
    """The encoder overwrites one VideoFrame's planes for every frame; libx264 has copied the
    previous picture by then, so the stream equals one encoded from a fresh frame each time,
    and BGR or I420 input of the same frame give the same access unit."""

    class FreshPicture(H264Encoder):
        def _reused_picture(self):
            self._picture = None
            return super()._reused_picture()

    rng = np.random.default_rng(9)
    frames = [cv2.GaussianBlur(rng.integers(0, 256, (72, 128, 3), dtype=np.uint8), (7, 7), 2) for _ in range(20)]
    reused, fresh, planar = (H264Encoder(128, 72, gop=8), FreshPicture(128, 72, gop=8), H264Encoder(128, 72, gop=8))
    a = [reused.encode(f) for f in frames]
    assert a == [fresh.encode(f) for f in frames]
    assert a == [planar.encode(bgr_to_i420(f)) for f in frames]
    with pytest.raises(ValueError, match="I420"):
        reused.encode(np.zeros((72, 128), np.uint8))


def _stream(sim: Simulation, ticks: int) -> list:
    sim.drone.takeoff()
    units = []
    for _ in range(ticks):
        units.append(sim.drone.read().video)
        sim.drone.send(VelocityCommand(vx=0.1))
        sim.step()
    return units


def test_encoded_stream_is_a_function_of_the_seed(paper_scene, ardrone):
    a = _stream(Simulation(paper_scene, ardrone, seed=5, noise="nominal"), 45)
    b = _stream(Simulation(paper_scene, ardrone, seed=5, noise="nominal"), 45)
    c = _stream(Simulation(paper_scene, ardrone, seed=6, noise="nominal"), 45)
    assert a == b
    assert a != c


def test_keyframes_carry_their_parameter_sets_at_the_profile_interval(paper_scene, ardrone):
    ticks = 95
    units = [u for tick in _stream(Simulation(paper_scene, ardrone, seed=2, noise="none"), ticks) for u in tick]
    assert len(units) == ticks       # noise none drops no frame: one access unit a tick
    keys = [i for i, u in enumerate(units) if u.keyframe]
    assert keys == list(range(0, ticks, ardrone.codec.keyframe_interval))
    assert all(is_self_contained_keyframe(units[i].data) for i in keys)
    assert not any(is_self_contained_keyframe(u.data) for i, u in enumerate(units) if i not in keys)
    assert all(5 not in nal_unit_types(u.data) for i, u in enumerate(units) if i not in keys)
    # A decoder that joins at the second keyframe shows every frame from there, and the
    # same pixels as the one that saw the whole stream.
    whole, late = H264Decoder(), H264Decoder()
    first = [whole.decode_access_unit(u.data) for u in units]
    joined = [late.decode_access_unit(u.data) for u in units[keys[1]:]]
    assert all(len(f) == 1 for f in joined)
    assert all(np.array_equal(a[0], b[0]) for a, b in zip(first[keys[1]:], joined))


def test_bitrate_is_near_the_profile(paper_scene, ardrone):
    units = [u for tick in _stream(Simulation(paper_scene, ardrone, seed=3, noise="nominal"), 90) for u in tick]
    kbps = sum(len(u.data) for u in units) * 8 / (len(units) / ardrone.camera.frame_rate) / 1000
    assert 0.5 * ardrone.codec.bitrate_kbps <= kbps <= 1.3 * ardrone.codec.bitrate_kbps


def test_encoder_refuses_what_yuv420_cannot_hold():
    with pytest.raises(ValueError, match="even frame size"):
        H264Encoder(321, 240)


@pytest.mark.parametrize(("key", "value", "message"), [
    ("profile", "extended", "camera.codec.profile: expected one of baseline, main, high"),
    ("bitrate_kbps", 0, "camera.codec.bitrate_kbps"),
    ("keyframe_interval", 0, "camera.codec.keyframe_interval"),
])
def test_profile_codec_keys_are_checked(key, value, message):
    from importlib import resources
    from pathlib import Path
    data = load_yaml(Path(str(resources.files("robots") / "platforms" / "ardrone2.yaml")))
    data["camera"]["codec"][key] = value
    with pytest.raises(ConfigError, match=message.replace(".", r"\.")):
        parse_profile(data, "p.yaml")
