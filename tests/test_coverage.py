"""The search that covers (issue 25), piece by piece: the boustrophedon planner, the seen
grid, the true footprint, the map checks that refuse a building before any flight, the
area order and `cosearch plan`. The flown missions are in test_object_search.py."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tests.platform_constants import CAMERA as CAM, SPEED
from behaviours.context import MapArea, MapStop
from behaviours.coverage import parse_points, route_order, split_names
from control.coverage import Footprint, PlanError, flight_length, narrowest_width, plan_coverage, split_flights
from perception.coverage import SeenGrid, footprint_on_map
from robots.sim.camera import CameraPose, floor_footprint

FOOTPRINT = Footprint.of_camera(CAM.width, CAM.height, CAM.fx, CAM.fy, CAM.cx, CAM.cy, 1.0, 0.2)
ROOM = [(11.8, 5.6), (15.6, 5.6), (15.6, 10.6), (11.8, 10.6)]        # the building's lab
STOP, NORTH = (12.5, 5.8), math.pi / 2


def fly(plan, grid: SeenGrid, footprint: Footprint = FOOTPRINT, step_m: float = 0.01) -> SeenGrid:
    """Sweep the footprint along the plan's path (heading fixed, as the drone flies it)."""
    corners = footprint.corners()
    for a, b in zip(plan.path, plan.path[1:]):
        n = max(1, int(math.dist(a, b) / step_m))
        for k in range(n + 1):
            x, y = a[0] + (b[0] - a[0]) * k / n, a[1] + (b[1] - a[1]) * k / n
            grid.mark(footprint_on_map(corners, x, y, plan.heading_rad))
    return grid


# The footprint --------------------------------------------------------------------------

def test_the_footprint_comes_from_the_intrinsics_and_the_altitude():
    # 640 px across at fx 700.49 sees 0.914 m at 1 m; a 0.2 m object is seen whole over 0.2 m less.
    assert FOOTPRINT.width_m == pytest.approx(640 / 700.49 - 0.2, abs=1e-9)
    assert FOOTPRINT.length_m == pytest.approx(360 / 701.65 - 0.2, abs=1e-9)
    # The principal point lies below the image centre: the footprint reaches farther forward.
    assert FOOTPRINT.forward_max > -FOOTPRINT.forward_min
    double = Footprint.of_camera(CAM.width, CAM.height, CAM.fx, CAM.fy, CAM.cx, CAM.cy, 2.0, 0.0)
    assert double.width_m == pytest.approx(2 * 640 / 700.49)


def test_the_true_footprint_of_a_level_camera_is_the_planners_footprint():
    quad = floor_footprint(CAM, CameraPose(10.0, 5.0, 1.0, yaw=NORTH), 0.1)
    expected = footprint_on_map(FOOTPRINT.corners(), 10.0, 5.0, NORTH)
    assert sorted(map(tuple, np.round(quad, 9))) == sorted(map(tuple, np.round(expected, 9)))
    # Tilted nose down, the bottom camera looks back: the footprint moves behind the drone.
    tilted = floor_footprint(CAM, CameraPose(10.0, 5.0, 1.0, yaw=0.0, pitch=0.1), 0.1)
    assert tilted[:, 0].mean() < 10.0 + FOOTPRINT.forward_min + FOOTPRINT.length_m / 2 - 0.05
    assert floor_footprint(CAM, CameraPose(10.0, 5.0, 0.0), 0.1) is None


# The planner ----------------------------------------------------------------------------

def test_the_plan_covers_the_whole_room_within_its_walls_and_near_the_lower_bound():
    plan = plan_coverage(ROOM, STOP, NORTH, FOOTPRINT, overlap=0.1)
    grid = fly(plan, SeenGrid.over(ROOM))
    assert grid.fraction() == 1.0
    assert plan.free_area_m2 == pytest.approx(19.0)
    assert plan.search_length_m <= 1.3 * plan.lower_bound_m          # the efficiency target
    for row in plan.rows:       # no leg leaves the room
        for x, y in (row.start, row.end):
            assert 11.8 < x < 15.6 and 5.6 < y < 10.6
    assert plan.path[0] == plan.path[-1] == STOP
    # Rows alternate direction (boustrophedon); six rows end back at the door wall, so the
    # way back is along it, not across the room.
    ups = [row.end[1] > row.start[1] for row in plan.rows]
    assert all(a != b for a, b in zip(ups, ups[1:]))
    assert len(plan.rows) == 6 and plan.rows[-1].end[1] < 6.0
    assert plan.length_m - plan.search_length_m < 5.0


def test_overlap_adds_rows_and_never_loses_floor():
    lean = plan_coverage(ROOM, STOP, NORTH, FOOTPRINT, overlap=0.0)
    safe = plan_coverage(ROOM, STOP, NORTH, FOOTPRINT, overlap=0.4)
    assert len(safe.rows) > len(lean.rows)
    assert fly(lean, SeenGrid.over(ROOM)).fraction() == 1.0


def test_a_keep_out_is_not_counted_and_a_polygon_room_is_covered():
    table = [(13.0, 7.0), (14.5, 7.0), (14.5, 8.0), (13.0, 8.0)]
    plan = plan_coverage(ROOM, STOP, NORTH, FOOTPRINT, keep_outs=[table])
    assert plan.free_area_m2 == pytest.approx(19.0 - 1.5)
    grid = fly(plan, SeenGrid.over(ROOM, [table]))
    assert grid.fraction() == 1.0 and grid.free_cells == pytest.approx((19.0 - 1.5) / 0.05 ** 2, rel=0.01)
    ell = [(0.0, 0.0), (4.0, 0.0), (4.0, 1.5), (1.5, 1.5), (1.5, 4.0), (0.0, 4.0)]
    plan = plan_coverage(ell, (2.0, 0.2), NORTH, FOOTPRINT)
    assert fly(plan, SeenGrid.over(ell)).fraction() == 1.0
    # The rows over the short arm stop at its wall: no row runs up into the missing corner.
    for row in plan.rows:
        for x, y in (row.start, row.end):
            assert not (x > 1.5 + 0.4 and y > 1.5 + 0.05)


def test_a_room_no_wider_than_the_sweep_is_one_row_down_its_middle_and_nothing_free_is_refused():
    corridor = [(0.0, 0.0), (0.6, 0.0), (0.6, 3.0), (0.0, 3.0)]
    plan = plan_coverage(corridor, (0.3, 0.1), NORTH, FOOTPRINT)
    assert len(plan.rows) == 1 and plan.rows[0].start[0] == pytest.approx(0.3)
    with pytest.raises(PlanError, match="keep-out parts cover the whole area"):
        plan_coverage(corridor, (0.3, 0.1), NORTH, FOOTPRINT, keep_outs=[corridor])
    assert narrowest_width(corridor) == pytest.approx(0.6)


def test_flights_split_by_budget_out_and_back():
    plan = plan_coverage(ROOM, STOP, NORTH, FOOTPRINT)
    flights = split_flights(plan, 15.0)
    assert len(flights) > 1 and [r for f in flights for r in f] == list(plan.rows)
    assert all(flight_length(plan.stop, f) <= 15.0 for f in flights if len(f) > 1)
    assert split_flights(plan, 1e6) == [plan.rows]


# The seen grid --------------------------------------------------------------------------

def test_the_grid_counts_a_footprint_cell_by_cell_and_is_the_same_on_every_run():
    grid = SeenGrid.over([(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (0.0, 1.0)], cell_m=0.1)
    assert grid.free_cells == 200 and grid.fraction() == 0.0
    grid.mark(np.array([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]))
    assert grid.fraction() == pytest.approx(0.5, abs=0.05)
    again = SeenGrid.over([(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (0.0, 1.0)], cell_m=0.1)
    again.mark(np.array([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]))
    assert np.array_equal(grid.seen, again.seen)
    grid.mark(np.array([(5.0, 5.0), (6.0, 5.0), (6.0, 6.0), (5.0, 6.0)]))    # elsewhere: nothing
    assert np.array_equal(grid.seen, again.seen)
    assert len(grid.unseen_cells()) == 200 - int(grid.seen.sum())


# The areas' order and the ports ---------------------------------------------------------

def test_areas_are_visited_nearest_first_from_the_cobot():
    def area(name, x):
        return MapArea(name, (x, 0.0), 0.0, (x, 0.0), (x + 1, 1.0), stops=(MapStop(name, (x, 0.0), 0.0),))
    far, near, middle = area("far", 9.0), area("near", 1.0), area("middle", 5.0)
    assert [a.name for a in route_order([far, near, middle], (0.0, 0.0))] == ["near", "middle", "far"]
    assert [a.name for a in route_order([far, near, middle], (10.0, 0.0))] == ["far", "middle", "near"]
    assert split_names("lab, kitchen;;office") == ["lab", "kitchen", "office"]
    assert parse_points("1,2; 3.5,-4") == [(1.0, 2.0), (3.5, -4.0)]
    with pytest.raises(ValueError, match="expected 'x,y' pairs"):
        parse_points("1,2; 3")


# Bad maps and the CLI -------------------------------------------------------------------

def test_an_area_narrower_than_the_footprint_is_refused_before_anything_flies(tmp_path, capsys):
    from mission.cli import main
    from tests.test_object_search import TARGET_IN_B, TWO_ROOMS
    import yaml
    world = {**TWO_ROOMS, "name": "narrow", "markers": TARGET_IN_B,
             "areas": [{"name": "room_a", "min": [2.7, 2.4], "max": [3.3, 4.6]},
                       {"name": "room_b", "min": [5.5, 2.4], "max": [6.5, 4.6]}]}
    path = tmp_path / "narrow.yaml"
    path.write_text(yaml.safe_dump(world))
    assert main(["run", "object_search", "--world", str(path), "--no-log", "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"cosearch: {path}: areas[0]: area 'room_a' is 0.60 m across at its narrowest, narrower than "
                   "the camera's 0.71 m footprint at 1 m (join it to a neighbouring area or search it higher)")
    assert not (tmp_path / "run").exists()


def test_an_unknown_area_on_the_command_line_is_one_sentence(tmp_path, capsys):
    from mission.cli import main
    assert main(["run", "object_search", "--world", "building", "--areas", "lab,attic", "--no-log",
                 "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert "--areas: world 'building' has no area 'attic'" in err and len(err.splitlines()) == 1


def test_cosearch_plan_draws_and_tabulates_every_area(tmp_path, capsys):
    from mission.cli import main
    out = tmp_path / "plan.png"
    assert main(["plan", "building", "--out", str(out), "--json"]) == 0
    plan = json.loads(capsys.readouterr().out)
    assert out.stat().st_size > 20_000
    assert [a["area"] for a in plan["areas"]] == ["copy_room", "kitchen", "lab", "office", "storage"]
    for a in plan["areas"]:
        assert a["rows"] >= 2 and a["flights"] == 1 and a["search_m"] >= a["lower_bound_m"]
    lab = next(a for a in plan["areas"] if a["area"] == "lab")
    assert lab["ratio"] <= 1.3 and lab["free_m2"] == pytest.approx(19.0)
    assert plan["planned_mission_s"] > 300       # the default time limit object_search gets
    assert main(["plan", "office", "--out", str(out)]) == 2
    assert "has no areas to search" in capsys.readouterr().err


# Random buildings and targets (cosearch sweep --random-target / --random-building) --------

def test_a_random_building_is_a_valid_world_of_three_to_five_rooms_with_stops_on_the_door_wall():
    from mission.random_search import ROOM_SIZE_M, random_building
    sizes = set()
    for seed in range(12):
        world = random_building(seed)
        assert 3 <= len(world.areas) <= 5
        sizes.add(len(world.areas))
        for area in world.areas:
            w, d = area.max_xy[0] - area.min_xy[0], area.max_xy[1] - area.min_xy[1]
            assert ROOM_SIZE_M[0] - 1e-9 <= w <= ROOM_SIZE_M[1] + 1e-9 and ROOM_SIZE_M[0] - 1e-9 <= d <= ROOM_SIZE_M[1] + 1e-9
            stop = world.places[area.place]
            assert area.contains(stop.x, stop.y) and area.min_xy[0] < stop.x < area.max_xy[0]
    assert sizes == {3, 4, 5}
    assert random_building(7) == random_building(7)


def test_a_random_target_lies_whole_on_a_random_areas_free_floor():
    from mission.random_search import place_target
    from mission.worlds import resolve_world
    building = resolve_world("building")
    areas = set()
    for seed in range(40):
        world = place_target(building, seed)
        target = world.marker("target")
        area = world.area_at(target.x, target.y)
        assert area is not None
        areas.add(area)
        kitchen = next(a for a in building.areas if a.name == "kitchen")
        (kx0, ky0), (kx1, ky1) = kitchen.keep_outs[0][0], kitchen.keep_outs[0][2]
        assert not (kx0 - 0.1 < target.x < kx1 + 0.1 and ky0 - 0.1 < target.y < ky1 + 0.1)  # not under the counter
    assert areas == {a.name for a in building.areas}
    assert place_target(building, 3).marker("target") == place_target(building, 3).marker("target")


def test_random_targets_are_refused_for_other_tasks():
    from mission.sweep import SweepError, SweepSpec, validate
    with pytest.raises(SweepError, match="--random-target and --random-building are for --task object-search"):
        validate(SweepSpec("forward-return", random_target=True))
    with pytest.raises(SweepError, match="drop --world"):
        validate(SweepSpec("object-search", random_building=True, world="building"))


def test_a_room_one_battery_cannot_fly_is_split_into_flights_back_to_the_cobot():
    from behaviours.coverage import battery_flights, flight_seconds
    plan = plan_coverage(ROOM, STOP, NORTH, FOOTPRINT)
    speed = 0.347                         # m/s at the 150 px offset (AR.Drone 2.0)
    assert len(battery_flights(plan, plan.rows, 720.0, 20.0, speed)) == 1      # the AR.Drone's 12 min
    flights = battery_flights(plan, plan.rows, 200.0, 20.0, speed)              # a 200 s pack
    assert len(flights) >= 2 and sum(len(f) for f in flights) == len(plan.rows)
    usable = 200.0 * 0.8
    assert all(flight_seconds(plan.stop, f, speed) <= usable for f in flights if len(f) > 1)


def test_a_random_target_never_lies_under_the_parked_cobot():
    import math as m
    from mission.random_search import place_target
    from mission.worlds import resolve_world
    building = resolve_world("building")
    reach = building.cobot.deck_diameter_m / 2 + 0.1
    # 31719822 put it 13 cm from the storage stop before the rule (a sweep's one failure).
    for seed in [31719822, *range(60)]:
        world = place_target(building, seed)
        t = world.marker("target")
        area = next(a for a in world.areas if a.contains(t.x, t.y))
        stop = world.places[area.place]
        assert m.dist((t.x, t.y), (stop.x, stop.y)) >= reach - 1e-9


def test_the_coverage_table_row_counts_misses_and_names_what_the_report_said(tmp_path):
    from mission.coverage_report import row
    (tmp_path / "summary.json").write_text(json.dumps({
        "task": "object-search", "world": "building", "sweep_seed": 0,
        "object_search": {"flights_landed_on_cobot": "9/9"}}))
    trial = {"true_area": "lab", "found_in": "lab", "map_error_m": 0.05, "time_to_find_s": 100.0,
             "searched_truth_min_pct": 99.5, "searched_path_ratio_max": 1.8, "status": "succeeded", "seed": 1}
    miss = {**trial, "found_in": None, "seed": 7, "status": "incomplete", "areas_short": "lab:battery",
            "map_error_m": None}
    (tmp_path / "trials.jsonl").write_text("\n".join(json.dumps(t) for t in (trial, trial, miss)) + "\n")
    cells = [c.strip() for c in row(tmp_path).strip("|").split("|")]
    assert cells[1] == "3" and cells[2] == "**2/3** (1 missed: seed 7: incomplete, lab:battery)"
    assert cells[3] == "5.0 / 5.0 / 5.0" and cells[5] == "9/9" and cells[6] == "99.50 %"


def test_a_target_seen_from_the_next_room_is_reported_in_the_room_it_lies_in():
    # Random building seed 3631545258: the target lay 0.1 m inside room3's wall, seen while
    # room1 was searched (the simulator has no walls); the map put it 8.8 cm off, in room3.
    from behaviours import LocateMarker, MissionContext
    from behaviours.base import reset_blackboard, set_entry
    from behaviours.context import MapAnchor
    from robots.interfaces import FlightState, NavData, Observation
    room1 = MapArea("room1", (1.0, 0.5), NORTH, (0.0, 0.0), (2.0, 2.0))
    room3 = MapArea("room3", (3.0, 0.5), NORTH, (2.2, 0.0), (4.0, 2.0))
    context = MissionContext(drone=None, cobot=None, vision=None, camera=CAM, speed=SPEED,
                             map_areas={"room1": room1, "room3": room3})
    context.map_anchor = MapAnchor(1.0, 0.5, NORTH, (0.0, 0.0))
    context.odometry_position = (1.0, -1.3)         # 1 m north, 1.3 m east of the stop: x 2.3, in room3

    class Found:
        u, v = CAM.cx, CAM.cy                       # straight below
    reset_blackboard()
    set_entry("/observation", Observation(np.zeros((360, 640, 3), np.uint8), 0,
                                          NavData(altitude_m=1.0, battery_pct=90.0, state=FlightState.FLYING)))
    leaf = LocateMarker(marker="target", area="room1")
    leaf.setup(context=context, now_ns=lambda: 0)
    leaf.detect = lambda marker: Found()
    leaf.tick_once()
    located = context.located["target"]
    assert (located.x, located.y) == pytest.approx((2.3, 1.5)) and located.area == "room3"
