"""Vision: named markers from the mission config, detected once per frame (perception.vision)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from perception import ColourDetector, FiducialDetector, Vision
from perception import synthetic as sy

PINK = (180, 105, 255)
BLUE = (200, 80, 20)

SPECS = {
    "target": {"colour": "pink"},
    "home": {"colour": "blue"},
    "pad": {"apriltag": 3},
    "tag": {"aruco": 7, "dictionary": "DICT_4X4_50"},
}


def _scene(rng, sigma=3.0):
    f = sy.floor("carpet", rng)
    sy.draw_disc(f, (120.25, 90.5), 25.0, PINK)
    sy.draw_disc(f, (500.0, 260.0), 40.0, BLUE)
    sy.draw_tag(f, cv2.aruco.DICT_APRILTAG_36h11, 3, (320.0, 180.0), 50, 15.0)
    sy.draw_tag(f, cv2.aruco.DICT_4X4_50, 7, (520.0, 80.0), 40, -30.0)
    return sy.add_noise(f, sigma, rng)


@pytest.fixture
def counters(monkeypatch):
    """Counts calls into the per-detector work by wrapping the detector classes."""
    calls = {"colour": 0, "fiducial": 0}
    colour_impl, fid_impl = ColourDetector.detect_hsv, FiducialDetector.detect_gray

    def colour(self, *a, **k):
        calls["colour"] += 1
        return colour_impl(self, *a, **k)

    def fiducial(self, *a, **k):
        calls["fiducial"] += 1
        return fid_impl(self, *a, **k)

    monkeypatch.setattr(ColourDetector, "detect_hsv", colour)
    monkeypatch.setattr(FiducialDetector, "detect_gray", fiducial)
    return calls


def test_detects_every_named_marker():
    vision = Vision(SPECS)
    found = vision.detect(_scene(np.random.default_rng(1)), stamp_ns=1)
    assert list(found) == ["target", "home", "pad", "tag"]
    (t,), (h,), (p,), (g,) = found["target"], found["home"], found["pad"], found["tag"]
    assert (t.marker, t.kind) == ("target", "colour") and math.hypot(t.u - 120.25, t.v - 90.5) < 1
    assert (h.marker, h.kind) == ("home", "colour") and math.hypot(h.u - 500, h.v - 260) < 1
    assert (p.marker, p.kind, p.tag_id) == ("pad", "apriltag", 3) and math.hypot(p.u - 320, p.v - 180) < 1
    assert abs(p.yaw - math.radians(-15)) < 0.05
    assert (g.marker, g.kind, g.tag_id) == ("tag", "aruco", 7) and math.hypot(g.u - 520, g.v - 80) < 1
    assert abs(g.yaw - math.radians(30)) < 0.05
    assert vision.markers == ("target", "home", "pad", "tag")
    assert vision.kind("home") == "colour" and vision.kind("pad") == "fiducial"


def test_same_stamp_is_cached_without_recompute(counters):
    vision = Vision(SPECS)
    frame = _scene(np.random.default_rng(2))
    first = vision.detect(frame, stamp_ns=100)
    # Two colour markers, and two fiducial markers in two different dictionaries.
    assert counters == {"colour": 2, "fiducial": 2}
    again = vision.detect(frame, stamp_ns=100)
    assert again is first
    # Even a different frame object with the same stamp is served from the cache.
    assert vision.detect(frame.copy(), stamp_ns=100) is first
    assert vision.get("target", frame, 100) is first["target"][0]
    assert vision.get("pad", None, 100) is first["pad"][0]
    assert counters == {"colour": 2, "fiducial": 2}
    # A new stamp recomputes once.
    fresh = vision.detect(frame, stamp_ns=133_333_333)
    assert fresh is not first and fresh == first
    assert counters == {"colour": 4, "fiducial": 4}


def test_fiducial_markers_of_one_dictionary_share_one_pass(counters):
    rng = np.random.default_rng(3)
    f = sy.floor("tile", rng)
    sy.draw_tag(f, cv2.aruco.DICT_APRILTAG_36h11, 3, (150.0, 180.0), 40)
    sy.draw_tag(f, cv2.aruco.DICT_APRILTAG_36h11, 4, (450.0, 180.0), 60)
    vision = Vision({"a": {"apriltag": 3}, "b": {"aruco": 4, "dictionary": "DICT_APRILTAG_36H11"}, "any": {"apriltag": None}})
    found = vision.detect(f, 7)
    assert counters["fiducial"] == 1
    assert [d.tag_id for d in found["a"]] == [3] and found["a"][0].marker == "a"
    assert [d.tag_id for d in found["b"]] == [4] and found["b"][0].marker == "b"
    assert [d.tag_id for d in found["any"]] == [4, 3]  # largest first
    assert all(d.marker == "any" for d in found["any"])


def test_dropped_frame_gives_no_detections(counters):
    vision = Vision(SPECS)
    found = vision.detect(None, stamp_ns=5)
    assert found == {name: () for name in SPECS}
    assert vision.get("target", None, 5) is None
    assert counters == {"colour": 0, "fiducial": 0}
    # The next real frame is detected normally.
    assert vision.get("target", _scene(np.random.default_rng(4)), 6) is not None


def test_get_returns_largest_and_none_when_absent():
    rng = np.random.default_rng(5)
    f = sy.floor("wood", rng)
    sy.draw_disc(f, (100.0, 100.0), 15.0, PINK)
    sy.draw_disc(f, (400.0, 250.0), 30.0, PINK)
    vision = Vision({"target": {"colour": "pink"}, "home": {"colour": "blue"}})
    best = vision.get("target", f, 1)
    assert best is not None and math.hypot(best.u - 400, best.v - 250) < 1
    assert vision.get("home", f, 1) is None
    with pytest.raises(KeyError, match="Unknown marker 'nope'"):
        vision.get("nope", f, 1)


def test_colour_dict_specs_and_color_alias():
    rng = np.random.default_rng(6)
    f = sy.floor("carpet", rng)
    sy.draw_disc(f, (300.0, 200.0), 20.0, PINK)
    vision = Vision(
        {"a": {"color": "pink"}, "b": {"colour": {"h": [150, 169], "s": [70, 255], "v": [100, 255], "min_area": 2000}}}
    )
    found = vision.detect(f, 1)
    assert len(found["a"]) == 1
    assert found["b"] == ()  # the disc (~1300 px) is under b's minimum area


def test_results_are_read_only_sequences():
    found = Vision(SPECS).detect(_scene(np.random.default_rng(7)), 1)
    assert all(isinstance(v, tuple) for v in found.values())


def test_grayscale_frame_is_fine_for_fiducials_only():
    f = cv2.cvtColor(_scene(np.random.default_rng(8)), cv2.COLOR_BGR2GRAY)
    assert Vision({"pad": {"apriltag": 3}}).get("pad", f, 1).tag_id == 3
    with pytest.raises(ValueError, match="BGR"):
        Vision({"target": {"colour": "pink"}}).detect(f, 1)


@pytest.mark.parametrize(
    "specs, text",
    [
        ({"target": {"colour": "pink", "size": 3}}, "Marker 'target': unknown key 'size'"),
        ({"pad": {"apriltag": 3, "colour": "blue"}}, "Marker 'pad': spec must have exactly one of"),
        ({"pad": {}}, "Marker 'pad': spec must have exactly one of"),
        ({"pad": {"dictionary": "DICT_4X4_50"}}, "Marker 'pad'"),
        ({"pad": {"apriltag": 3, "id": 3}}, "Marker 'pad': unknown key 'id'"),
        ({"target": {"colour": "puce"}}, "Marker 'target': Unknown colour name 'puce'"),
        ({"target": {"colour": {"h": [0, 300]}}}, "Marker 'target': Colour spec field 'h'"),
        ({"pad": {"apriltag": 3, "dictionary": "DICT_4X4_50"}}, "Marker 'pad': 'apriltag' needs a DICT_APRILTAG_"),
        ({"tag": {"aruco": 7, "dictionary": "DICT_NOPE"}}, "Marker 'tag': Unknown fiducial dictionary"),
        ({"tag": {"aruco": 60, "dictionary": "DICT_4X4_50"}}, "Marker 'tag': tag id must be 0..49"),
        ({"tag": {"aruco": "7"}}, "Marker 'tag': 'aruco' must be a tag id"),
        ({"tag": {"aruco": True}}, "Marker 'tag': 'aruco' must be a tag id"),
        ({"target": "pink"}, "Marker 'target': spec must be a mapping"),
        ({"": {"colour": "pink"}}, "non-empty strings"),
    ],
)
def test_bad_specs_raise_value_error_naming_marker_and_key(specs, text):
    with pytest.raises(ValueError) as err:
        Vision(specs)
    assert text in str(err.value)


# --- a marker the frame cuts off (issue 30) ------------------------------------------------

def test_a_cut_off_pad_is_centred_on_its_size_from_the_axis_that_shows_it_whole():
    from perception.framing import frame_cut

    # 480 px wide, cut off at the bottom of a 640x360 frame from v = 30: its centre is
    # 240 px below its top edge, not the middle of the part in view (195).
    cut = frame_cut((80, 30, 480, 330), (320.0, 190.0), 640, 360)
    assert (cut.cut_u, cut.cut_v, cut.size_px) == ("", "high", 480.0)
    assert (cut.u, cut.v) == (320.0, 270.0) and not cut.fills
    assert not cut.fits((319.5, 218.7), 640, 360)
    # top and bottom both cut: the v centre is unobservable, u is the blob's own
    full = frame_cut((120, 0, 484, 360), (362.0, 179.5), 640, 360)
    assert full.fills and full.cut_v == "both" and full.v is None and full.u == 362.0
    # wholly in view: the detection's own centre; a 218 px pad fits when centred
    whole = frame_cut((210, 110, 218, 218), (319.0, 219.0), 640, 360)
    assert not whole.cut and (whole.u, whole.v) == (319.0, 219.0)
    assert whole.fits((319.5, 218.7), 640, 360)
    # cut on both axes with no size of this frame: the caller's size, else none
    corner = frame_cut((0, 0, 200, 150), (90.0, 70.0), 640, 360)
    assert corner.size_px is None and corner.u is None
    assert frame_cut((0, 0, 200, 150), (90.0, 70.0), 640, 360, size_px=300.0).u == 200.0 - 150.0
