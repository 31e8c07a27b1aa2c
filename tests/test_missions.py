"""Whole missions in the simulator, over 20 seeds each at nominal noise (issue 4).

Every bundled tree whose pattern covers the target succeeds: found, returned and landed on
the CoBot near the pad centre. These run on both cores; they are the slowest tests."""

from __future__ import annotations

import statistics
from pathlib import Path

import pytest

from mission.home_centring import Flight, longest_home_centring, nearest_rank, table_row
from tests.missionpool import run_seeds, summary

DATA = Path(__file__).parent / "data"
# The firmware lands blind from where CentreOnMarker ends its descent toward 0.45 m (the
# highest altitude where the 0.30 m pad overfills the frame), centred on the pad to 30 px
# for 15 frames with the arrival brake (mission.builders). Measured over seeds 0-19 at
# a501798 (docs/results/home_centring.md), all 20/20: cobot_search, square_search and
# lawnmower_search (their first leg finds the target: the same flight) median 1.1 cm, max
# 2.6 cm; expanding_square_search median 1.7 cm, max 3.5 cm. (Without the brake and the
# scaled hover radius: 2.9 / 5.0 and 2.8 / 5.9 cm; holding 1.0 m to 12 px, 8 frames: median
# 3.4 cm, max 6.6 cm.) Bounded at about 1.5x.
PAD_MEDIAN_M = 0.026
PAD_MAX_M = 0.053


# Centring on home (result.json's centring_s, per marker: each CentreOnMarker that centred,
# from its start to its hold), at the 95th percentile over the 20 seeds of each flight's
# longest (issue 30: low over the pad lawnmower_repeat.xml hunted for 31-46 s). A flight
# that never centred on home counts as endless. Measured over seeds 0-19 at a501798 (the
# arrival brake and the descent's scaled hover radius): cobot_search, square_search and
# lawnmower_search p95 4.8 s, max 4.8 s; expanding_square_search p95 4.9 s, max 5.2 s;
# forward_return_land, which comes home at up to 1.4 m/s, p95 8.5 s, max 9.3 s (14.9 / 15.1 s
# before, its arrival coasting past the pad). (Holding 1.0 m to 12 px, the paper's P law
# circled the pad: cobot_search p95 12.0 s.) Bound: the 10 s.
HOME_CENTRING_P95_S = 10.0


def home_centring_p95(rows: list[dict]) -> float:
    """The 95th percentile (nearest rank) over the flights of each flight's longest
    centring on home."""
    return nearest_rank([longest_home_centring(r) for r in rows], 0.95)


def check_home_centring(rows: list[dict], p95_s: float = HOME_CENTRING_P95_S) -> None:
    p95 = home_centring_p95(rows)
    assert p95 <= p95_s, (f"centring on home p95 {p95:.2f} s > {p95_s} s: "
                          + "; ".join(f"seed {r['seed']}: {r['centring_s'].get('home')}" for r in rows))


def check_committed_centring_row(tree: str, world: str, rows: list[dict]) -> None:
    """docs/results/home_centring.md's row for the tree is what today's code flies: the same
    seeds give the same flights on every machine, so RESULTS cannot drift from the code."""
    table = (Path(__file__).resolve().parent.parent / "docs" / "results" / "home_centring.md").read_text()
    [committed] = [line for line in table.splitlines() if line.startswith(f"| `{tree}` |")]
    assert table_row(Flight(tree, world), rows) == committed, (
        f"re-fly the table's row: python -m mission.home_centring --seeds 20 --only {tree} "
        "--out docs/results/home_centring.md --update")


def check_landed_on_pad(rows: list[dict], median_m: float = PAD_MEDIAN_M, max_m: float = PAD_MAX_M,
                        home_p95_s: float | None = None) -> None:
    assert all(r["status"] == "succeeded" for r in rows), summary(rows)
    assert all(r["found"] and r["centred"] and r["landed_on_cobot"] for r in rows), summary(rows)
    errors = [r["landing_error_m"] for r in rows]
    assert statistics.median(errors) <= median_m, summary(rows)
    assert max(errors) <= max_m, summary(rows)
    if home_p95_s is not None:
        check_home_centring(rows, home_p95_s)


@pytest.fixture(scope="module")
def cobot_search_flights() -> list[dict]:
    """cobot_search in office over seeds 0-19, flown once for the tests that read it."""
    return run_seeds("cobot_search", "office")


def test_cobot_search_succeeds_over_20_seeds(cobot_search_flights):
    check_landed_on_pad(cobot_search_flights, home_p95_s=HOME_CENTRING_P95_S)
    check_committed_centring_row("cobot_search", "office", cobot_search_flights)


def test_expanding_square_search_succeeds_over_20_seeds():
    rows = run_seeds("expanding_square_search", "office")
    check_landed_on_pad(rows, home_p95_s=HOME_CENTRING_P95_S)
    check_committed_centring_row("expanding_square_search", "office", rows)


# The wall clock of a flight is the machine's, not the mission's.
WALL_CLOCK_FIELDS = ("wall_time_s", "real_time_factor")


@pytest.mark.parametrize("tree", ["square_search", "lawnmower_search"])
def test_square_and_lawnmower_searches_fly_cobot_search_s_flight_in_office(tree, cobot_search_flights):
    """In office the square's and the lawnmower's first leg is cobot_search's forward leg and
    it finds the target, so the three trees fly one flight, command for command: the same
    result over seeds 0-2 (every field but the wall clock) means cobot_search's 20-seed
    bounds hold for them, without flying 40 more missions. Their patterns beyond the first
    leg fly in tests/test_statechart.py (each chart against its tree), their geometry in
    tests/test_pattern_geometry.py."""
    rows = run_seeds(tree, "office", seeds=range(3))
    for row, cobot in zip(rows, cobot_search_flights[:3]):
        differing = sorted(k for k in row if k not in WALL_CLOCK_FIELDS and row[k] != cobot[k])
        assert not differing, f"{tree} seed {row['seed']} differs from cobot_search in {differing}"


def test_forward_return_land_succeeds_over_20_seeds():
    # The default config (the paper's controller, odometry): measured 20/20, landing error
    # median 3.1 cm, max 4.5 cm (seeds 0-19 at a501798; 2.7 / 7.3 cm without the arrival
    # brake, 4.2 / 6.8 cm holding 1.0 m). Bounded at 1.5x.
    rows = run_seeds("forward_return_land", "paper")
    check_landed_on_pad(rows, median_m=0.047, max_m=0.068, home_p95_s=HOME_CENTRING_P95_S)
    check_committed_centring_row("forward_return_land", "paper", rows)


def test_the_fast_forward_return_land_no_longer_loops_over_the_pad():
    # Sweep seed 3677149159 (trial 1 of `cosearch sweep --task forward-return --controller
    # improved --seed 0`): levelling the 0.1 s late frame with the current roll drove a
    # limit cycle over the pad and the mission timed out at 300 s. Levelled with the roll at
    # the frame's capture it lands in 8.5 s of the paper's clock, 1.6 cm from the pad centre.
    from mission.sweep import SweepSpec, run_trial
    row = run_trial(SweepSpec(task="forward-return", controller="improved", keep_logs="none"), 1, 3677149159, None)
    assert row["success"] and row["landed_on_cobot"], row
    assert row["paper_time_s"] < 10.0 and row["landing_error_m"] < 0.05, row


def test_forward_search_hovers_over_the_target():
    rows = run_seeds("forward_search", "paper")
    assert all(r["status"] == "succeeded" and r["centred"] for r in rows), summary(rows)
    # The paper: a marker 2.0 m ahead is reached in 9.40 s (sd 0.82); time to first sighting
    # here is the leg up to where the marker enters the footprint.
    assert 5.0 < statistics.median(r["target_seen_s"] for r in rows) < 14.0


def test_centre_on_marker_succeeds_over_20_seeds():
    rows = run_seeds("centre_on_marker", "centre")
    assert all(r["status"] == "succeeded" and r["centred"] for r in rows), summary(rows)


def test_target_removed_reports_not_found_and_still_lands_on_the_cobot():
    rows = run_seeds("cobot_search", "office", remove_target=True)
    assert all(r["status"] == "not_found" and r["reason"] == "target not found" for r in rows), summary(rows)
    assert all(r["landed_on_cobot"] for r in rows), summary(rows)
    assert all(not r["found"] for r in rows)
    check_home_centring(rows)


def test_hand_written_lawnmower_xml_needs_no_new_python():
    """A Repeat of FlyLegs in XML, target moved 1.0 m to the left of the first rows so that
    only the second cycle of the Repeat can see it."""
    rows = run_seeds(str(DATA / "lawnmower_repeat.xml"), "office", move_target=(8.0, 5.4))
    # A user's tree without the arrival brake: measured at a501798 landing median 2.5 cm,
    # max 5.4 cm, centring on home p95 8.3 s, max 9.9 s. Bounded at 1.5x (centring: 10 s).
    check_landed_on_pad(rows, median_m=0.038, max_m=0.081, home_p95_s=HOME_CENTRING_P95_S)



# Noise-free landings, measured on seeds 0-2 (2026-12-24, centring on the way to 0.45 m):
# forward_return_land 0.9-2.6 cm, cobot_search 1.7 cm on each (at 1.0 m they were 4.3-4.5
# and 2.8 cm); bounded at 1.5x the worst.
@pytest.mark.parametrize("tree,world,max_m", [("forward_return_land", "paper", 0.039), ("cobot_search", "office", 0.026)])
def test_noise_free_missions_land_on_the_pad(tree, world, max_m):
    """`--noise none` is where users start debugging a tree: with no drift to nudge it, the
    descent onto the pad must still finish, not hover in the gain-scaled dead band."""
    from mission.missions import sim_mission

    result = sim_mission(tree, world, seed=0, noise="none").run()
    assert result.status == "succeeded" and result.landed_on_cobot, (result.reason, result.mission_time_s)
    assert result.landing_error_m < max_m, result.landing_error_m


def test_scripted_search_flies_its_loop_of_legs_and_lands():
    """The bundled Groot2-style tree: a Script picks `legs`, Switch3 runs the LoopString of
    FlyLegs, whose _onSuccess counts the legs flown before the target came into view."""
    import py_trees

    from mission.missions import sim_mission

    result = sim_mission("scripted_search", "office", seed=0, noise="none").run()
    storage = py_trees.blackboard.Blackboard.storage
    assert result.status == "succeeded" and result.found and result.landed_on_cobot, result.reason
    # the leg in flight when the target came into view, and the legs completed before it
    legs = ["forward", "left", "back", "right"]
    assert storage["/pattern"] == "legs" and storage["/direction"] in legs
    assert storage["/legs_flown"] == legs.index(storage["/direction"])


def test_a_tello_mission_flies_on_the_tello_camera():
    """The Tello's bottom camera (680 px on its cropped, turned and scaled 640x360 picture) is
    not the AR.Drone's 700: the leaves, odometry and the improved controller take it from the
    profile; the forward search finds the
    target, centres over it (within 50 px on the Tello's camera) and lands."""
    from mission.missions import sim_mission
    from robots.profiles import load_profile

    mission = sim_mission("forward_search", "paper", seed=1, noise="nominal", profile="tello",
                          controller="improved")
    tello_fx = load_profile("tello").camera.fx
    assert tello_fx != load_profile("ardrone2").camera.fx
    assert mission.context.camera.fx == tello_fx
    assert mission.context.make_controller().gains.focal_px == tello_fx
    result = mission.run()
    assert result.status == "succeeded" and result.centred and result.landed, (result.reason, result.mission_time_s)
