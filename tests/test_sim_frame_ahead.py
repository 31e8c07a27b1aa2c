"""The simulated camera one frame ahead on its own thread (robots.sim.frame_ahead): the same
frames, navdata and flight as made in step, the thread really used, a skipped read refused,
and the baseline-kernel switch holding on every thread (IPP's switch is per thread)."""

from __future__ import annotations

import hashlib
import threading

import cv2
import pytest

from control.command import VelocityCommand
from mission.missions import sim_mission
from perception.portable import baseline_kernels
from robots.sim.camera_stream import CameraStream
from robots.sim.simulator import Simulation


def _flight_digest(mission):
    """(sha256 of every tick's frame, access units, navdata, command and truth; the result)."""
    digest = hashlib.sha256()

    def watch(tick) -> None:
        obs = tick.observation
        digest.update(b"-" if obs.frame is None else obs.frame.tobytes())
        digest.update(b"".join(unit.data for unit in obs.video))
        digest.update(repr((obs.navdata, tick.command, tick.truth)).encode())

    mission.runner.observers.append(watch)
    result = mission.run()
    return digest, result


def test_frames_made_ahead_are_the_frames_made_in_step(office_scene, monkeypatch):
    """cobot_search's take-off from the moving CoBot's deck and its first leg: every frame,
    access unit, navdata, command and true pose equal, tick for tick; and the frames were
    made on the camera thread."""
    makers: set[str] = set()
    encoded = CameraStream.encoded

    def spy(self, sample):
        makers.add(threading.current_thread().name.split("_")[0])
        return encoded(self, sample)

    monkeypatch.setattr(CameraStream, "encoded", spy)
    flights = {}
    for ahead in (False, True):
        mission = sim_mission("cobot_search", office_scene, seed=1, noise="nominal", time_limit_s=12.0,
                              frames_ahead=ahead)
        digest, result = _flight_digest(mission)
        flights[ahead] = (digest.hexdigest(), result.ticks, result.status)
    assert flights[True] == flights[False]
    assert flights[True][1] > 300
    assert "sim-camera" in makers and "MainThread" in makers


def test_a_read_that_skips_the_announced_frame_is_refused(paper_scene, ardrone):
    """With frames made ahead, the encoder holds the next frame already: a step without a read
    would leave a hole in the stream, so the next read says so rather than fly on."""
    sim = Simulation(paper_scene, ardrone, seed=2, noise="nominal", frames_ahead=True)
    try:
        sim.drone.takeoff()
        for _ in range(5):
            sim.drone.read()
            sim.drone.send(VelocityCommand(vx=0.1))
            sim.step()
        sim.step()
        with pytest.raises(RuntimeError, match="every tick must read the drone once"):
            sim.drone.read()
    finally:
        sim.close()


def test_baseline_kernels_switch_ipp_off_on_a_thread_of_its_own():
    """OpenCV keeps IPP's switch per thread: a thread started while another has the
    optimisations off still runs IPP unless its own section switches it off."""
    seen = {}
    inside, leave = threading.Event(), threading.Event()

    def camera_thread() -> None:
        with baseline_kernels():
            seen["inside"] = (cv2.useOptimized(), cv2.ipp.useIPP())
            inside.set()
            leave.wait(10)
        seen["after"] = cv2.ipp.useIPP()

    with baseline_kernels():
        thread = threading.Thread(target=camera_thread)
        thread.start()
        assert inside.wait(10)
    # The main thread has left; the camera thread is still inside: still off for it.
    assert not cv2.useOptimized()
    leave.set()
    thread.join(10)
    assert seen["inside"] == (False, False)
    assert seen["after"] is True
    assert cv2.useOptimized() and cv2.ipp.useIPP()
