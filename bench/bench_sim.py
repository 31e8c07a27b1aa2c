"""Simulator speed: rendering with nominal noise, the camera's codec, physics, and a whole
simulated second, over a forward search flight in the `paper` world (take-off, then the
paper's vx = 0.05).

Targets (one core): render + nominal noise <= 0.5 ms per frame (issue 18: the floor and
deck warps at the sensor's 320x180, blur, exposure and noise there, and the scaling to the
640x360 stream), beside the same at the stream's resolution (the renderer before issue 18)
for the ratio; one simulated second (30 frames with the H.264 encode and decode + physics)
<= 35 ms, i.e. >= 28x real time.

Times are CPU time of this process (`time.process_time`): everything runs on one thread
and the machine is shared, so wall time would measure the neighbours."""

from __future__ import annotations

import time

import cv2
import numpy as np

from control.command import VelocityCommand
from mission.worlds import resolve_world
from robots.profiles import load_profile
from robots.sim.camera import BottomCameraRenderer
from robots.sim.noise import CameraNoise
from robots.sim.simulator import Scene, Simulation

FRAMES = 600


def _flight(scene: Scene, seed: int) -> Simulation:
    sim = Simulation(scene, load_profile("ardrone2"), seed=seed, noise="nominal")
    sim.drone.takeoff()
    for _ in range(90):          # off the CoBot, out of the deck's close-up
        sim.drone.send(VelocityCommand())
        sim.step()
    return sim


def run() -> list[dict]:
    cv2.setNumThreads(1)
    scene = Scene.build(resolve_world("paper"))
    profile = load_profile("ardrone2")
    cam = profile.camera
    level = profile.noise_level("nominal")
    sensor = (BottomCameraRenderer(cam.sensor, scene.floor, scene.deck, scene.world.cobot.deck_height_m),
              CameraNoise(level, np.random.default_rng(1), cam.height, cam.width, cam.sensor_scale))
    stream = (BottomCameraRenderer(cam, scene.floor, scene.deck, scene.world.cobot.deck_height_m),
              CameraNoise(level, np.random.default_rng(1), cam.height, cam.width, 1))
    sim = _flight(scene, seed=1)
    clock = time.process_time
    render, render_stream, camera, physics, tick = [], [], [], [], []
    for _ in range(FRAMES):
        pose, cobot = sim.drone.camera_pose(), sim.cobot.pose
        for (renderer, noise), out in ((sensor, render), (stream, render_stream)):   # alternate
            t0 = clock()
            noise.apply(renderer.render(pose, cobot))
            out.append(clock() - t0)
        t0 = clock()
        sim.drone.read()                       # render + noise + H.264 + navdata, once per tick
        t1 = clock()
        sim.drone.send(VelocityCommand(vx=0.05))
        sim.step()                             # physics: 4 sub-steps
        t2 = clock()
        camera.append(t1 - t0)
        physics.append(t2 - t1)
        tick.append(t2 - t0)
    # A simulated second is 30 ticks: take the median over consecutive 30-tick windows.
    seconds = [sum(tick[i:i + 30]) for i in range(0, FRAMES - 29, 30)]
    ms = lambda xs: float(np.median(xs) * 1e3)  # noqa: E731
    p95 = lambda xs: float(np.percentile(xs, 95) * 1e3)  # noqa: E731
    return [
        {"name": "sim render + nominal noise, 320x180 sensor scaled to 640x360 (per frame)",
         "median_ms": ms(render), "p95_ms": p95(render), "target_ms": 0.5, "frames": FRAMES},
        {"name": f"sim   the same rendered at 640x360 (before issue 18; {ms(render_stream) / ms(render):.1f}x)",
         "median_ms": ms(render_stream), "p95_ms": p95(render_stream), "target_ms": None, "frames": FRAMES},
        {"name": "sim camera read: render + noise + H.264 encode + decode + navdata (per frame)",
         "median_ms": ms(camera), "p95_ms": p95(camera), "target_ms": None, "frames": FRAMES},
        {"name": "sim physics step (per frame, 4 sub-steps)", "median_ms": ms(physics), "target_ms": None,
         "frames": FRAMES},
        {"name": "sim one simulated second (30 frames)", "median_ms": ms(seconds), "target_ms": 35.0,
         "frames": FRAMES},
    ]


if __name__ == "__main__":
    for row in run():
        print(row)
