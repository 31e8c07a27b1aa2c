"""Small hand-made worlds for simulator tests, and a fingerprint of what a simulation
sends the mission (the bit-for-bit checks of its levels)."""

from __future__ import annotations

import copy
import hashlib
import struct

from control.command import VelocityCommand
from robots.sim.simulator import Simulation
from robots.sim.world import World
from robots.sim.world_file import parse_world

BASE = {
    "name": "test",
    "floor": {"size": [8.0, 5.0], "texture": "carpet", "seed": 3, "resolution": 0.003},
    "places": {
        "a": {"position": [1.0, 2.5], "heading_deg": 0},
        "b": {"position": [4.0, 2.5]},
        "c": {"position": [4.0, 4.0], "heading_deg": 90},
        "island": {"position": [7.0, 0.5]},
    },
    "corridors": [["a", "b"], ["b", "c"]],
    "markers": [],
    "cobot": {"start": "a", "speed": 0.75, "deck_height": 0.35, "deck_diameter": 0.55,
              "pad": {"colour": "blue", "size": 0.3}},
}


def world_dict(**changes) -> dict:
    data = copy.deepcopy(BASE)
    for key, value in changes.items():
        data[key] = value
    return data


def make_world(**changes) -> World:
    return parse_world(world_dict(**changes), "test.yaml")


def fingerprint(sim: Simulation, ticks: int = 150) -> str:
    """sha256 prefix of `ticks` ticks of navdata, CoBot status, truth and every 50th frame,
    under a fixed script of commands and a CoBot move."""
    h = hashlib.sha256()
    sim.drone.takeoff()
    for t in range(ticks):
        obs = sim.drone.read()
        status = sim.cobot.read()
        nav = obs.navdata
        h.update(struct.pack("<4d", nav.altitude_m, *(nav.velocity or (0, 0)), nav.battery_pct))
        h.update(struct.pack("<3d", *nav.attitude))
        h.update(struct.pack("<3d", status.pose.x, status.pose.y, status.pose.theta))
        truth = sim.truth()
        d = truth.drone
        h.update(struct.pack("<6d", d.x, d.y, d.z, d.yaw, d.pitch, d.roll))
        if obs.frame is not None and t % 50 == 0:
            h.update(obs.frame.tobytes())
        sim.drone.send(VelocityCommand(0.05 if t < 100 else 0.0, 0.02, 0.0, 0.1 if 60 < t < 80 else 0.0))
        if t == 120:
            sim.cobot.navigate_to("b")
        sim.step()
    return h.hexdigest()[:16]
