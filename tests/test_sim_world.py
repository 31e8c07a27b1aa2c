"""Determinism, noise levels, the CoBot and its map, riding along, and landing judgement."""

from __future__ import annotations

import dataclasses
import hashlib
import math

import cv2
import numpy as np
import pytest

from control.command import VelocityCommand
from robots.interfaces import CoBotState, FlightState
from robots.sim.cobot import SimCoBot, shortest_path
from robots.sim.noise import CameraNoise
from robots.video import bgr_to_i420
from robots.sim.simulator import Scene, Simulation
from tests.simworld import make_world


def frames_digest(sim: Simulation, ticks: int, command=VelocityCommand(vx=0.05)) -> str:
    digest = hashlib.sha256()
    sim.drone.takeoff()
    for _ in range(ticks):
        obs = sim.drone.read()
        digest.update(b"-" if obs.frame is None else obs.frame.tobytes())
        digest.update(repr(obs.navdata).encode())
        sim.drone.send(command)
        sim.step()
    return digest.hexdigest()


def test_same_seed_gives_identical_bytes(paper_scene, ardrone):
    a = frames_digest(Simulation(paper_scene, ardrone, seed=42, noise="nominal"), 90)
    b = frames_digest(Simulation(paper_scene, ardrone, seed=42, noise="nominal"), 90)
    c = frames_digest(Simulation(paper_scene, ardrone, seed=43, noise="nominal"), 90)
    assert a == b
    assert a != c


def test_world_texture_is_deterministic_per_floor_seed():
    w = make_world()
    assert np.array_equal(Scene.build(w).floor.image, Scene.build(w).floor.image)
    other = make_world(floor={"size": [8.0, 5.0], "texture": "carpet", "seed": 4})
    assert not np.array_equal(Scene.build(w).floor.image[:50, :50], Scene.build(other).floor.image[:50, :50])


def test_noise_none_frame_is_the_clean_render_through_the_codec(paper_scene, ardrone):
    sim = Simulation(paper_scene, ardrone, seed=1, noise="none")
    sim.drone.takeoff()
    for _ in range(90):
        sim.drone.send(VelocityCommand())
        sim.step()
    obs = sim.drone.read()
    # The renderer draws the sensor's image; the stream is it scaled by sensor_scale, and
    # the tree sees that through the H.264 codec: close to it, not equal to it.
    sensor = sim.renderer.render(sim.drone.camera_pose(), sim.cobot.pose)
    assert sensor.shape[:2] == (ardrone.camera.sensor.height, ardrone.camera.sensor.width)
    clean = cv2.resize(sensor, (ardrone.camera.width, ardrone.camera.height), interpolation=cv2.INTER_LINEAR)
    assert len(obs.video) == 1 and obs.video[0].data.startswith(b"\x00\x00\x00\x01")
    assert not np.array_equal(obs.frame, clean)
    assert cv2.PSNR(obs.frame, clean) > 30.0


def test_nominal_noise_is_sensor_noise_of_the_profile_level(paper_scene, ardrone):
    sim = Simulation(paper_scene, ardrone, seed=1, noise="nominal")
    sim.drone.takeoff()
    for _ in range(90):
        sim.drone.send(VelocityCommand())
        sim.step()
    frames = []
    while len(frames) < 3:
        obs = sim.drone.read()
        if obs.frame is not None:
            pose = sim.drone._sample_at(obs.stamp_ns).pose
            sensor = sim.renderer.render(pose, sim.cobot.pose)
            clean = cv2.resize(sensor, (ardrone.camera.width, ardrone.camera.height),
                               interpolation=cv2.INTER_LINEAR).astype(float)
            diff = obs.frame.astype(float) - clean * (obs.frame.astype(float).mean() / clean.mean())
            frames.append(diff.std())
        sim.drone.send(VelocityCommand())
        sim.step()
    assert np.median(frames) == pytest.approx(ardrone.noise["nominal"].sensor_sigma, rel=0.35)


def test_dropped_and_frozen_frames_happen_at_their_rates(ardrone):
    level = dataclasses.replace(ardrone.noise["harsh"], drop_rate=0.08, freeze_rate=0.05, jpeg_quality=0)
    noise = CameraNoise(level, np.random.default_rng(7), 36, 64)
    rng = np.random.default_rng(0)
    dropped = frozen = 0
    previous = None
    n = 4000
    for _ in range(n):
        frame, fate = noise.apply(rng.integers(0, 255, (36, 64, 3), dtype=np.uint8))
        if fate.dropped:
            assert frame is None
            dropped += 1
        elif fate.frozen:
            assert np.array_equal(frame, previous)   # the same bytes as the last delivered frame
            frozen += 1
        previous = frame if frame is not None else previous
    assert dropped / n == pytest.approx(0.08, abs=0.015)
    assert frozen / n == pytest.approx(0.05 * 0.92, abs=0.015)


def test_jpeg_artefacts_when_the_level_asks(ardrone):
    level = dataclasses.replace(ardrone.noise["none"], jpeg_quality=30)
    frame = np.random.default_rng(0).integers(0, 255, (72, 128, 3), dtype=np.uint8)
    out, _ = CameraNoise(level, np.random.default_rng(1), 72, 128).apply(frame.copy())
    assert out.shape == frame.shape and not np.array_equal(out, frame)
    # The encoder's I420 comes after the JPEG artefacts, from the same frame.
    planes, _ = CameraNoise(level, np.random.default_rng(1), 72, 128).apply(frame.copy(), i420=True)
    assert np.array_equal(planes, bgr_to_i420(out))


def test_frames_are_read_only_and_one_per_tick(paper_scene, ardrone):
    sim = Simulation(paper_scene, ardrone, seed=0, noise="nominal")
    a = sim.drone.read()
    assert sim.drone.read() is a
    assert not a.frame.flags.writeable
    sim.step()
    assert sim.drone.read() is not a


def test_video_is_delayed(paper_scene, ardrone):
    sim = Simulation(paper_scene, ardrone, seed=0, noise="nominal")
    lo, hi = ardrone.latency.video_delay_s
    assert lo * 1e9 <= sim.drone.video_delay_ns <= hi * 1e9
    for _ in range(30):
        sim.step()
    obs = sim.drone.read()
    assert obs.frame is None or sim.now_ns - obs.stamp_ns >= lo * 1e9 - 1e7


# The CoBot ---------------------------------------------------------------------------

def test_shortest_path_follows_corridors():
    w = make_world()
    assert shortest_path(w, "a", "c") == ["a", "b", "c"]
    assert shortest_path(w, "a", "island") is None


def test_cobot_drives_the_path_at_its_speed_and_faces_the_heading():
    w = make_world()
    cobot = SimCoBot(w)
    assert cobot.read().state == CoBotState.IDLE
    cobot.navigate_to("c")
    t = 0.0
    while cobot.read().state == CoBotState.MOVING and t < 60:
        cobot.step(1 / 120)
        t += 1 / 120
    status = cobot.read()
    assert status.state == CoBotState.ARRIVED and status.place == "c"
    assert (status.pose.x, status.pose.y) == pytest.approx((4.0, 4.0), abs=1e-6)
    assert status.pose.theta == pytest.approx(math.pi / 2, abs=1e-6)
    # 3.0 m + 1.5 m at 0.75 m/s, plus a 90 deg turn at 1 rad/s
    assert t == pytest.approx(4.5 / 0.75 + math.pi / 2, abs=0.05)


def test_cobot_failures_and_cancel():
    w = make_world()
    cobot = SimCoBot(w)
    cobot.navigate_to("nowhere")
    assert cobot.read().state == CoBotState.FAILED
    cobot.navigate_to("island")
    assert cobot.read().state == CoBotState.FAILED and "no corridor path" in cobot.failure
    cobot.navigate_to("b")
    for _ in range(120):
        cobot.step(1 / 120)
    cobot.cancel()
    x = cobot.read().pose.x
    cobot.step(1.0)
    assert cobot.read().state == CoBotState.IDLE and cobot.read().pose.x == x
    cobot.navigate_to("c")     # from between places: goes on via the nearest place
    for _ in range(120 * 20):
        cobot.step(1 / 120)
    assert cobot.read().state == CoBotState.ARRIVED


def test_drone_rides_on_the_cobot_and_pad_moves_with_it(ardrone):
    w = make_world()
    sim = Simulation(w, ardrone, seed=0, noise="none")
    sim.cobot.navigate_to("c")
    while sim.cobot.read().state == CoBotState.MOVING:
        sim.step()
    assert (sim.drone.s.x, sim.drone.s.y) == pytest.approx((4.0, 4.0), abs=1e-6)
    assert sim.drone.s.yaw == pytest.approx(math.pi / 2, abs=1e-6)
    assert sim.drone.read().navdata.state == FlightState.LANDED
    # After take-off the pad is below: the blue pad fills the middle of the frame.
    sim.drone.takeoff()
    for _ in range(75):
        sim.step()
    frame = sim.drone.read().frame
    b, g, r = frame[180, 320]
    assert b > 150 and r < 80


# Landing -----------------------------------------------------------------------------

def hover_then_land(sim: Simulation, command: VelocityCommand, seconds: float):
    sim.drone.takeoff()
    for _ in range(75):
        sim.step()
    for _ in range(int(seconds * 30)):
        sim.drone.send(command)
        sim.step()
    for _ in range(60):
        sim.drone.send(VelocityCommand())
        sim.step()
    sim.drone.land()
    for _ in range(150):
        sim.step()
    return sim.landing


def test_landing_on_the_pad_is_judged(paper_scene, ardrone):
    sim = Simulation(paper_scene, ardrone, seed=0, noise="none")
    landing = hover_then_land(sim, VelocityCommand(), 0.0)
    assert landing.surface == "cobot" and landing.on_pad
    assert landing.pad_error_m == pytest.approx(0.0, abs=1e-6)
    assert sim.drone.read().navdata.state == FlightState.LANDED
    # It now rides along again.
    sim.cobot.navigate_to("start")
    assert sim.drone.s.z == pytest.approx(paper_scene.world.cobot.deck_height_m + 0.06)


def test_landing_off_the_cobot_is_on_the_floor(paper_scene, ardrone):
    sim = Simulation(paper_scene, ardrone, seed=0, noise="none")
    landing = hover_then_land(sim, VelocityCommand(vx=0.1), 4.0)
    assert landing.surface == "floor" and not landing.on_pad
    assert landing.pad_error_m > 0.5
    assert sim.drone.s.z == pytest.approx(0.06)


def test_landing_on_the_deck_beside_the_pad(paper_scene, ardrone):
    sim = Simulation(paper_scene, ardrone, seed=0, noise="none")
    landing = hover_then_land(sim, VelocityCommand(vy=0.1), 1.1)
    assert landing.surface == "cobot"
    assert 0.15 < landing.pad_error_m < 0.275 and not landing.on_pad
