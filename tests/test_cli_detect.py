"""`cosearch detect`: thresholds tuning on a real image file."""

from __future__ import annotations

import json

import cv2
import pytest

from mission.cli import main
from robots.profiles import load_profile


@pytest.fixture()
def frame_png(tmp_path):
    path = tmp_path / "frame.png"
    assert main(["world", "camera", "office", "--pose", "9.0,5.2,1.2,90", "--noise", "none",
                 "--out", str(path)]) == 0
    return path


def test_detect_prints_json_and_draws(frame_png, tmp_path, capsys):
    capsys.readouterr()
    out = tmp_path / "annotated.png"
    assert main(["detect", str(frame_png), "--marker", "target=pink", "--marker", "home=blue",
                 "--json", "--out", str(out)]) == 0
    result = json.loads(capsys.readouterr().out)
    target = result["detections"]["target"][0]
    # The target is 0.2 m ahead of a drone at 1.2 m facing north: 0.2 fy / 1.2 px above the
    # principal point of the AR.Drone profile (ardrone_autonomy's calibration).
    cam = load_profile("ardrone2").camera
    assert target["u"] == pytest.approx(cam.cx, abs=1.0)
    assert target["v"] == pytest.approx(cam.cy - 0.2 * cam.fy / 1.2, abs=1.0)
    assert result["detections"]["home"] == []
    drawn = cv2.imread(str(out))
    assert drawn.shape == (360, 640, 3)
    assert (drawn != cv2.imread(str(frame_png))).any()


def test_detect_text_output(frame_png, capsys):
    capsys.readouterr()
    assert main(["detect", str(frame_png), "--marker", "target=pink", "--marker", "tag=apriltag:3"]) == 0
    text = capsys.readouterr().out
    assert "target" in text and "(" in text and "tag        not found" in text


@pytest.mark.parametrize("argv,expected", [
    (["detect", "missing.png", "--marker", "t=pink"], "no such image file"),
    (["detect", "{img}", "--marker", "t"], "expected NAME=SPEC"),
    (["detect", "{img}", "--marker", "t=mauve"], "Unknown colour name 'mauve'"),
    (["detect", "{img}", "--marker", "t=apriltag:x"], "expected apriltag:ID"),
    (["detect", "{txt}", "--marker", "t=pink"], "not an image OpenCV can read"),
])
def test_detect_bad_input(frame_png, tmp_path, capsys, argv, expected):
    txt = tmp_path / "notes.png"
    txt.write_text("hello")
    argv = [a.format(img=frame_png, txt=txt) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert expected in err and err.strip().count("\n") == 0
