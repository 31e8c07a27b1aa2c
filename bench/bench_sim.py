"""Simulator speed: rendering with nominal noise, physics, and a whole simulated second.

Targets (one core, issue 2): render + nominal noise <= 1 ms per 640x360 frame; one
simulated second (30 frames + physics) <= 35 ms, i.e. >= 28x real time. Medians over a
forward search flight in the `paper` world (take-off, then the paper's vx = 0.05)."""

from __future__ import annotations

import time

import cv2
import numpy as np

from control.command import VelocityCommand
from mission.worlds import resolve_world
from robots.profiles import load_profile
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
    sim = _flight(scene, seed=1)
    render, physics, tick = [], [], []
    for _ in range(FRAMES):
        t0 = time.perf_counter()
        sim.drone.read()                       # render + noise + navdata, once per tick
        t1 = time.perf_counter()
        sim.drone.send(VelocityCommand(vx=0.05))
        sim.step()                             # physics: 4 sub-steps
        t2 = time.perf_counter()
        render.append(t1 - t0)
        physics.append(t2 - t1)
        tick.append(t2 - t0)
    # A simulated second is 30 ticks: take the median over consecutive 30-tick windows.
    seconds = [sum(tick[i:i + 30]) for i in range(0, FRAMES - 29, 30)]
    ms = lambda xs: float(np.median(xs) * 1e3)  # noqa: E731
    return [
        {"name": "sim render + nominal noise (per frame)", "median_ms": ms(render), "target_ms": 1.0,
         "frames": FRAMES},
        {"name": "sim physics step (per frame, 4 sub-steps)", "median_ms": ms(physics), "target_ms": None,
         "frames": FRAMES},
        {"name": "sim one simulated second (30 frames)", "median_ms": ms(seconds), "target_ms": 35.0,
         "frames": FRAMES},
    ]


if __name__ == "__main__":
    for row in run():
        print(row)
