"""The object-search service (issue 16): the CoBot carries the drone from area to area
until the target is found, and the mission says where it is on the building map.

The missions here fly a small two-room world (two 1.0 x 2.2 m rooms, each covered in two
rows), so each takes seconds; the bundled five-room `building` is measured by
`cosearch sweep --task object-search` (docs). The seeded missions run in one module
fixture on both cores and return plain data. The coverage planner, the seen grid and the
map checks are tested in test_coverage.py."""

from __future__ import annotations

import math
import multiprocessing

import pytest

from behaviours import MapAnchor
from behaviours.base import PortError
from mission.builders import object_search
from mission.missions import sim_mission
from mission.object_sweep import repeats_without_charge, trial_success
from mission.supervisor import SafetyLimits, SafetySupervisor
from mission.worlds import resolve_world
from robots.interfaces import FlightState, NavData, Observation
from robots.schema import ConfigError
from tests.simworld import make_world
from tests.platform_constants import SPEED, CAMERA

TWO_ROOMS = dict(
    floor={"size": [8.0, 5.0], "texture": "carpet", "seed": 3, "resolution": 0.004,
           "regions": [{"texture": "wood", "min": [2.4, 2.8], "max": [3.6, 5.0]}]},
    places={"dock": {"position": [1.0, 2.0], "heading_deg": 0}, "hall_a": {"position": [3.0, 2.0]},
            "hall_b": {"position": [6.0, 2.0]}, "room_a": {"position": [3.0, 2.6], "heading_deg": 90},
            "room_b": {"position": [6.0, 2.6], "heading_deg": 90}},
    corridors=[["dock", "hall_a"], ["hall_a", "hall_b"], ["hall_a", "room_a"], ["hall_b", "room_b"]],
    areas=[{"name": "room_a", "min": [2.5, 2.4], "max": [3.5, 4.6]},
           {"name": "room_b", "min": [5.5, 2.4], "max": [6.5, 4.6]}],
    cobot={"start": "dock", "speed": 0.75, "deck_height": 0.35, "deck_diameter": 0.55,
           "pad": {"colour": "blue", "size": 0.3}},
)
TARGET_IN_B = [{"name": "target", "kind": "colour", "colour": "pink", "shape": "square", "size": 0.2,
                "position": [6.0, 3.8]}]
TARGET_IN_A_CORNER = [{"name": "target", "kind": "colour", "colour": "pink", "shape": "square", "size": 0.2,
                       "position": [3.38, 4.48]}]     # room_a's far north-east corner, 12 cm from both walls
# room_b's hard places: beside the door the CoBot stops in (not under the CoBot), at the far wall.
TARGET_BY_THE_DOOR = [{"name": "target", "kind": "colour", "colour": "pink", "shape": "square", "size": 0.2,
                       "position": [6.38, 2.52]}]
TARGET_AT_THE_FAR_WALL = [{"name": "target", "kind": "colour", "colour": "pink", "shape": "square", "size": 0.2,
                           "position": [5.62, 4.49]}]
TARGET_NOWHERE = [{"name": "target", "kind": "colour", "colour": "pink", "shape": "square", "size": 0.2,
                   "position": [1.0, 4.5]}]
AREAS = ("room_a", "room_b")


def _world(markers):
    return make_world(**TWO_ROOMS, markers=markers)


def _fly(job: tuple) -> dict:
    name, seed = job
    markers = {"nowhere": TARGET_NOWHERE, "corner": TARGET_IN_A_CORNER, "short": TARGET_NOWHERE,
               "door": TARGET_BY_THE_DOOR, "far": TARGET_AT_THE_FAR_WALL}.get(name, TARGET_IN_B)
    faults = []
    if name == "drain":
        from robots.sim.faults import parse_fault
        faults = [parse_fault("battery_drain:after=takeoff,at=4")]
    tree = object_search(AREAS) if name not in ("every", "only_b") else object_search()
    mission = sim_mission(tree, _world(markers), seed=seed, faults=faults,
                          time_limit_s=60.0 if name == "short" else None,
                          areas=["room_b"] if name == "only_b" else None)
    landings = []
    mission.runner.observers.append(lambda tick: landings.append(mission.sim.landing))
    r = mission.run()
    surfaces = [b.surface for a, b in zip(landings, landings[1:]) if a is None and b is not None]
    return {"status": r.status, "exit": r.exit_code, "found_in": r.found_in, "error": r.target_map_error_m,
            "true_area": r.target_true_area, "areas": r.areas, "landed_on_cobot": r.landed_on_cobot,
            "surfaces": surfaces, "located_s": r.target_located_s,
            "events": [e["text"] for e in r.events], "coverage": {c["area"]: c for c in r.coverage},
            "reason": r.reason, "time_limit_s": mission.runner.time_limit_ns * 1e-9}


JOBS = [("found", 0), ("found", 1), ("nowhere", 0), ("drain", 0), ("corner", 0), ("door", 0), ("far", 0),
        ("short", 0), ("every", 3), ("only_b", 0)]


@pytest.fixture(scope="module")
def flown() -> dict:
    with multiprocessing.get_context("fork").Pool(2) as pool:
        return dict(zip(JOBS, pool.map(_fly, JOBS)))


# Missions --------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", [0, 1])
def test_the_target_is_found_in_its_area_and_placed_on_the_map(flown, seed):
    r = flown[("found", seed)]
    assert r["status"] == "succeeded" and r["exit"] == 0
    assert r["found_in"] == r["true_area"] == "room_b"
    assert r["error"] < 0.15                       # the p95 target, per mission
    assert [v["area"] for v in r["areas"]] == ["room_a", "room_b"]
    assert [v["outcome"] for v in r["areas"]] == ["not_found", "found"]
    assert r["surfaces"] == ["cobot", "cobot"]     # back on the CoBot after every area
    first, second = r["areas"]
    assert first["drive_s"] > 0 and first["flight_s"] > first["search_s"] > 0
    # LoopString returns RUNNING after a child's SUCCESS: the next area starts on the next tick.
    assert second["start_s"] - first["end_s"] == pytest.approx(1 / 30, abs=1e-6)
    assert first["battery_end_pct"] < first["battery_start_pct"]
    assert second["start_s"] < r["located_s"] < second["end_s"]


def test_a_target_in_no_area_ends_not_found_only_after_every_area_was_covered(flown):
    r = flown[("nowhere", 0)]
    assert r["status"] == "not_found" and r["exit"] == 1, r["reason"]
    assert r["found_in"] is None and r["true_area"] is None
    assert [(v["area"], v["outcome"]) for v in r["areas"]] == [("room_a", "not_found"), ("room_b", "not_found")]
    assert r["surfaces"] == ["cobot", "cobot"] and r["landed_on_cobot"]
    for area in AREAS:
        c = r["coverage"][area]
        assert c["searched"] and c["seen_pct"] >= 98.0 and c["short_because"] is None
        assert c["truth_pct"] >= 98.0, c                 # the truth agrees with the drone's estimate
        assert c["flights"] == 1
        # The whole flight (out, two rows, straight home, centring on the pad) in a 1 m room
        # whose rows alone are the bound: 1.6x measured, not the room flown twice.
        assert c["flown_m"] < 1.8 * c["bound_m"], c
    assert all(v["coverage_pct"] >= 98.0 for v in r["areas"])


@pytest.mark.parametrize("place, room", [("corner", "room_a"), ("door", "room_b"), ("far", "room_b")])
def test_a_target_in_a_hard_place_is_found(flown, place, room):
    r = flown[(place, 0)]
    assert r["status"] == "succeeded", r["reason"]
    assert r["found_in"] == r["true_area"] == room and r["error"] < 0.10
    assert set(r["surfaces"]) == {"cobot"}


def test_a_search_the_time_limit_cuts_short_returns_to_the_cobot_and_says_what_is_left(flown):
    r = flown[("short", 0)]
    assert r["time_limit_s"] == pytest.approx(60.0)   # an explicit limit is kept, however short
    assert r["status"] == "incomplete" and r["exit"] == 1
    assert r["landed_on_cobot"] and r["surfaces"] and set(r["surfaces"]) == {"cobot"}
    assert "mission time nearly up: search halted, returning to the CoBot" in r["events"]
    left = [c for c in r["coverage"].values() if not c["searched"]]
    assert left and all(c["short_because"] in ("time limit", "not visited (time limit)") for c in left)
    assert "not fully searched" in r["reason"] and left[0]["area"] in r["reason"]


def test_areas_given_on_the_command_line_are_the_only_ones_searched(flown):
    r = flown[("only_b", 0)]
    assert r["status"] == "succeeded" and [v["area"] for v in r["areas"]] == ["room_b"]
    assert list(r["coverage"]) == ["room_b"]


def test_the_bundled_search_takes_every_area_of_the_world_in_route_order(flown):
    r = flown[("every", 3)]
    assert r["status"] == "succeeded" and r["found_in"] == "room_b"
    assert [v["area"] for v in r["areas"]] == ["room_a", "room_b"]     # nearest to the dock first
    assert r["time_limit_s"] >= 300.0                 # the config's limit, or the plan's need when longer


def test_a_drained_battery_sends_the_cobot_to_the_dock_and_the_search_resumes(flown):
    r = flown[("drain", 0)]
    assert r["status"] == "succeeded", r["events"][-5:]
    assert r["found_in"] == "room_b"
    areas = [(v["area"], v["outcome"]) for v in r["areas"]]
    assert areas[0] == ("room_a", "interrupted")             # cut short by the low battery
    assert areas[1][0] == "room_a" and r["areas"][1]["charge_s"] > 0   # charged, then room_a again
    assert areas[-1] == ("room_b", "found")
    assert r["areas"][1]["battery_end_pct"] > 80
    assert any("cleared @battery_low" in e for e in r["events"])
    assert all(s == "cobot" for s in r["surfaces"])


def test_an_object_search_log_replays_identically(tmp_path):
    from mission.recording import record_mission
    from mission.testing import assert_replays

    path = tmp_path / "object_search.mcap"
    result = record_mission(sim_mission(object_search(AREAS), _world(TARGET_IN_B), seed=2), path)
    assert result.status == "succeeded" and result.found_in == "room_b"
    report = assert_replays(path)
    assert report.ticks == result.ticks
    from mcap.reader import make_reader
    with path.open("rb") as f:
        reader = make_reader(f)
        located = [(c.topic, m.log_time) for _, c, m in reader.iter_messages(topics=["/map/located"])]
    with path.open("rb") as f:
        frames = [m.data for _, c, m in make_reader(f).iter_messages(topics=["/tf"]) if b"located/target" in m.data]
    assert len(located) == 1 and len(frames) == 1                 # written once, when it was located
    assert located[0][1] == pytest.approx(result.target_located_s * 1e9, abs=1e6)


# Pieces ------------------------------------------------------------------------------------

def test_the_map_anchor_composes_the_cobot_pose_with_the_odometry():
    # Facing north (theta 90 deg): 1 m forward is +y, 0.5 m left is -x.
    anchor = MapAnchor(10.0, 5.0, math.pi / 2, (0.2, 0.1))
    x, y = anchor.to_map((1.2, 0.6))
    assert (x, y) == pytest.approx((9.5, 6.0))
    assert anchor.to_map((0.2, 0.1)) == pytest.approx((10.0, 5.0))


def test_world_areas_parse_and_name_the_area_of_a_point():
    world = _world(TARGET_IN_B)
    assert [a.name for a in world.areas] == ["room_a", "room_b"]
    assert world.area_at(6.0, 3.8) == "room_b" and world.area_at(1.0, 4.5) is None
    building = resolve_world("building")
    assert [a.name for a in building.areas] == ["copy_room", "kitchen", "lab", "office", "storage"]
    target = building.marker("target")
    assert building.area_at(target.x, target.y) == "lab"
    # The areas are the rooms (the floor regions drawn for them), not pattern footprints.
    rooms = {(r.min_xy, r.max_xy) for r in building.floor.regions}
    assert all((a.min_xy, a.max_xy) in rooms for a in building.areas)
    empty = resolve_world("building_no_target").marker("target")
    assert resolve_world("building_no_target").area_at(empty.x, empty.y) is None


@pytest.mark.parametrize("areas, message", [
    ([{"name": "a", "place": "nowhere", "min": [0, 0], "max": [1, 1]}], "areas[0].place: unknown place 'nowhere'"),
    ([{"name": "room_a", "min": [2, 2], "max": [1, 3]}], "areas[0]: expected min < max"),
    ([{"name": "room_a", "min": [2.5, 2.4], "max": [3.5, 4.6]}, {"name": "room_a", "min": [2.5, 2.4], "max": [3.5, 4.6]}],
     "areas[1].name: area 'room_a' is defined twice"),
    ([{"name": "room_a", "min": [2.5, 2.4], "max": [3.5, 4.6]},
      {"name": "room_b", "place": "room_a", "min": [3.0, 2.4], "max": [4.5, 4.6]}],
     "areas[1].min: area 'room_b' overlaps areas[0] ('room_a') by 1.10 m^2"),
    ([{"name": "room_a", "min": [2.5, 2.4], "max": [3.5, 4.6], "keep_out": [{"min": [2.4, 2.3], "max": [3.6, 4.7]}]}],
     "areas[0].keep_out: the keep-out parts cover the whole of area 'room_a'"),
    ([{"name": "room_a", "min": [6.5, 2.4], "max": [7.5, 4.6]}],
     "areas[0].place: the CoBot's stop 'room_a' at (3, 2.6) is 3.50 m from area 'room_a'"),
    ([{"name": "room_a", "place": "hall_a", "min": [2.5, 2.4], "max": [3.5, 4.6]}],
     "areas[0].place: the CoBot's stop 'hall_a' has no heading_deg"),
    ([{"name": "room_a", "polygon": [[2.5, 2.4], [3.5, 4.6], [3.5, 2.4], [2.5, 4.6]]}],
     "areas[0].polygon: the polygon crosses itself"),
    ([{"name": "room_a", "polygon": [[2.5, 2.4], [3.5, 2.4], [9.5, 4.6]]}],
     "areas[0].polygon[2]: vertex (9.5, 4.6) is off the floor"),
    ([{"name": "room_a", "min": [2.5, 2.4], "max": [3.5, 4.6], "polygon": [[2.5, 2.4], [3.5, 2.4], [3, 4]]}],
     "areas[0].polygon: give the area either min and max (a rectangle) or polygon, not both"),
])
def test_bad_areas_are_one_sentence(areas, message):
    with pytest.raises(ConfigError) as info:
        make_world(**{**TWO_ROOMS, "areas": areas})
    assert message in str(info.value) and "test.yaml" in str(info.value)


def test_a_stop_the_cobot_cannot_reach_is_refused():
    corridors = [c for c in TWO_ROOMS["corridors"] if c != ["hall_b", "room_b"]]
    with pytest.raises(ConfigError, match=r"areas\[1\]\.place: the CoBot cannot reach stop 'room_b' of area "
                                          r"'room_b': no corridor path from its start 'dock'"):
        make_world(**{**TWO_ROOMS, "corridors": corridors})


def _observation(battery: float, state: FlightState = FlightState.LANDED) -> Observation:
    return Observation(None, 0, NavData(altitude_m=0.0, battery_pct=battery, state=state))


def test_the_supervisor_lowers_the_battery_flag_once_the_landed_drone_is_charged():
    events = []
    supervisor = SafetySupervisor(None, SafetyLimits(), lambda: 0, lambda *a: events.append(a))
    supervisor.review(_observation(15.0, FlightState.FLYING), *_hover())
    assert supervisor.battery_low
    supervisor.review(_observation(25.0), *_hover())          # landed but not charged enough
    assert supervisor.battery_low
    supervisor.review(_observation(31.0), *_hover())
    assert not supervisor.battery_low and "cleared @battery_low" in events[-1][2]


def _hover():
    from control import VelocityCommand
    from robots.interfaces import LinkStatus
    return VelocityCommand.hover(), "test", None, LinkStatus()


def test_the_sim_drone_charges_at_the_profile_rate_only_when_landed():
    from robots.profiles import load_profile
    mission = sim_mission(object_search(AREAS), _world(TARGET_IN_B), seed=0)
    drone = mission.sim.drone
    drone.battery_pct = 40.0
    assert drone.charge(True)
    mission.sim.run_for(5.0)
    rate = load_profile("ardrone2").battery.charge_rate_pct_per_s
    assert drone.battery_pct == pytest.approx(40.0 + 5.0 * rate, abs=0.05)
    drone.charge(False)
    mission.sim.run_for(1.0)
    assert drone.battery_pct < 40.0 + 5.0 * rate


def test_the_battery_estimate_grows_with_the_area():
    from behaviours import BatteryCovers
    mission = sim_mission(object_search(AREAS), _world(TARGET_IN_B), seed=0)
    small = BatteryCovers(pattern="lawnmower", width=0.0, length=1.0, spacing=0.8)
    large = BatteryCovers(pattern="lawnmower", width=1.6, length=3.0, spacing=0.8)
    for leaf in (small, large):
        leaf.setup(context=mission.context, now_ns=lambda: 0)
    # 30 s allowance + twice the legs at 0.23 m/s (100 px), over the 720 s battery
    assert small.needed_pct() == pytest.approx(100 * (30 + 2 * 1.0 / 0.2313) / 720, rel=0.01)
    assert large.needed_pct() > 3 * small.needed_pct()


def test_the_sweep_counts_an_area_searched_twice_only_after_a_charge():
    visit = lambda area, outcome="not_found", charge=0.0: {"area": area, "outcome": outcome, "charge_s": charge}
    assert repeats_without_charge([visit("a"), visit("b")]) == 0
    assert repeats_without_charge([visit("a", "interrupted"), visit("a", charge=30.0), visit("b")]) == 0
    assert repeats_without_charge([visit("a"), visit("a")]) == 1

    class Result:
        status, areas = "succeeded", [visit("a"), visit("b", "found")]
    row = {"true_area": "b", "found_in": "b", "landings": 2, "landings_on_cobot": 2, "areas_visited": 2,
           "areas_total": 5}
    assert trial_success(Result, row)
    assert not trial_success(Result, {**row, "landings_on_cobot": 1})
    assert not trial_success(Result, {**row, "found_in": "a"})


@pytest.mark.parametrize("change, message", [
    (('goal="{stop}"', 'goal="attic"'),
     "places: the tree drives the CoBot to 'attic', which world 'building' does not have"),
    (('overlap="0.1"', 'overlap="wide"'),
     "PlanCoverage 'PlanFlight': port 'overlap' expects a number, got 'wide'"),
    (('<SearchAreas name="AreasToSearch"', '<SearchAreas name="AreasToSearch" only="copy_room;hall_lab"'),
     "areas: the tree searches area 'hall_lab', which world 'building' does not have"),
])
def test_a_bad_area_in_the_loop_or_its_pattern_is_refused_when_the_tree_loads(tmp_path, capsys, change, message):
    from mission.cli import main
    from mission.missions import tree_path
    bad = tmp_path / "bad.xml"
    text = tree_path("object_search").read_text()
    assert change[0] in text
    bad.write_text(text.replace(*change))
    assert main(["run", str(bad), "--world", "building", "--no-log", "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err


def test_the_area_loop_is_one_subtree_over_a_loopstring():
    from mission.bt import LoopString, SubTree
    root = object_search(AREAS)
    loops = [n for n in root.iterate() if isinstance(n, LoopString)]
    assert len(loops) == 1 and loops[0].raw_port("queue") == "{areas}"
    assert len([n for n in root.iterate() if isinstance(n, SubTree)]) == 1


def test_a_pad_out_of_view_after_take_off_is_looked_for_before_the_flight_is_anchored():
    # A drifting climb is what takes the pad out of view; a 0.8 m leg to the right stands
    # in for it. Anchoring on the CoBot's pose would put the flight 0.8 m off the map.
    from behaviours import FlyLeg, Land, TakeOff
    from mission.bt import Sequence
    from mission.builders import anchor_on_pad
    tree = Sequence([TakeOff(altitude=1.0), FlyLeg(direction="right", distance=0.8), anchor_on_pad(), Land()])
    mission = sim_mission(tree, _world(TARGET_IN_B), seed=0)
    at_anchor = []
    mission.runner.observers.append(
        lambda tick: at_anchor.append((tick.truth.drone.x, tick.truth.drone.y, tick.context.odometry_position))
        if tick.context.map_anchor is not None and not at_anchor else None)
    result = mission.run()
    texts = [e["text"] for e in result.events]
    assert "pad not in view after take-off" in texts
    assert not any("anchored on the CoBot's pose" in t for t in texts)
    x, y, odometry = at_anchor[0]
    assert math.dist(mission.context.map_anchor.to_map(odometry), (x, y)) < 0.10


def test_later_flights_take_their_map_heading_from_the_drones_yaw_not_the_cobots():
    """The drone lands on the deck at whatever heading it flew (a yaw loop on a biased gyro
    turns the airframe a little every flight), so from the second anchor on the map heading
    is the drone's yaw turned by the first anchor's pairing; heading="cobot" keeps the
    CoBot's."""
    from behaviours import AnchorOnPad, MissionContext
    from behaviours.base import reset_blackboard, set_entry
    from robots.interfaces import CoBotState, CoBotStatus, Pose2D
    clock = [0]

    def anchor(context, yaw, cobot_theta, **ports):
        reset_blackboard()
        context.takeoff_yaw_rad, context.heading_rad, context.odometry_position = yaw, 0.0, (0.0, 0.0)
        set_entry("/observation", Observation(None, 0, NavData(1.0, 90.0, FlightState.FLYING, None,
                                                              None if yaw is None else (0.0, 0.0, yaw))))
        set_entry("/cobot_status", CoBotStatus(place="lab", pose=Pose2D(10.0, 5.0, cobot_theta), state=CoBotState.IDLE))
        leaf = AnchorOnPad(unseen="cobot_pose", **ports)
        leaf.setup(context=context, now_ns=lambda: clock[0])
        leaf.tick_once()
        clock[0] += 2_000_000_000               # past the second the pad is looked for
        leaf.tick_once()
        return context.map_anchor.theta

    context = MissionContext(drone=None, cobot=None, vision=None, speed=SPEED, camera=CAMERA)
    assert anchor(context, 0.3, 0.0) == pytest.approx(0.0)          # the first: the CoBot's, paired
    # The CoBot turned by 1.0 rad, the drone's yaw by 0.2: it now sits 0.8 rad off the deck's heading.
    assert anchor(context, 0.5, 1.0) == pytest.approx(0.2)
    assert any("sits -45.8 deg off the CoBot's heading" in e.text for e in context.events)
    assert anchor(context, 0.5, 1.0, heading="cobot") == pytest.approx(1.0)
    bare = MissionContext(drone=None, cobot=None, vision=None, speed=SPEED, camera=CAMERA)
    assert anchor(bare, None, 1.0) == pytest.approx(1.0)             # no yaw: the CoBot's
    with pytest.raises(PortError, match="port 'heading' expects yaw or cobot, got 'compass'"):
        AnchorOnPad(heading="compass")


def test_closing_the_loop_on_the_pad_moves_the_target_back_by_its_share_of_the_drift():
    from behaviours import CloseLoopOnPad, Location, MissionContext
    from behaviours.base import reset_blackboard, set_entry
    from robots.interfaces import CoBotState, CoBotStatus, Pose2D
    reset_blackboard()
    context = MissionContext(drone=None, cobot=None, vision=None, speed=SPEED, camera=CAMERA)
    # Anchored at the CoBot (10, 5) facing east; back over the pad the odometry says the drone
    # is 0.2 m east and 0.1 m north of it: that is the flight's drift, 8 m of path flown.
    context.map_anchor = MapAnchor(10.0, 5.0, 0.0, (0.0, 0.0))
    context.odometry_position = (0.2, 0.1)
    context.odometry_path_m = 8.0
    context.located["target"] = Location("target", "lab", 12.0, 7.0, 100, path_m=2.0)
    set_entry("/cobot_status", CoBotStatus(place="lab", pose=Pose2D(10.0, 5.0, 0.0), state=CoBotState.IDLE))
    leaf = CloseLoopOnPad()
    leaf.setup(context=context, now_ns=lambda: 200)
    leaf.tick_once()
    fixed = context.located["target"]
    # Located a quarter of the way along: a quarter of the drift comes off.
    assert (fixed.x, fixed.y) == pytest.approx((12.0 - 0.05, 7.0 - 0.025))
    assert fixed.corrected_m == pytest.approx(math.hypot(0.05, 0.025))
    leaf.tick_once()                       # once per location: a second pass changes nothing
    assert context.located["target"] == fixed
