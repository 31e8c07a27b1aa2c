"""The paper's moving-target navigation in the noise-free simulator (issue 3): a pattern
flown by imagined targets, then its reversed trajectory, returns to the start."""

from __future__ import annotations

import math

import pytest

from control import (PidController, PatternExecutor, SegmentPlayer, Trajectory,
                     VelocityCommand, default_patterns)
from robots.interfaces import FlightState
from robots.sim.simulator import Simulation
from tests.platform_constants import CENTRE, paper_gains

DT = 1 / 30


def airborne(scene, profile) -> Simulation:
    sim = Simulation(scene, profile, seed=0, noise="none")
    sim.drone.takeoff()
    while sim.drone.state != FlightState.FLYING:
        sim.step()
    return sim


def settle(sim: Simulation, seconds: float) -> None:
    for _ in range(int(seconds * 30)):
        sim.drone.send(VelocityCommand())
        sim.step()


@pytest.mark.parametrize("pattern,params", [
    ("forward", {"distance": 2.0}),
    ("square", {"side": 1.0}),
    ("lawnmower", {"width": 1.0, "length": 1.2, "spacing": 0.5}),
    ("expanding_square", {"step": 0.6, "legs": 5}),   # legs >= 2.6 s; 0.4 m legs leave ~7 cm
])
def test_reversed_trajectory_returns_to_start(paper_scene, ardrone, pattern, params):
    sim = airborne(paper_scene, ardrone)
    start = (sim.drone.s.x, sim.drone.s.y)
    speed = ardrone.speed_model()
    legs = default_patterns().legs(pattern, **params)
    executor = PatternExecutor(legs, speed, centre=CENTRE)
    controller = PidController(paper_gains())   # the paper preset
    trajectory = Trajectory()
    while (target := executor.step(DT)) is not None:
        command = controller.command(target, DT, imagined=True)
        trajectory.record(command, DT)
        sim.drone.send(command)
        sim.step()
    settle(sim, 6.0)
    far = math.hypot(sim.drone.s.x - start[0], sim.drone.s.y - start[1])
    # The firmware's hover mode brakes both flights short; the reversal accounts for it.
    player = SegmentPlayer(trajectory.reversed_braking(speed))
    while (command := player.step(DT)) is not None:
        sim.drone.send(command)
        sim.step()
    settle(sim, 6.0)
    error = math.hypot(sim.drone.s.x - start[0], sim.drone.s.y - start[1])
    if pattern == "forward":
        # The leg flies distance / steady speed; starting from rest and braking in hover at
        # the end, it falls short by the speed model's brake shortfall.
        expected = 2.0 - speed.speed_for_offset(100) * speed.brake_shortfall_s
        assert far == pytest.approx(expected, abs=0.05)
    assert error <= 0.05, (error, far)


# (with cy = 218.7 a pitch of -0.15 would push the marker past the bottom edge)
@pytest.mark.parametrize("roll,pitch", [(0.0, 0.12), (0.12, 0.0), (-0.08, -0.10), (0.1, 0.1)])
def test_levelling_undoes_the_tilt_shift_of_the_simulated_bottom_camera(roll, pitch):
    """A marker straight below a tilted drone shows up far off centre; levelled with the
    IMU attitude it is back at the centre (what the improved controller feeds its PID)."""
    from control.image_controller import level_pixel
    from mission.worlds import resolve_world
    from perception import Vision
    from robots.profiles import load_profile
    from robots.sim.camera import BottomCameraRenderer, CameraPose
    from robots.sim.simulator import Scene

    world = resolve_world("centre")
    scene = Scene.build(world)
    profile = load_profile("ardrone2")
    renderer = BottomCameraRenderer(profile.camera, scene.floor, scene.deck, world.cobot.deck_height_m)
    target = next(m for m in world.markers if m.name == "target")
    frame = renderer.render(CameraPose(x=target.x, y=target.y, z=1.0, yaw=0.0, pitch=pitch, roll=roll))
    seen = Vision({"target": {"colour": "pink"}}).get("target", frame, 0)
    assert seen is not None
    cam = profile.camera      # straight below is the principal point (cx, cy)
    assert math.hypot(seen.u - cam.cx, seen.v - cam.cy) > 50          # the tilt alone moves it this far
    u, v = level_pixel((seen.u, seen.v), (roll, pitch), cam.fx)
    assert math.hypot(u - cam.cx, v - cam.cy) < 6
