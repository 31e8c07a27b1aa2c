"""Putting a mission together: tree + world + config + seed -> a runner on the simulator.

This is what `cosearch run` does, and what tests and sweeps call."""

from __future__ import annotations

import dataclasses
import math
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from py_trees.behaviour import Behaviour

from behaviours import MapArea, MapStop, MissionContext, register_mission_leaves
from mission.bundled import bundled_names, bundled_path
from mission.config import MissionConfig, check_area_plans, check_tree_markers, check_tree_places, load_config
from mission.hardware import HardwareBackend, drone_profile, open_drone
from mission.registry import NodeRegistry, default_registry
from mission.mission_result import MissionResult
from mission.runner import MissionRunner, SimBackend, Tick
from mission.worlds import resolve_world
from mission.statechart_node import StateChart
from mission.xml import check_flight_states, export_tree, load_charts, load_tree
from perception import Vision, VisualOdometry
from robots.clock import WallClock
from robots.interfaces import CoBot
from robots.profiles import PlatformProfile, load_profile
from robots.schema import ConfigError
from robots.sim.faults import Fault
from robots.sim.simulator import Scene, Simulation
from robots.sim.world import World
from mission.search_plan import area_plans, planned_search_s


def mission_registry() -> NodeRegistry:
    """BT.CPP built-ins, the mission leaves and the StateChart node."""
    registry = register_mission_leaves(default_registry())
    registry.register(StateChart)
    return registry


def tree_names() -> list[str]:
    return bundled_names("trees", ".xml")


def tree_path(name_or_path: str) -> Path:
    """A bundled tree's XML file (`cobot_search`) or chart's SCXML file (`square_chart`) by
    name, or the given path (a tree .xml or a chart .scxml)."""
    if name_or_path in bundled_names("charts", ".scxml"):
        return bundled_path(name_or_path, "charts", ".scxml", "chart", (".scxml",))
    return bundled_path(name_or_path, "trees", ".xml", "tree", (".xml", ".scxml"))


def map_areas(world: World | None, only: Sequence[str] | None = None) -> dict[str, MapArea]:
    """The search areas of a world's building map as the leaves see them (none without a
    world); `only`: just those (ConfigError naming an area the world lacks)."""
    if world is None:
        return {}
    names = [a.name for a in world.areas]
    for name in only or ():
        if name not in names:
            raise ConfigError(f"--areas: world {world.name!r} has no area {name!r} (its areas are "
                              f"{', '.join(names) or 'none'})")
    areas = {}
    for a in world.areas:
        if only and a.name not in only:
            continue
        stops = tuple(MapStop(p, (world.places[p].x, world.places[p].y), world.places[p].heading)
                      for p in (a.places or (a.place,)))
        areas[a.name] = MapArea(a.name, stops[0].xy, stops[0].heading, a.min_xy, a.max_xy,
                                outline=a.polygon, keep_outs=a.keep_outs, stops=stops)
    return areas


def _points(rows) -> tuple[tuple[float, float], ...]:
    return tuple((float(x), float(y)) for x, y in rows)


MAP_AREAS_ATTACHMENT = "map_areas.json"
# A simulated mission makes its camera frames on a thread of their own (robots.sim.frame_ahead):
# a single run on two cores takes less wall time; the frames are the same either way.
FRAMES_AHEAD = True


def map_areas_json(areas: dict[str, MapArea]) -> str:
    """The map areas as the JSON a log attaches (a replay reads them back with
    map_areas_from_json; floats round-trip exactly)."""
    return json.dumps([dataclasses.asdict(a) for a in areas.values()], indent=1)


def map_areas_from_json(text: str | bytes, where: str) -> dict[str, MapArea]:
    """The map areas of a log's attachment; ConfigError naming `where` when malformed."""
    try:
        rows = json.loads(text)
        areas = [MapArea(r["name"], tuple(r["stop_xy"]), r["stop_heading"], tuple(r["min_xy"]), tuple(r["max_xy"]),
                         outline=_points(r.get("outline", ())),
                         keep_outs=tuple(_points(k) for k in r.get("keep_outs", ())),
                         stops=tuple(MapStop(s["place"], tuple(s["xy"]), s["heading"]) for s in r.get("stops", ())))
                 for r in rows]
    except (ValueError, TypeError, KeyError) as exc:
        raise ConfigError(f"{where}: expected a list of search areas (name, stop_xy, stop_heading, min_xy, "
                          f"max_xy), got a malformed one ({exc})") from None
    return {a.name: a for a in areas}


def search_time_limit(config: MissionConfig, profile: PlatformProfile, world: World | None,
                      context: MissionContext, root: Behaviour) -> float:
    """The mission time limit: the config's, or, for a tree that plans coverage
    (PlanCoverage), what searching every area of the map needs when that is longer
    (mission.search_plan.planned_search_s), so the default limit never cuts a plan short."""
    if world is None or not context.map_areas or not any(
            getattr(node, "plans_coverage", lambda: False)() for node in root.iterate()):
        return config.mission_time_s
    speed = context.speed.speed_for_offset(150.0)
    plans = area_plans(context.map_areas, profile, speed, object_size_m=config.object_size_m,
                       reserve_pct=config.safety.battery_low_pct)
    needed = planned_search_s(world, plans, context.map_areas, profile, config.safety.battery_low_pct)
    return max(config.mission_time_s, math.ceil(needed / 60.0) * 60.0)


def build_context(config: MissionConfig, profile: PlatformProfile, drone, cobot,
                  areas: dict[str, MapArea] | None = None, *, portable: bool = True
                  ) -> tuple[MissionContext, VisualOdometry | None]:
    """The MissionContext (and visual odometry, when legs close on it) for a config, a
    platform and the building map's search areas (map_areas(world)): one construction for
    simulated, replayed and real missions, so a replay flies the tree exactly as it was flown.
    `portable` False: the perception of logs recorded before portable numerics
    (perception.portable), for their replay."""
    context = MissionContext(map_areas=dict(areas or {}), drone=drone, cobot=cobot,
                             vision=Vision(config.markers, portable=portable),
                             controller=config.controller, speed=profile.speed_model(),
                             frame_period_s=1.0 / profile.camera.frame_rate,
                             close_legs_on=config.close_legs_on, centre=config.centre, camera=profile.camera,
                             battery_flight_time_s=profile.battery.flight_time_s,
                             battery_reserve_pct=config.safety.battery_low_pct,
                             coverage_target_pct=config.coverage_pct, object_size_m=config.object_size_m)
    cam = profile.camera
    fence = config.safety.geofence
    needs_odometry = config.close_legs_on == "odometry" or (fence is not None and fence.radius_m is not None)
    odometry = VisualOdometry(cam.fx, cam.fy, cam.cx, cam.cy, portable=portable) if needs_odometry else None
    return context, odometry


@dataclass
class SimMission:
    """One seeded mission on the simulator, ready to run."""
    root: Behaviour
    tree_xml: str
    world: World
    config: MissionConfig
    profile: PlatformProfile
    sim: Simulation
    context: MissionContext
    runner: MissionRunner
    registry: NodeRegistry | None = None     # the nodes the tree was built from (its leaf modules)

    def run(self) -> MissionResult:
        """Fly the mission to its end (drone landed) and return what happened."""
        try:
            return self.runner.run()
        finally:
            self.sim.close()


def sim_mission(tree: str | Path | Behaviour = "cobot_search", world: str | World | Scene = "office", *,
                seed: int = 0, noise: str = "nominal", controller: str | None = None,
                config: MissionConfig | None = None, profile: str | None = None,
                observers: list[Callable[[Tick], None]] | None = None,
                registry: NodeRegistry | None = None, faults: Sequence[Fault] = (),
                time_limit_s: float | None = None, areas: Sequence[str] | None = None,
                frames_ahead: bool = FRAMES_AHEAD) -> SimMission:
    """faults: robots.sim.faults.Fault (parse_fault("gust:speed=0.5")), added to the world's.
    time_limit_s: None for the config's limit, or for a tree that plans coverage the
    plan's need when that is longer (search_time_limit). areas: search only these of the
    world's areas (`cosearch run --areas`). frames_ahead: make each camera frame on a thread
    while the tick before it runs (robots.sim.frame_ahead; the same bytes either way)."""
    registry = registry or mission_registry()
    config = config or load_config()
    config = config.with_overrides(controller=controller, profile=profile)
    if isinstance(tree, Behaviour):
        root = tree
        load_charts(root, registry)     # a StateChart built in Python: its chart, with these nodes
    else:
        root = load_tree(tree_path(str(tree)), registry)
    check_tree_markers(config, root)
    check_flight_states(root)         # a leaf certainly in the wrong flight state, before anything flies
    tree_xml = export_tree(root, registry)
    world = world if isinstance(world, (Scene, World)) else resolve_world(world)
    check_tree_places(world.world if isinstance(world, Scene) else world, root)
    scene = world if isinstance(world, Scene) else Scene.build(world)
    platform = load_profile(config.profile)
    sim = Simulation(scene, platform, seed=seed, noise=noise, faults=faults, frames_ahead=frames_ahead)
    check_area_plans(scene.world, root, platform.camera, config.object_size_m)
    context, odometry = build_context(config, platform, sim.drone, sim.cobot, map_areas(scene.world, areas))
    if time_limit_s is None:
        time_limit_s = search_time_limit(config, platform, scene.world, context, root)
    runner = MissionRunner(root, context, SimBackend(sim), time_limit_s=time_limit_s, safety=config.safety,
                           odometry=odometry, observers=observers)
    return SimMission(root, tree_xml, scene.world, config, platform, sim, context, runner, registry)


@dataclass
class HardwareMission:
    """One mission on a real drone (or a protocol emulator), ready to run: `run()`
    connects, flies the tree on wall time and always closes the link."""
    root: Behaviour
    tree_xml: str
    config: MissionConfig
    profile: PlatformProfile
    url: str
    backend: HardwareBackend
    context: MissionContext
    runner: MissionRunner
    world: World | None = None
    sim: None = None
    registry: NodeRegistry | None = None

    def connect(self, connect_timeout_s: float = 10.0) -> None:
        """Connect to the drone now (ConnectionError, the link closed, when it does not
        answer), so a caller can make its run folder and log only once there is a drone to
        fly; `run()` then goes on over this link."""
        drone = self.backend.drone
        try:
            drone.connect(connect_timeout_s)
        except BaseException:
            drone.close()
            raise

    def run(self, connect_timeout_s: float = 10.0) -> MissionResult:
        drone = self.backend.drone
        try:
            drone.connect(connect_timeout_s)     # at once when connect() came first
            return self.runner.run()
        finally:
            drone.close()


def hardware_mission(tree: str | Path | Behaviour, url: str, *, controller: str | None = None,
                     config: MissionConfig | None = None, profile: str | None = None,
                     cobot: CoBot | None = None, observers: list[Callable[[Tick], None]] | None = None,
                     registry: NodeRegistry | None = None) -> HardwareMission:
    """A mission flown through the backend a --drone URL names (`tello://HOST`,
    `ardrone2://HOST`). Nothing is sent until `run()`; the profile defaults to the URL's."""
    registry = registry or mission_registry()
    config = (config or load_config()).with_overrides(controller=controller, profile=profile or drone_profile(url))
    root = tree if isinstance(tree, Behaviour) else load_tree(tree_path(str(tree)), registry)
    if isinstance(tree, Behaviour):
        load_charts(root, registry)
    check_tree_markers(config, root)
    check_flight_states(root)
    tree_xml = export_tree(root, registry)
    platform = load_profile(config.profile)
    clock = WallClock()
    drone = open_drone(url, clock, platform)
    backend = HardwareBackend(drone, cobot, platform.camera.frame_rate, clock)
    context, odometry = build_context(config, platform, drone, backend.cobot)
    runner = MissionRunner(root, context, backend, time_limit_s=config.mission_time_s, safety=config.safety,
                           odometry=odometry, observers=observers)
    return HardwareMission(root, tree_xml, config, platform, url, backend, context, runner, registry=registry)
