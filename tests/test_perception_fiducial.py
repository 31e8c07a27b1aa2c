"""Fiducial (ArUco / AprilTag) detection on synthetic frames (perception.fiducial)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from perception import FiducialDetector, dictionary_names
from perception import synthetic as sy

APRIL = cv2.aruco.DICT_APRILTAG_36h11
ARUCO = cv2.aruco.DICT_4X4_50


def _angle_diff(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def _tag_frame(rng, dictionary, tag_id, centre, side, angle_deg, kind="carpet", sigma=3.0):
    f = sy.floor(kind, rng)
    sy.draw_tag(f, dictionary, tag_id, centre, side, angle_deg)
    return sy.add_noise(f, sigma, rng)


@pytest.mark.parametrize("side", [25, 32, 50, 100])
@pytest.mark.parametrize(
    "name, dict_id, tag_id, kind",
    [("DICT_APRILTAG_36h11", APRIL, 3, "apriltag"), ("DICT_4X4_50", ARUCO, 7, "aruco")],
)
def test_detects_id_centre_and_yaw_at_any_rotation(side, name, dict_id, tag_id, kind):
    rng = np.random.default_rng(side + tag_id)
    det = FiducialDetector(name, tag_id=tag_id)
    for angle in (0.0, 30.0, 45.0, 90.0, 135.0, 180.0, -60.0, -150.0):
        centre = (float(rng.uniform(120, 520)), float(rng.uniform(100, 260)))
        floor = sy.FLOOR_KINDS[int(rng.integers(len(sy.FLOOR_KINDS)))]
        found = det.detect(_tag_frame(rng, dict_id, tag_id, centre, side, angle, floor))
        assert len(found) == 1, f"side {side} angle {angle} on {floor}"
        d = found[0]
        assert d.tag_id == tag_id and d.kind == kind and d.marker == f"{kind}:{tag_id}"
        # draw_tag rotates counter-clockwise on screen; yaw is clockwise-positive.
        assert _angle_diff(d.yaw, -math.radians(angle)) < 0.06
        assert math.hypot(d.u - centre[0], d.v - centre[1]) < 1.0
        assert d.area == pytest.approx(side * side, rel=0.15)
        assert d.confidence == 1.0 and len(d.corners) == 4


def test_yaw_convention_upright_and_quarter_turns():
    rng = np.random.default_rng(2)
    det = FiducialDetector("DICT_APRILTAG_36h11")
    expected = {0.0: 0.0, 90.0: -math.pi / 2, -90.0: math.pi / 2, 180.0: math.pi}
    for angle, yaw in expected.items():
        (d,) = det.detect(_tag_frame(rng, APRIL, 5, (320.0, 180.0), 60, angle))
        assert _angle_diff(d.yaw, yaw) < 0.03
    # Upright: corner 0 is top-left, corner 1 top-right, in image coordinates (v down).
    (d,) = det.detect(_tag_frame(rng, APRIL, 5, (320.0, 180.0), 60, 0.0))
    (u0, v0), (u1, v1), (u2, v2), (u3, v3) = d.corners
    assert u0 < u1 and abs(v0 - v1) < 1 and v2 > v1 and u3 < u2
    assert (u0, v0) == pytest.approx((290.0, 150.0), abs=1.0)
    assert d.bbox[0] == pytest.approx(290, abs=2) and d.bbox[2] == pytest.approx(60, abs=2)


def test_25_to_30px_tags_detected_at_random_rotation():
    rng = np.random.default_rng(3)
    det = FiducialDetector("DICT_APRILTAG_36h11", tag_id=0)
    for _ in range(10):
        side = int(rng.integers(25, 31))
        angle = float(rng.uniform(-180, 180))
        assert len(det.detect(_tag_frame(rng, APRIL, 0, (320.0, 180.0), side, angle, sigma=4.0))) == 1


def test_tag_id_filter_and_sorting():
    rng = np.random.default_rng(4)
    f = sy.floor("tile", rng)
    sy.draw_tag(f, APRIL, 5, (150.0, 180.0), 40)
    sy.draw_tag(f, APRIL, 9, (450.0, 180.0), 80, 20.0)
    f = sy.add_noise(f, 3.0, rng)
    every = FiducialDetector("DICT_APRILTAG_36h11").detect(f)
    assert [d.tag_id for d in every] == [9, 5]  # largest first
    (only5,) = FiducialDetector("DICT_APRILTAG_36h11", tag_id=5, name="pad").detect(f)
    assert only5.tag_id == 5 and only5.marker == "pad" and abs(only5.u - 150.0) < 1.0
    assert FiducialDetector("DICT_APRILTAG_36h11", tag_id=6).detect(f) == []
    # Another dictionary does not decode these tags.
    assert FiducialDetector("DICT_4X4_50").detect(f) == []


def test_gray_and_bgr_inputs_agree():
    rng = np.random.default_rng(5)
    f = _tag_frame(rng, ARUCO, 2, (300.0, 200.0), 45, 10.0)
    det = FiducialDetector("DICT_4X4_50")
    assert det.detect(f) == det.detect(cv2.cvtColor(f, cv2.COLOR_BGR2GRAY))


def test_no_tags_on_marker_free_floors():
    rng = np.random.default_rng(6)
    dets = [FiducialDetector("DICT_APRILTAG_36h11"), FiducialDetector("DICT_4X4_50")]
    for i in range(40):
        f = sy.add_noise(sy.floor(sy.FLOOR_KINDS[i % 4], rng), 3.0, rng)
        for det in dets:
            assert det.detect(f) == []


def test_dictionary_names_case_insensitive():
    assert "DICT_APRILTAG_36h11" in dictionary_names()
    a = FiducialDetector("dict_apriltag_36H11")
    assert a.kind == "apriltag"
    assert FiducialDetector("DICT_6X6_250").kind == "aruco"


@pytest.mark.parametrize(
    "kwargs, text",
    [
        ({"dictionary": "DICT_9X9_1"}, "Unknown fiducial dictionary"),
        ({"dictionary": 3}, "dictionary must be a name"),
        ({"tag_id": 50}, "tag_id must be an integer 0..49"),
        ({"tag_id": -1}, "tag_id"),
        ({"tag_id": "7"}, "tag_id"),
    ],
)
def test_bad_arguments_raise_value_error(kwargs, text):
    kwargs = {"dictionary": "DICT_4X4_50", **kwargs}
    with pytest.raises(ValueError, match=text):
        FiducialDetector(**kwargs)


def test_rejects_bad_frames():
    with pytest.raises(ValueError, match="uint8"):
        FiducialDetector().detect(np.zeros((360, 640), np.float32))
