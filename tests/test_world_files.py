"""Bad world files get one clear error naming the file, the field and what was expected."""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

from mission.cli import main
from mission.worlds import resolve_world, world_names
from robots.profiles import load_profile
from robots.schema import ConfigError
from robots.sim.world import MARKER_PAINT, OBJECT_PAINT
from robots.sim.world_file import load_world
from tests.simworld import world_dict


def write(tmp_path, data, name="bad.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return path


def error_of(tmp_path, data) -> str:
    path = write(tmp_path, data)
    with pytest.raises(ConfigError) as info:
        load_world(path)
    message = str(info.value)
    assert message.startswith(str(path)), message
    assert "\n" not in message
    return message


def test_bundled_worlds_load():
    assert set(world_names()) >= {"office", "paper"}
    office = resolve_world("office")
    paper = resolve_world("paper")
    # The paper's set-up: pink target 2.0 m straight ahead of the take-off point.
    start = paper.places[paper.cobot.start]
    target = paper.marker("target")
    assert (target.x - start.x, target.y - start.y) == pytest.approx((2.0, 0.0))
    assert target.colour == "pink" and paper.cobot.pad.colour == "blue"
    # The office: target 2.0 m from where the CoBot stops, facing it.
    stop = office.places["office"]
    target = office.marker("target")
    assert (target.x - stop.x, target.y - stop.y) == pytest.approx((0.0, 2.0))
    assert stop.heading == pytest.approx(1.5707963, abs=1e-6)


@pytest.mark.parametrize("change,expected", [
    (dict(markers=[{"name": "t", "kind": "colour", "colour": "pink", "size": 0.2, "position": [9.5, 1.0]}]),
     "markers[0].position: marker 't' at (9.5, 1) with size 0.2 m is off the floor"),
    (dict(markers=[{"name": "t", "kind": "colour", "colour": "mauve", "size": 0.2, "position": [2, 1]}]),
     "markers[0].colour: unknown colour 'mauve' (expected one of pink"),
    (dict(corridors=[["a", "kitchen"]]), "corridors[0]: unknown place 'kitchen'"),
    (dict(corridors=[["a"]]), "corridors[0]: expected a pair of place names"),
    (dict(cobot={"start": "lobby", "pad": {"colour": "blue"}}), "cobot.start: unknown place 'lobby'"),
    (dict(floor={"size": [8, 5], "texture": "marble"}), "floor.texture: expected one of carpet, tiles, wood, got 'marble'"),
    (dict(floor={"size": [8, "five"], "texture": "carpet"}), "floor.size[1]: expected a number, got the string 'five'"),
    (dict(floor={"size": [8, 5], "texture": "carpet", "colour": "red"}), "floor: unknown field 'colour'"),
    (dict(floor={"size": [8, 5], "texture": "carpet", "resolution": 0.0001}), "floor.resolution: expected a number in"),
    (dict(floor={"size": [200, 200], "texture": "carpet", "resolution": 0.003}), "floor.resolution: floor of 200 x 200 m"),
    (dict(places={"a": {"position": [50, 1]}}), "places.a.position: position (50, 1) is off the floor"),
    (dict(places={}), "places: expected at least one place"),
    (dict(markers=[{"name": "t", "kind": "qr", "size": 0.2, "position": [2, 1]}]), "markers[0].kind: expected one of colour, aruco, apriltag"),
    (dict(markers=[{"name": "t", "kind": "apriltag", "size": 0.2, "position": [2, 1]}]), "markers[0].id: is required but missing"),
    (dict(markers=[{"name": "t", "kind": "colour", "colour": "pink", "size": float("nan"), "position": [2, 1]}]), "markers[0].size: expected a finite number, got nan"),
    (dict(markers=[{"name": "t", "kind": "colour", "colour": "pink", "size": 0.2, "position": [2, 1]},
                   {"name": "t", "kind": "colour", "colour": "blue", "size": 0.2, "position": [3, 1]}]), "markers[1].name: marker 't' is defined twice"),
    (dict(cobot={"start": "a", "deck_diameter": 0.3, "pad": {"colour": "blue", "size": 0.3}}), "cobot.pad.size: a pad of 0.3 m does not fit"),
    (dict(cobot={"start": "a", "pad": {"colour": "teal"}}), "cobot.pad.colour: expected one of pink"),
    (dict(distractors=[{"shape": "rect", "colour": "chartreuse", "size": [1, 1], "position": [2, 2]}]), "distractors[0].colour: expected one of white"),
    (dict(name=7), "name: expected a string, got the number 7"),
])
def test_world_errors_name_the_field(tmp_path, change, expected):
    assert expected in error_of(tmp_path, world_dict(**change))


def test_missing_section_and_not_a_mapping(tmp_path):
    data = world_dict()
    del data["cobot"]
    assert "cobot: is required but missing" in error_of(tmp_path, data)
    assert "<top level>: expected a mapping, got a list of 2" in error_of(tmp_path, "[1, 2]\n")


def test_unreadable_files(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        load_world(tmp_path / "missing.yaml")
    bad = tmp_path / "syntax.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(ConfigError, match=r"is not valid YAML at line \d+"):
        load_world(bad)
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ConfigError, match="is not UTF-8 text"):
        load_world(binary)
    code = tmp_path / "code.yaml"
    code.write_text("!!python/object/apply:os.system ['echo hacked']\n")
    with pytest.raises(ConfigError, match="is not valid YAML"):   # safe loading only
        load_world(code)


def test_bad_profile_names_field(tmp_path):
    with pytest.raises(ConfigError, match="unknown profile 'mavic'"):
        load_profile("mavic")
    path = tmp_path / "p.yaml"
    data = yaml.safe_load(open(load_profile.__globals__["resources"].files("robots") / "platforms" / "ardrone2.yaml"))
    data["dynamics"]["max_tilt_rad"] = -1
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=r"dynamics.max_tilt_rad: expected a positive number of at most 1.5, got -1"):
        load_profile(path)


def test_cli_bad_world_is_one_line_exit_2(tmp_path):
    path = write(tmp_path, world_dict(corridors=[["a", "kitchen"]]))
    result = subprocess.run([sys.executable, "-m", "mission.cli", "world", "show", str(path),
                             "--out", str(tmp_path / "p.png")], capture_output=True, text=True)
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0
    assert "unknown place 'kitchen'" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "p.png").exists()


@pytest.mark.parametrize("argv,expected", [
    (["world", "camera", "paper", "--pose", "1,2", "--out", "x.png"], "expected X,Y,ALT[,YAW_DEG]"),
    (["world", "camera", "paper", "--pose", "1,2,-1", "--out", "x.png"], "altitude must be positive"),
    (["world", "camera", "paper", "--pose", "100,2,1", "--out", "x.png"], "is off the floor of 'paper'"),
    (["world", "camera", "paper", "--pose", "1,2,1", "--noise", "loud", "--out", "x.png"], "invalid choice: 'loud'"),
    (["world", "camera", "paper", "--pose", "1,2,1", "--out", "x.jpg"], "expected a .png file name"),
    (["world", "show", "atlantis", "--out", "x.png"], "unknown world 'atlantis'"),
    (["world", "show", "paper"], "the following arguments are required: --out"),
    (["demo", "--seed", "-3"], "expected a non-negative integer"),
    (["demo", "--profile", "mavic"], "unknown profile 'mavic'"),
    (["fly"], "invalid choice: 'fly'"),
])
def test_cli_bad_arguments(capsys, argv, expected):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert expected in err and err.strip().count("\n") == 0


@pytest.mark.parametrize("paint", sorted(set(OBJECT_PAINT) - set(MARKER_PAINT)))
def test_no_distractor_paint_passes_for_a_marker_through_the_camera(paint):
    """A floor object filling the frame, seen as the ardrone2 camera sends it at nominal noise
    (sensor noise, exposure drift, H.264), is never taken for a marker of the default config:
    the office's navy chair mat passed for the blue pad in 42 of 60 frames before it was
    dulled."""
    import numpy as np

    from mission.config import load_config
    from perception.colour import ColourDetector
    from robots.sim.noise import CameraNoise
    from robots.video import H264Decoder, H264Encoder

    profile = load_profile("ardrone2")
    cam = profile.camera
    noise = CameraNoise(profile.noise_level("nominal"), np.random.default_rng(3), cam.height, cam.width,
                        cam.sensor_scale)
    encoder, decoder = H264Encoder.for_camera(cam.width, cam.height, cam.frame_rate, profile.codec), H264Decoder()
    colours = {spec["colour"] for spec in load_config().markers.values() if "colour" in spec}
    detectors = [ColourDetector(colour, colour) for colour in sorted(colours)]
    sensor = (cam.height // cam.sensor_scale, cam.width // cam.sensor_scale, 3)
    seen = []
    for _ in range(40):
        frame = np.empty(sensor, np.uint8)
        frame[...] = OBJECT_PAINT[paint]
        frame[:, : sensor[1] // 5] = (128, 116, 104)            # a strip of carpet beside it
        stream, _ = noise.apply(frame, i420=True)
        if stream is None:
            continue
        for picture in decoder.decode_access_unit(encoder.encode_access_unit(stream).data):
            seen += [d.name for d in detectors if d.detect(picture)]
    assert seen == []
