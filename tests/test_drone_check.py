"""`cosearch drone check` against both loopback emulators, set to the profile's conventions
(all is well, exit 0) and to wrong ones (the check names the profile setting to flip)."""

from __future__ import annotations

import dataclasses
import importlib.util
import re

import cv2
import pytest

from mission.cli import main
from mission.drone_check import Leg, judge, rotation_fix
from robots.profiles import load_profile
from tests.emulators import free_udp_port

requires_av = pytest.mark.skipif(importlib.util.find_spec("av") is None,
                                 reason="PyAV is not installed: pip install 'cosearch[tello]'")


@pytest.fixture
def tello_factory(paper_scene):
    from tests.emulators.tello import TelloEmulator
    started = []

    def make(**conventions):
        base = load_profile("tello").conventions
        emu = TelloEmulator.for_world(paper_scene, seed=1, noise="none", state_port=free_udp_port(),
                                      video_port=free_udp_port(),
                                      conventions=dataclasses.replace(base, **conventions))
        started.append(emu.start())
        url = (f"tello://127.0.0.1?command_port={emu.command_port}&state_port={emu.state_port}"
               f"&video_port={emu.video_port}&local_command_port=0")
        return emu, url
    yield make
    for emu in started:
        emu.stop()


@pytest.fixture
def ardrone_factory(paper_scene):
    from robots.sim.simulator import Simulation
    from tests.emulators.ardrone import ARDroneEmulator
    started = []

    def make(**conventions):
        profile = load_profile("ardrone2")
        sim = Simulation(paper_scene, profile, seed=3, noise="none")
        emu = ARDroneEmulator(sim, conventions=dataclasses.replace(profile.conventions, **conventions))
        started.append(emu.start())
        return emu, emu.url
    yield make
    for emu in started:
        emu.stop()


def run_check(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(["drone", "check", *argv])
    out, err = capsys.readouterr()
    return code, out, err


@requires_av
def test_link_check_reports_versions_rates_and_saves_a_frame(tello_factory, capsys, tmp_path):
    _, url = tello_factory()
    png = tmp_path / "bottom.png"
    code, out, err = run_check(capsys, url, "--seconds", "1.5", "--out", str(png))
    assert code == 0, err
    assert "firmware: SDK 30" in out and "link: Wi-Fi SNR 90" in out and re.search(r"battery: \d+ %", out)
    assert "0 malformed" in out and "all is well" in out and err == ""
    frame = cv2.imread(str(png))
    assert frame.shape == (360, 640, 3) and frame.std() > 5


@requires_av
def test_ardrone_link_check_reads_the_firmware_from_the_config(ardrone_factory, capsys, tmp_path):
    _, url = ardrone_factory()
    code, out, err = run_check(capsys, url, "--seconds", "1.5", "--out", str(tmp_path / "b.png"))
    assert code == 0, err
    assert "firmware: 2.4.8" in out and "% of navdata packets arrived" in out


def test_nothing_answering_is_one_problem_sentence_and_exit_1(capsys, tmp_path):
    url = (f"tello://127.0.0.1?command_port={free_udp_port()}&state_port={free_udp_port()}"
           f"&video_port={free_udp_port()}&local_command_port=0")
    code, out, err = run_check(capsys, url, "--timeout", "1", "--out", str(tmp_path / "b.png"))
    assert code == 1
    assert err.count("problem:") == 1 and "did not enter SDK mode" in err and "Traceback" not in err


@pytest.mark.parametrize("argv, words", [
    (["udp://10.0.0.1"], "URL udp://10.0.0.1: expected tello://HOST or ardrone2://HOST"),
    (["tello://10.0.0.1", "--seconds", "nan"], "--seconds must be from"),
    (["tello://10.0.0.1", "--out", "x.jpg"], "expected a .png file name"),
    (["tello://10.0.0.1", "--profile", "nosuch"], "unknown profile 'nosuch'"),
    (["tello://10.0.0.1", "--out", "/proc/nope/b.png"], "cannot create its folder"),
])
def test_bad_arguments_exit_2_in_one_sentence(capsys, argv, words):
    code, _, err = run_check(capsys, *argv)
    assert code == 2 and words in err and len(err.strip().splitlines()) == 1


# The judgement, on measured legs -------------------------------------------------------------
@pytest.mark.parametrize("flow, rotation, fixed", [
    ((0, 40), 90, None),          # floor moves down the picture: right
    ((0, -40), 90, 270),          # upside down
    ((-40, 0), 90, 0),            # turned 90 deg clockwise too far
    ((40, 0), 180, 270),
])
def test_rotation_fix(flow, rotation, fixed):
    assert rotation_fix(*flow, rotation) == fixed


def test_judge_names_each_setting():
    profile = load_profile("tello")
    good = judge(Leg(0.3, 0.0, 0.03, (0, 60)), Leg(-0.3, 0.0, -0.03, (0, -60)), profile, "p.yaml", 0.3)
    assert good == []
    bad = judge(Leg(-0.3, 0.0, -0.03, (0, -60)), Leg(0.3, 0.0, 0.03, (0, 60)), profile, "p.yaml", 0.3)
    assert [p.split(":")[0] for p in bad] == [
        "navdata velocity said backwards while the drone flew forward",
        "navdata pitch said nose-up while the drone accelerated forward",
        "the floor moved toward the picture's top while the drone flew forward (it should move toward "
        "the bottom)"]
    assert "velocity_sign to [1, 1] in p.yaml" in bad[0] and "camera_rotation_deg to 270" in bad[2]
    unit = judge(Leg(3.0, 0.0, 0.03, (0, 60)), Leg(-3.0, 0.0, -0.03, (0, -60)), profile, "p.yaml", 0.3)
    assert len(unit) == 1 and "velocity_unit_mps (0.1)" in unit[0]


# --fly on the emulators --------------------------------------------------------------------------
@requires_av
def test_fly_on_a_tello_that_matches_the_profile_is_all_well(tello_factory, capsys, tmp_path):
    emu, url = tello_factory()
    code, out, err = run_check(capsys, url, "--fly", "--seconds", "1", "--out", str(tmp_path / "b.png"))
    assert code == 0, err
    assert "flight: 0.3 m forward and back" in out and "all is well" in out
    assert emu.physics.latest().state.value == "landed"


@requires_av
def test_fly_catches_a_tello_with_the_other_velocity_sign_and_camera_turn(tello_factory, capsys, tmp_path):
    """The emulated Tello reads +vgx as forward and its picture needs 270 deg, not the
    profile's 90: the check says which two settings to flip."""
    _, url = tello_factory(velocity_sign=(1, 1), camera_rotation_deg=270)
    code, out, err = run_check(capsys, url, "--fly", "--seconds", "1", "--out", str(tmp_path / "b.png"))
    assert code == 1
    assert "set conventions.velocity_sign to [1, 1] in your copy of robots/platforms/tello.yaml" in err
    assert "set conventions.camera_rotation_deg to 270 in your copy of robots/platforms/tello.yaml" in err
    assert err.count("problem:") == 2


@requires_av
def test_fly_on_an_ardrone_that_matches_the_profile_is_all_well(ardrone_factory, capsys, tmp_path):
    _, url = ardrone_factory()
    code, out, err = run_check(capsys, url, "--fly", "--seconds", "1", "--out", str(tmp_path / "b.png"))
    assert code == 0, err
    assert "all is well" in out


@requires_av
def test_fly_catches_an_ardrone_whose_camera_is_not_turned_and_pitch_reversed(ardrone_factory, capsys,
                                                                                tmp_path):
    _, url = ardrone_factory(camera_rotation_deg=0, attitude_sign=(1, -1, 1))
    code, out, err = run_check(capsys, url, "--fly", "--seconds", "1", "--out", str(tmp_path / "b.png"))
    assert code == 1
    assert "set conventions.camera_rotation_deg to 0 in your copy of robots/platforms/ardrone2.yaml" in err
    assert "set conventions.attitude_sign to [1, -1, 1] in your copy of robots/platforms/ardrone2.yaml" in err
    assert err.count("problem:") == 2


@requires_av
def test_following_the_advice_in_a_profile_copy_makes_the_check_pass(tello_factory, capsys, tmp_path):
    """The same wrong-for-the-default Tello, checked with a profile copy that says what the
    check advised: all is well, so the conventions really come from the profile."""
    from importlib import resources
    _, url = tello_factory(velocity_sign=(1, 1), camera_rotation_deg=270)
    text = (resources.files("robots") / "platforms" / "tello.yaml").read_text()
    text = text.replace("velocity_sign: [-1, 1]", "velocity_sign: [1, 1]")
    text = text.replace("camera_rotation_deg: 90", "camera_rotation_deg: 270")
    profile = tmp_path / "my-tello.yaml"
    profile.write_text(text)
    code, out, err = run_check(capsys, url, "--fly", "--profile", str(profile), "--seconds", "1",
                               "--out", str(tmp_path / "b.png"))
    assert code == 0, err
    assert "all is well" in out


# --- the messages of a drone that is not there (issue 30, point 7) --------------------------

def _nobody_ardrone() -> str:
    ports = {name: free_udp_port() for name in ("at_port", "navdata_port", "video_port", "control_port")}
    return "ardrone2://127.0.0.1?" + "&".join(f"{k}={v}" for k, v in ports.items())


def test_no_ardrone_there_is_one_problem_line_and_no_folder_left(capsys, tmp_path):
    url = _nobody_ardrone()
    png = tmp_path / "runs" / "drone-check" / "bottom.png"
    code, out, err = run_check(capsys, url, "--timeout", "1", "--out", str(png))
    assert code == 1
    navdata_port = url.split("navdata_port=")[1].split("&")[0]
    lines = err.strip().splitlines()
    assert len(lines) == 1, err           # not the socket's own "AT command datagram not sent" lines
    assert re.fullmatch(rf"problem: could not connect: no navdata from 127\.0\.0\.1:{navdata_port} in 1\.\d s: "
                        r"127\.0\.0\.1 refused the datagrams \(nothing listens on the AR\.Drone's ports there; is it "
                        r"the drone's address and is this machine on its Wi-Fi\?\)\.", lines[0]), lines[0]
    assert "1 problem(s) (--verbose shows the link's" in out
    assert not (tmp_path / "runs").exists()          # nothing was written, so no empty runs/drone-check/


def test_verbose_shows_the_link_messages(capsys, tmp_path):
    code, _, err = run_check(capsys, _nobody_ardrone(), "--timeout", "1", "--verbose",
                             "--out", str(tmp_path / "b.png"))
    assert code == 1
    assert "  link: AT command datagram not sent: [Errno 111] Connection refused" in err
    assert err.count("problem:") == 1


def test_a_tello_url_naming_our_own_command_port_says_so_at_once(capsys, tmp_path):
    port = free_udp_port()       # as tello://127.0.0.1 is: our end of the link is bound to the drone's 8889
    url = f"tello://127.0.0.1?command_port={port}&local_command_port={port}&state_port={free_udp_port()}" \
          f"&video_port={free_udp_port()}"
    code, _, err = run_check(capsys, url, "--timeout", "5", "--out", str(tmp_path / "b.png"))
    assert code == 1
    assert err.strip() == (f"problem: could not connect: Tello at 127.0.0.1:{port} is this program's own command "
                           f"socket (local UDP port {port}): `command` came back to it unanswered, so no Tello is "
                           "there; give the drone's address (192.168.10.1 on its own Wi-Fi).")
    assert "within 5 s" not in err


def test_a_tello_that_does_not_answer_says_how_long_it_waited(capsys, tmp_path):
    url = (f"tello://127.0.0.1?command_port={free_udp_port()}&state_port={free_udp_port()}"
           f"&video_port={free_udp_port()}&local_command_port=0")
    code, _, err = run_check(capsys, url, "--timeout", "1", "--out", str(tmp_path / "b.png"))
    assert code == 1
    assert re.search(r"did not enter SDK mode: `command` got no answer in 1\.\d s; is the drone on", err), err


def test_run_on_a_drone_that_is_not_there_leaves_no_run_folder(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    port = free_udp_port()
    url = f"tello://127.0.0.1?command_port={port}&local_command_port={port}&state_port={free_udp_port()}" \
          f"&video_port={free_udp_port()}"
    assert main(["run", "forward_search", "--drone", url]) == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    assert err.startswith(f"cosearch run: --drone {url}: Tello at 127.0.0.1:{port} is this program's own command "
                          "socket") and err.endswith("; nothing was flown or written")
    assert not (tmp_path / "runs").exists()
