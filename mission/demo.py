"""The first-run demo: the drone takes off from the CoBot, flies 2.0 m forward over the
floor by the paper's moving-target rule, lands, and leaves two pictures behind."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2

from control.command import VelocityCommand
from robots.interfaces import FlightState
from robots.profiles import PlatformProfile
from robots.sim.simulator import Scene, Simulation
from mission.plots import save_plan

FORWARD_COMMAND = 0.05        # the paper's imagined marker 100 px ahead: k * 100 px
MAX_SECONDS = 120.0


@dataclass(frozen=True)
class DemoResult:
    seconds: float
    ticks: int
    planned_m: float
    forward_m: float            # ground truth, leg start to touch-down, along the heading
    sideways_m: float           # ... and across it (drift), positive to the left
    takeoff_offset_m: float
    landed_on: str
    camera_png: Path
    plan_png: Path


def run_demo(scene: Scene, profile: PlatformProfile, out_dir: Path, *, seed: int = 0,
             noise: str = "nominal", distance_m: float = 2.0) -> DemoResult:
    sim = Simulation(scene, profile, seed=seed, noise=noise)
    drone = sim.drone
    speed = profile.dynamics.steady_speed_mps(FORWARD_COMMAND)
    leg_s = distance_m / speed   # open loop, as the paper: commanded speed x travel time
    path: list[tuple[float, float]] = []
    phase = "takeoff"
    leg_start_ns = 0
    leg_start_xy = (0.0, 0.0)
    start_xy = (drone.s.x, drone.s.y)
    last_frame = hover_frame = None
    drone.takeoff()
    while sim.now_ns < MAX_SECONDS * 1e9:
        obs = drone.read()
        if obs.frame is not None:
            last_frame = obs.frame
        state = obs.navdata.state
        command = VelocityCommand()
        if phase == "takeoff" and state == FlightState.FLYING:
            phase, leg_start_ns = "forward", sim.now_ns
            leg_start_xy = (drone.s.x, drone.s.y)
        if phase == "forward":
            if (sim.now_ns - leg_start_ns) * 1e-9 < leg_s:
                command = VelocityCommand(vx=FORWARD_COMMAND)
            else:
                phase, leg_start_ns = "settle", sim.now_ns
        if phase == "settle" and (sim.now_ns - leg_start_ns) * 1e-9 > 3.0:
            hover_frame = last_frame   # what the camera sees at the end of the flight
            drone.land()
            phase = "landing"
        drone.send(command)
        if drone.state != FlightState.LANDED or phase != "landing":
            path.append((drone.s.x, drone.s.y))
        sim.step()
        if phase == "landing" and drone.state == FlightState.LANDED:
            break
    landing = sim.landing
    out_dir.mkdir(parents=True, exist_ok=True)
    camera_png = out_dir / "camera.png"
    cv2.imwrite(str(camera_png), hover_frame if hover_frame is not None else last_frame)
    end_xy = (drone.s.x, drone.s.y)
    heading = sim.world.places[sim.world.cobot.start].heading or 0.0
    dx, dy = end_xy[0] - leg_start_xy[0], end_xy[1] - leg_start_xy[1]
    forward = dx * math.cos(heading) + dy * math.sin(heading)
    sideways = -dx * math.sin(heading) + dy * math.cos(heading)
    pad = (min(p[0] for p in path) - 0.8, max(p[0] for p in path) + 0.8,
           min(p[1] for p in path) - 0.8, max(p[1] for p in path) + 0.8)
    plan_png = save_plan(scene.world, scene.floor, out_dir / "plan.png", path_xy=path,
                         landing=end_xy, zoom=pad,
                         title=f"demo: fly {distance_m:g} m forward in '{scene.world.name}' "
                               f"(seed {seed}, noise {noise})")
    return DemoResult(seconds=sim.now_ns * 1e-9, ticks=sim.clock.tick, planned_m=distance_m,
                      forward_m=forward, sideways_m=sideways,
                      takeoff_offset_m=math.hypot(leg_start_xy[0] - start_xy[0], leg_start_xy[1] - start_xy[1]),
                      landed_on=landing.surface if landing else "(in the air)",
                      camera_png=camera_png, plan_png=plan_png)
