"""Seeded object-search trials nobody tuned for: a random building (3-5 rooms of 2.4-5 m
off a corridor, each with its CoBot stop anywhere along its door wall) and the target
put uniformly on a random area's free floor. `cosearch sweep --task object-search
--random-target [--random-building]` flies them, so the found rate measures coverage.

Both are written as world YAML data and read by the world parser, so a generated
building is checked exactly as a user's file is (and can be saved and flown again).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

from robots.sim.world import World
from robots.sim.world_file import parse_world
from robots.sim.world import Marker

CORRIDOR_Y = (4.4, 5.6)            # the corridor's walls (m); rooms open off both sides
ROOM_SIZE_M = (2.4, 5.0)           # room width and depth, each drawn uniformly
STOP_INSET_M = 0.2                 # the CoBot stops this far inside the door
WALL_GAP_M = 0.2                   # between two rooms on one side
TEXTURES = ("carpet", "wood", "tiles")
TARGET_SIZE_M = 0.2


def random_building(seed: int, rooms: int | None = None) -> World:
    """A building of `rooms` (default 3-5, drawn) rooms along a corridor running east from
    the dock, alternately south and north of it, each searched from a stop just inside its
    door, the door anywhere along the corridor wall. No target (place_target adds one)."""
    rng = np.random.default_rng([seed, 0xB111D])
    count = int(rooms if rooms is not None else rng.integers(3, 6))
    x_next = {"south": 2.0, "north": 2.0}
    places = {"dock": {"position": [1.0, 5.0], "heading_deg": 0}}
    corridors, areas, regions = [], [], []
    hall_prev = "dock"
    halls = []
    for i in range(count):
        side = "south" if i % 2 == 0 else "north"
        width, depth = (float(rng.uniform(*ROOM_SIZE_M)) for _ in range(2))
        x0 = x_next[side]
        x1 = x0 + width
        x_next[side] = x1 + WALL_GAP_M
        if side == "south":
            y0, y1, heading, stop_y = CORRIDOR_Y[0] - depth, CORRIDOR_Y[0], -90, CORRIDOR_Y[0] - STOP_INSET_M
        else:
            y0, y1, heading, stop_y = CORRIDOR_Y[1], CORRIDOR_Y[1] + depth, 90, CORRIDOR_Y[1] + STOP_INSET_M
        door_x = float(rng.uniform(x0 + 0.4, x1 - 0.4))     # anywhere along the wall, clear of the corners
        name = f"room{i + 1}"
        hall = f"hall{i + 1}"
        places[hall] = {"position": [round(door_x, 3), 5.0]}
        places[name] = {"position": [round(door_x, 3), round(stop_y, 3)], "heading_deg": heading}
        halls.append((door_x, hall))
        corridors.append([hall, name])
        box = [[round(x0, 3), round(y0, 3)], [round(x1, 3), round(y1, 3)]]
        areas.append({"name": name, "min": box[0], "max": box[1]})
        regions.append({"texture": TEXTURES[int(rng.integers(len(TEXTURES)))], "min": box[0], "max": box[1]})
    for _, hall in sorted(halls):
        corridors.append([hall_prev, hall])
        hall_prev = hall
    top = max(a["max"][1] for a in areas) + 0.6
    bottom = min(a["min"][1] for a in areas)
    shift = 0.6 - bottom if bottom < 0.6 else 0.0          # keep the whole building on the floor
    for a, r in zip(areas, regions):
        for key in ("min", "max"):
            a[key] = [a[key][0], round(a[key][1] + shift, 3)]
            r[key] = list(a[key])
    for p in places.values():
        p["position"] = [p["position"][0], round(p["position"][1] + shift, 3)]
    data = {
        "name": f"random-building-{seed}",
        "description": f"{count} rooms off a corridor, generated from seed {seed} (mission.random_search)",
        "floor": {"size": [round(max(x_next.values()) + 1.5, 3), round(top + shift, 3)], "texture": "tiles",
                  "seed": int(rng.integers(2**31)), "resolution": 0.004, "regions": regions},
        "places": places, "corridors": corridors, "areas": areas, "markers": [],
        "cobot": {"start": "dock", "speed": 0.75, "deck_height": 0.35, "deck_diameter": 0.55,
                  "pad": {"colour": "blue", "size": 0.3}},
    }
    return parse_world(data, f"<random building {seed}>")


def place_target(world: World, seed: int, size_m: float = TARGET_SIZE_M) -> World:
    """The world with its target (a pink square, added when it has none) moved to a point
    drawn uniformly over a uniformly drawn area's free floor: wholly inside the room, not
    under a keep-out part, nor under the CoBot parked at the area's stop."""
    if not world.areas:
        raise ValueError(f"world {world.name!r} has no areas to put the target in")
    rng = np.random.default_rng([seed, 0x7A26E7])
    area = world.areas[int(rng.integers(len(world.areas)))]
    half = size_m / 2
    free = Polygon(area.polygon).buffer(-half, join_style="mitre")
    if area.keep_outs:
        free = free.difference(unary_union([Polygon(k) for k in area.keep_outs]).buffer(half, join_style="mitre"))
    # Not under the CoBot where it parks to serve the area: its deck hides the floor there.
    parked = world.cobot.deck_diameter_m / 2 + half
    for place in area.places or (area.place,):
        p = world.places[place]
        free = free.difference(Point(p.x, p.y).buffer(parked))
    x0, y0, x1, y1 = free.bounds
    for _ in range(10_000):
        x, y = float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1))
        if free.contains(Point(x, y)):
            break
    else:
        raise ValueError(f"area {area.name!r} has no free floor for a {size_m:g} m target")
    yaw = float(rng.uniform(0.0, 2 * math.pi))
    existing = [m for m in world.markers if m.name == "target"]
    target = (dataclasses.replace(existing[0], x=x, y=y, yaw=yaw) if existing else
              Marker("target", "colour", size_m, x, y, yaw, colour="pink", shape="square"))
    markers = tuple(m for m in world.markers if m.name != "target") + (target,)
    return dataclasses.replace(world, markers=markers, name=world.name)
