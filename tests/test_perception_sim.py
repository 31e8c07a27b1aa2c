"""Perception on simulator frames with known ground truth (issue 3): colour centres,
false positives on every bundled floor texture, and visual odometry over a 2 m flight."""

from __future__ import annotations

import math

import numpy as np
import pytest

from control.command import VelocityCommand
from perception import ColourDetector, VisualOdometry, Vision, colour_spec
from perception.odometry import integrate_steps
from robots.sim.camera import CameraPose, project
from robots.sim.floorplan import build_floor
from robots.sim.noise import CameraNoise
from robots.sim.simulator import Scene, Simulation
from robots.sim.camera import BottomCameraRenderer
from tests.simworld import make_world

TEXTURES = ("carpet", "tiles", "wood")


def still_noise(ardrone, level: str, seed: int) -> CameraNoise:
    """The level's sensor noise, blur and exposure, never a dropped or frozen frame."""
    import dataclasses
    lvl = dataclasses.replace(ardrone.noise[level], drop_rate=0.0, freeze_rate=0.0)
    return CameraNoise(lvl, np.random.default_rng(seed), 360, 640)


@pytest.fixture(scope="module", params=TEXTURES)
def marker_floor(request, ardrone):
    world = make_world(
        floor={"size": [8.0, 5.0], "texture": request.param, "seed": 5},
        markers=[{"name": "target", "kind": "colour", "colour": "pink", "size": 0.2, "position": [3.0, 2.5]},
                 {"name": "red", "kind": "colour", "colour": "red", "size": 0.2, "position": [5.0, 2.5]}])
    return world, BottomCameraRenderer(ardrone.camera, build_floor(world))


@pytest.mark.parametrize("level,tolerance", [("none", 1.0), ("nominal", 3.0)])
def test_colour_centre_matches_ground_truth(marker_floor, ardrone, level, tolerance):
    world, renderer = marker_floor
    detector = ColourDetector("target", colour_spec("pink"))
    red = ColourDetector("red", colour_spec("red"))
    noise = still_noise(ardrone, level, 3)
    rng = np.random.default_rng(11)
    errors = []
    for _ in range(25):
        # anywhere the whole marker is in view
        r, a = rng.uniform(0.0, 0.12), rng.uniform(-math.pi, math.pi)
        pose = CameraPose(3.0 + r * math.cos(a), 2.5 + r * math.sin(a), rng.uniform(0.9, 1.5),
                          yaw=rng.uniform(-math.pi, math.pi))
        frame, _ = noise.apply(renderer.render(pose))
        found = detector.detect(frame)
        truth = project(ardrone.camera, pose, 3.0, 2.5)
        assert len(found) == 1
        errors.append(math.dist((found[0].u, found[0].v), truth))
        assert red.detect(frame) == []          # pink is never red
    assert max(errors) <= tolerance, errors
    assert np.median(errors) <= tolerance / 2


def test_red_marker_detected_across_hue_wrap(marker_floor, ardrone):
    world, renderer = marker_floor
    frame, _ = still_noise(ardrone, "nominal", 4).apply(renderer.render(CameraPose(5.05, 2.45, 1.0)))
    found = ColourDetector("red", colour_spec("red")).detect(frame)
    assert len(found) == 1
    assert math.dist((found[0].u, found[0].v), project(ardrone.camera, CameraPose(5.05, 2.45, 1.0), 5.0, 2.5)) <= 3


@pytest.mark.parametrize("texture", TEXTURES)
def test_no_false_positives_on_marker_free_floors(texture, ardrone):
    """300 frames of each floor texture at nominal noise: no marker colour fires."""
    world = make_world(floor={"size": [8.0, 5.0], "texture": texture, "seed": 9})
    renderer = BottomCameraRenderer(ardrone.camera, build_floor(world))
    vision = Vision({name: {"colour": name} for name in ("pink", "red", "orange", "yellow", "green", "blue")})
    noise = still_noise(ardrone, "nominal", 5)
    rng = np.random.default_rng(2)
    hits = {}
    for i in range(300):
        pose = CameraPose(rng.uniform(1.0, 7.0), rng.uniform(1.0, 4.0), rng.uniform(0.7, 2.0),
                          yaw=rng.uniform(-math.pi, math.pi), pitch=rng.normal(0, 0.03), roll=rng.normal(0, 0.03))
        frame, _ = noise.apply(renderer.render(pose))
        for name, found in vision.detect(frame, i).items():
            if found:
                hits[name] = hits.get(name, 0) + 1
    assert hits == {}


def test_blue_grey_floor_is_not_the_blue_pad(ardrone):
    world = make_world(floor={"size": [8.0, 5.0], "texture": "carpet", "seed": 1, "tint": [150, 128, 112]})
    renderer = BottomCameraRenderer(ardrone.camera, build_floor(world))
    blue = ColourDetector("home", colour_spec("blue"))
    noise = still_noise(ardrone, "harsh", 1)
    for x in np.linspace(1.0, 7.0, 40):
        frame, _ = noise.apply(renderer.render(CameraPose(float(x), 2.5, 1.2, yaw=float(x))))
        assert blue.detect(frame) == []


def test_blue_pad_on_the_cobot_is_seen(paper_scene, ardrone):
    sim = Simulation(paper_scene, ardrone, seed=0, noise="none")
    sim.drone.takeoff()
    for _ in range(75):
        sim.step()
    obs = sim.drone.read()
    home = Vision({"home": {"colour": "blue"}}).get("home", obs.frame, obs.stamp_ns)
    pose = sim.drone._sample_at(obs.stamp_ns).pose
    pad = paper_scene.world.places["start"]
    truth = project(ardrone.camera, pose, pad.x, pad.y, paper_scene.world.cobot.deck_height_m)
    # Through H.264's 4:2:0 chroma colour edges fall on 2x2 blocks: within 1.5 px.
    assert home is not None and math.dist((home.u, home.v), truth) < 1.5


@pytest.mark.parametrize("texture", TEXTURES)
def test_odometry_over_two_metre_flight(texture, ardrone):
    """2 m straight at 1 m altitude in the simulator, nominal noise: <= 5 % distance error."""
    world = make_world(floor={"size": [8.0, 5.0], "texture": texture, "seed": 2},
                       cobot={"start": "a", "deck_height": 0.0, "pad": {"colour": "blue"}})
    sim = Simulation(Scene.build(world), ardrone, seed=4, noise="nominal")
    cam = ardrone.camera
    vo = VisualOdometry(cam.fx, cam.fy, cam.cx, cam.cy)
    sim.drone.takeoff()
    for _ in range(90):
        sim.step()
    start = (sim.drone.s.x, sim.drone.s.y)
    steps, frame_poses = [], []
    while math.hypot(sim.drone.s.x - start[0], sim.drone.s.y - start[1]) < 2.0:
        obs = sim.drone.read()
        steps.append(vo.update(obs.frame, obs.navdata.altitude_m))
        if obs.frame is not None:   # where the camera really was when this frame was taken
            frame_poses.append(sim.drone._sample_at(obs.stamp_ns).pose)
        sim.drone.send(VelocityCommand(vx=0.08))
        sim.step()
    fwd, left = integrate_steps(steps)
    true_dist = math.hypot(frame_poses[-1].x - frame_poses[0].x, frame_poses[-1].y - frame_poses[0].y)
    est = math.hypot(fwd, left)
    assert fwd > 0
    assert abs(est - true_dist) / true_dist <= 0.05, (est, true_dist)
