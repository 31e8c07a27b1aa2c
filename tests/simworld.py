"""Small hand-made worlds for simulator tests."""

from __future__ import annotations

import copy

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
