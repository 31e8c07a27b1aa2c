"""Colour-blob detection on synthetic bottom-camera frames (perception.colour)."""

from __future__ import annotations

import json
import math
import zlib

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from perception import BUILTIN_COLOURS, ColourDetector, ColourSpec, Detection, colour_spec, to_hsv
from perception import synthetic as sy

# Nominal marker colours (BGR) from the brief; reds on both sides of the hue wrap.
PINK = (180, 105, 255)
RED = (40, 40, 220)
BLUE = (200, 80, 20)
RED_175 = sy.hsv_to_bgr(175, 200, 220)
RED_3 = sy.hsv_to_bgr(3, 200, 220)
NOMINAL = {
    "pink": PINK,
    "red": RED,
    "orange": (0, 128, 255),
    "yellow": (0, 220, 240),
    "green": (60, 170, 40),
    "blue": BLUE,
}


def _frame_with_disc(rng, kind, centre, radius, bgr, sigma=0.0):
    f = sy.floor(kind, rng)
    sy.draw_disc(f, centre, radius, bgr)
    return sy.add_noise(f, sigma, rng)


def _all_detectors():
    return {name: ColourDetector(name, name) for name in BUILTIN_COLOURS}


def test_nominal_colours_have_expected_hsv():
    # Guards the premise of the ranges: if OpenCV's HSV convention changed, all else is moot.
    hsv = lambda bgr: tuple(int(x) for x in cv2.cvtColor(np.uint8([[bgr]]), cv2.COLOR_BGR2HSV)[0, 0])
    assert hsv(PINK) == (165, 150, 255)
    assert hsv(RED) == (0, 209, 220)
    assert hsv(BLUE)[0] == 110 and hsv(BLUE)[1] > 200
    assert hsv((150, 130, 120)) == (110, 51, 150)


@pytest.mark.parametrize("kind", sy.FLOOR_KINDS)
@pytest.mark.parametrize("colour", sorted(NOMINAL))
def test_centre_within_1px_without_noise(kind, colour):
    rng = np.random.default_rng(zlib.crc32(f"{kind}-{colour}".encode()))
    det = ColourDetector("m", colour)
    for _ in range(4):
        centre = (float(rng.uniform(60, 580)), float(rng.uniform(60, 300)))
        radius = float(rng.uniform(12, 45))
        found = det.detect(_frame_with_disc(rng, kind, centre, radius, NOMINAL[colour]))
        assert len(found) == 1
        d = found[0]
        assert math.hypot(d.u - centre[0], d.v - centre[1]) <= 1.0
        assert d.marker == "m" and d.kind == "colour"
        # Anti-aliased rim pixels count while they read as the marker colour: a 1-2 px wider
        # rim on floors of similar hue (red on wood). The centre is unaffected.
        assert math.pi * (radius - 0.5) ** 2 <= d.area <= math.pi * (radius + 2.0) ** 2
        x, y, w, h = d.bbox
        assert x <= centre[0] <= x + w and y <= centre[1] <= y + h
        assert 0.8 <= d.confidence <= 1.0
        assert d.tag_id is None and d.corners is None and d.yaw is None


@pytest.mark.parametrize("kind", sy.FLOOR_KINDS)
@pytest.mark.parametrize("colour", ["pink", "red", "blue"])
def test_centre_within_3px_with_noise(kind, colour):
    rng = np.random.default_rng(7 + len(kind) + len(colour))
    det = ColourDetector("m", colour)
    for _ in range(5):
        centre = (float(rng.uniform(60, 580)), float(rng.uniform(60, 300)))
        radius = float(rng.uniform(14, 40))
        found = det.detect(_frame_with_disc(rng, kind, centre, radius, NOMINAL[colour], sigma=6.0))
        assert len(found) == 1
        assert math.hypot(found[0].u - centre[0], found[0].v - centre[1]) <= 3.0


@settings(max_examples=40, deadline=None)
@given(
    u=st.floats(40.0, 600.0),
    v=st.floats(40.0, 320.0),
    radius=st.floats(8.0, 35.0),
    seed=st.integers(0, 2**16),
)
def test_subpixel_centre_property(u, v, radius, seed):
    # Sub-pixel: the error stays far below the 1/8 px drawing grid plus blob quantisation.
    rng = np.random.default_rng(seed)
    d = ColourDetector("target", "pink").detect(_frame_with_disc(rng, "carpet", (u, v), radius, PINK))
    assert len(d) == 1
    assert abs(d[0].u - u) <= 0.35 and abs(d[0].v - v) <= 0.35


def test_centre_of_frame_is_320_180():
    f = np.full((360, 640, 3), 128, np.uint8)
    sy.draw_disc(f, (320.0, 180.0), 20.0, BLUE)
    d = ColourDetector("home", "blue").detect(f)[0]
    assert (d.u, d.v) == pytest.approx((320.0, 180.0), abs=0.05)


@pytest.mark.parametrize("bgr", [RED_175, RED_3, RED], ids=["hue175", "hue3", "nominal"])
def test_red_detected_across_hue_wrap(bgr):
    rng = np.random.default_rng(11)
    frame = _frame_with_disc(rng, "tile", (300.4, 170.2), 25.0, bgr, sigma=3.0)
    hits = {n: d.detect(frame) for n, d in _all_detectors().items()}
    assert len(hits["red"]) == 1
    assert math.hypot(hits["red"][0].u - 300.4, hits["red"][0].v - 170.2) <= 1.0
    assert not any(hits[n] for n in hits if n != "red"), "a red disc must read only as red"


def test_hue_wrap_spec_is_two_ranges():
    red = BUILTIN_COLOURS["red"]
    assert red.wraps
    for h in (175, 179, 0, 3, 10):
        assert red.contains_hsv(h, 200, 200)
    for h in (165, 20, 90):
        assert not red.contains_hsv(h, 200, 200)
    assert not BUILTIN_COLOURS["blue"].wraps


@pytest.mark.parametrize("kind", sy.FLOOR_KINDS)
def test_pink_and_red_not_confused(kind):
    rng = np.random.default_rng(5)
    pink, red = ColourDetector("target", "pink"), ColourDetector("x", "red")
    for sigma in (0.0, 6.0):
        f_pink = _frame_with_disc(rng, kind, (200.0, 150.0), 30.0, PINK, sigma)
        assert pink.detect(f_pink) and not red.detect(f_pink)
        for bgr in (RED, RED_175, RED_3):
            f_red = _frame_with_disc(rng, kind, (420.0, 200.0), 30.0, bgr, sigma)
            assert red.detect(f_red) and not pink.detect(f_red)
    # Both in one frame: each detector finds its own disc.
    f = sy.floor(kind, rng)
    sy.draw_disc(f, (200.0, 150.0), 30.0, PINK)
    sy.draw_disc(f, (420.0, 200.0), 30.0, RED_175)
    f = sy.add_noise(f, 6.0, rng)
    (p,), (r,) = pink.detect(f), red.detect(f)
    assert math.hypot(p.u - 200, p.v - 150) < 3 and math.hypot(r.u - 420, r.v - 200) < 3


def test_blue_grey_floor_is_not_blue_but_blue_pad_on_it_is():
    rng = np.random.default_rng(8)
    blue = ColourDetector("home", "blue")
    flat = np.full((360, 640, 3), (150, 130, 120), np.uint8)
    for _ in range(20):
        assert blue.detect(sy.add_noise(flat, 6.0, rng)) == []
        assert blue.detect(sy.add_noise(sy.floor("bluegrey", rng), 6.0, rng)) == []
    f = _frame_with_disc(rng, "bluegrey", (333.3, 111.1), 28.0, BLUE, sigma=6.0)
    (d,) = blue.detect(f)
    assert math.hypot(d.u - 333.3, d.v - 111.1) <= 3.0


def test_no_detection_on_300_marker_free_frames():
    rng = np.random.default_rng(1234)
    dets = _all_detectors()
    for i in range(300):
        kind = sy.FLOOR_KINDS[i % len(sy.FLOOR_KINDS)]
        frame = sy.add_noise(sy.floor(kind, rng), 3.0, rng)
        hsv = to_hsv(frame)
        for name, det in dets.items():
            assert det.detect_hsv(hsv, all_blobs=True) == [], f"{name} false positive on {kind} frame {i}"


def test_min_area_respected():
    rng = np.random.default_rng(3)
    det = ColourDetector("m", {"h": [150, 169], "s": [70, 255], "v": [110, 255], "min_area": 400})
    small = _frame_with_disc(rng, "carpet", (300.0, 180.0), 10.0, PINK)  # ~314 px
    large = _frame_with_disc(rng, "carpet", (300.0, 180.0), 13.0, PINK)  # ~531 px
    assert det.detect(small) == []
    (d,) = det.detect(large)
    assert d.area >= 400
    # Default min area (150 px): r=6 (~113 px) is dropped, r=8 (~201 px) is kept.
    pink = ColourDetector("m", "pink")
    assert BUILTIN_COLOURS["pink"].min_area_px == 150
    assert pink.detect(_frame_with_disc(rng, "carpet", (100.0, 100.0), 6.0, PINK)) == []
    assert len(pink.detect(_frame_with_disc(rng, "carpet", (100.0, 100.0), 8.0, PINK))) == 1
    # Per blob, not per frame: a small blob next to a big one is still dropped.
    f = _frame_with_disc(rng, "carpet", (100.0, 100.0), 6.0, PINK)
    sy.draw_disc(f, (400.0, 200.0), 20.0, PINK)
    (big,) = pink.detect(f, all_blobs=True)
    assert math.hypot(big.u - 400.0, big.v - 200.0) < 1.0


def test_speckle_is_removed_by_opening():
    # Isolated single pixels of marker colour (dead pixels, glints) never make a blob.
    rng = np.random.default_rng(4)
    f = sy.floor("tile", rng)
    ys, xs = rng.integers(0, 360, 2000), rng.integers(0, 640, 2000)
    f[ys, xs] = PINK
    assert ColourDetector("m", {"h": [140, 169], "min_area": 1}).detect(f, all_blobs=True) == []


def test_largest_blob_by_default_all_blobs_sorted():
    rng = np.random.default_rng(9)
    f = sy.floor("wood", rng)
    for (u, v), r in (((100, 100), 15), ((300, 200), 35), ((520, 120), 25)):
        sy.draw_disc(f, (u, v), r, BLUE)
    det = ColourDetector("home", "blue")
    (best,) = det.detect(f)
    assert (round(best.u), round(best.v)) == (300, 200)
    every = det.detect(f, all_blobs=True)
    assert [(round(d.u), round(d.v)) for d in every] == [(300, 200), (520, 120), (100, 100)]
    assert [d.area for d in every] == sorted((d.area for d in every), reverse=True)


def test_roi_fast_path_matches_full_frame_mask():
    # detect_hsv cleans only a padded box around the raw pixels; it must equal labelling
    # the fully cleaned mask.
    rng = np.random.default_rng(10)
    det = ColourDetector("m", "pink")
    for _ in range(10):
        f = sy.floor("carpet", rng)
        for _ in range(int(rng.integers(1, 4))):
            sy.draw_disc(f, (rng.uniform(0, 640), rng.uniform(0, 360)), rng.uniform(4, 40), PINK)
        f = sy.add_noise(f, 6.0, rng)
        hsv = to_hsv(f)
        n, _, stats, cents = cv2.connectedComponentsWithStats(det.mask(hsv), connectivity=8)
        ref = sorted(
            ((float(cents[i, 0]), float(cents[i, 1]), int(stats[i, 4])) for i in range(1, n) if stats[i, 4] >= 150),
            key=lambda t: -t[2],
        )
        got = [(d.u, d.v, int(d.area)) for d in det.detect_hsv(hsv, all_blobs=True)]
        assert len(got) == len(ref)
        for g, r in zip(got, ref):
            assert g == pytest.approx(r, abs=1e-9)


def test_partial_blob_at_frame_edge():
    f = np.full((360, 640, 3), 120, np.uint8)
    sy.draw_disc(f, (5.0, 180.0), 30.0, PINK)  # mostly off-frame to the left
    (d,) = ColourDetector("m", "pink").detect(f)
    assert d.bbox[0] == 0 and 5.0 < d.u < 20.0  # centroid of the visible part
    assert d.v == pytest.approx(180.0, abs=0.1)


def test_confidence_low_for_streaks_and_specks():
    f = np.full((360, 640, 3), 120, np.uint8)
    cv2.line(f, (50, 50), (450, 300), PINK, 4)  # a strip of tape, not a marker
    sy.draw_disc(f, (550.0, 80.0), 7.5, PINK)  # ~177 px, just over the 150 px minimum
    sy.draw_disc(f, (550.0, 250.0), 30.0, PINK)  # a proper marker
    found = ColourDetector("m", "pink").detect(f, all_blobs=True)
    assert len(found) == 3
    nearest = lambda u, v: min(found, key=lambda d: math.hypot(d.u - u, d.v - v))
    disc, speck, streak = nearest(550, 250), nearest(550, 80), nearest(250, 175)
    assert len({id(disc), id(speck), id(streak)}) == 3
    assert disc.confidence > 0.95
    assert streak.confidence < 0.3
    assert speck.confidence < 0.4


def test_detect_and_detect_hsv_agree():
    rng = np.random.default_rng(12)
    f = _frame_with_disc(rng, "carpet", (100.5, 200.25), 20.0, RED_3, 4.0)
    det = ColourDetector("m", "red")
    assert det.detect(f) == det.detect_hsv(to_hsv(f))


def test_detection_to_dict_is_json_and_round_trips():
    rng = np.random.default_rng(13)
    (d,) = ColourDetector("target", "pink").detect(_frame_with_disc(rng, "carpet", (50.5, 60.5), 20.0, PINK))
    data = json.loads(json.dumps(d.to_dict()))
    assert data["marker"] == "target" and data["kind"] == "colour" and data["tag_id"] is None
    assert Detection.from_dict(data) == d
    tag = Detection("pad", 1.0, 2.0, 3.0, (0, 1, 2, 3), 1.0, "apriltag", 3, ((0, 0), (1, 0), (1, 1), (0, 1)), 0.5)
    assert Detection.from_dict(json.loads(json.dumps(tag.to_dict()))) == tag


def test_detection_validates_kind_and_confidence():
    with pytest.raises(ValueError, match="kind"):
        Detection("m", 0, 0, 0, (0, 0, 0, 0), 0.5, "sonar")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="confidence"):
        Detection("m", 0, 0, 0, (0, 0, 0, 0), 1.5, "colour")


def test_colour_spec_parses_names_and_dicts():
    assert colour_spec("pink") is BUILTIN_COLOURS["pink"]
    assert colour_spec(" Blue ") is BUILTIN_COLOURS["blue"]
    s = colour_spec({"h": [170, 10], "s": [100, 255], "v": [50, 250], "min_area": 200})
    assert s == ColourSpec(h_lo=170, h_hi=10, s_min=100, s_max=255, v_min=50, v_max=250, min_area_px=200.0)
    assert s.wraps
    # Defaults gate on saturation and value even when only hue is given.
    d = colour_spec({"h": [100, 120]})
    assert d.s_min > 0 and d.v_min > 0
    assert colour_spec(s) is s


@pytest.mark.parametrize(
    "spec, field",
    [
        ("magenta", "colour name"),
        (42, "colour name or a dict"),
        ({"s": [0, 255]}, "'h' is missing"),
        ({"h": [0, 200]}, "'h'"),
        ({"h": [10]}, "'h'"),
        ({"h": "red"}, "'h'"),
        ({"h": [1.5, 20]}, "'h'"),
        ({"h": [10, 20], "s": [200, 100]}, "'s'"),
        ({"h": [10, 20], "v": [0, 300]}, "'v'"),
        ({"h": [10, 20], "min_area": 0}, "'min_area'"),
        ({"h": [10, 20], "min_area": "big"}, "'min_area'"),
        ({"h": [10, 20], "hue": [1, 2]}, "unknown field 'hue'"),
        ({"h": [10, 20], "open": -1}, "'open'"),
    ],
)
def test_bad_colour_spec_raises_clear_value_error(spec, field):
    with pytest.raises(ValueError) as err:
        colour_spec(spec)
    msg = str(err.value)
    assert field in msg
    assert msg.count(". ") == 0 and msg.endswith("."), "one sentence"


def test_colour_spec_dataclass_validates():
    with pytest.raises(ValueError, match="h_lo"):
        ColourSpec(h_lo=180, h_hi=10)
    with pytest.raises(ValueError, match="s_min <= s_max"):
        ColourSpec(h_lo=0, h_hi=10, s_min=200, s_max=100)


def test_builtin_colours_are_read_only_and_disjoint():
    with pytest.raises(TypeError):
        BUILTIN_COLOURS["pink"] = BUILTIN_COLOURS["red"]  # type: ignore[index]
    # No HSV pixel belongs to two built-in colours.
    h, s, v = np.meshgrid(np.arange(180), np.arange(0, 256, 5), np.arange(0, 256, 5), indexing="ij")
    hsv = np.stack([h, s, v], axis=-1).reshape(-1, 1, 3).astype(np.uint8)
    total = sum((ColourDetector(n, n).raw_mask(hsv) > 0).astype(int) for n in BUILTIN_COLOURS)
    assert total.max() == 1


def test_rejects_non_bgr_frames():
    with pytest.raises(ValueError, match="BGR uint8"):
        ColourDetector("m", "pink").detect(np.zeros((360, 640), np.uint8))
    with pytest.raises(ValueError, match="BGR uint8"):
        ColourDetector("m", "pink").detect(np.zeros((360, 640, 3), np.float32))


@pytest.mark.parametrize("kind", sy.FLOOR_KINDS)
def test_reduced_search_measures_what_the_full_frame_does(kind):
    """Candidates are found at half resolution but measured at full resolution: every blob
    the full-frame detection reports (two markers and several distractor sizes, noisy
    floors) comes out with the same centre, area and box."""
    rng = np.random.default_rng(zlib.crc32(f"reduced-{kind}".encode()))
    for colour in ("pink", "blue", "red"):
        det = ColourDetector("m", colour)
        for _ in range(6):
            f = sy.floor(kind, rng)
            for _ in range(int(rng.integers(1, 4))):
                sy.draw_disc(f, (float(rng.uniform(20, 620)), float(rng.uniform(20, 340))),
                             float(rng.uniform(5, 45)), NOMINAL[colour])
            f = sy.add_noise(f, 4.0, rng)
            full = det.detect_hsv(to_hsv(f), all_blobs=True)
            reduced = det.detect(f, all_blobs=True)
            assert [(d.area, d.bbox, d.confidence) for d in reduced] == [(d.area, d.bbox, d.confidence) for d in full]
            # The centroid is summed in a smaller box, then offset: the same to rounding.
            assert [d.centre for d in reduced] == [pytest.approx(d.centre, abs=1e-9) for d in full]
