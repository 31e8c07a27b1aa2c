"""Whole missions in the simulator, over 20 seeds each at nominal noise (issue 4).

Every bundled tree whose pattern covers the target succeeds: found, returned and landed on
the CoBot near the pad centre. These run on both cores; they are the slowest tests."""

from __future__ import annotations

import statistics
from pathlib import Path

import pytest

from tests.missionpool import run_seeds, summary

DATA = Path(__file__).parent / "data"
# The firmware lands blind from the 0.45 m approach: drift during the last second of
# descent spreads touch-down around the centred point.
PAD_MEDIAN_M = 0.08
PAD_MAX_M = 0.20


def check_landed_on_pad(rows: list[dict]) -> None:
    assert all(r["status"] == "succeeded" for r in rows), summary(rows)
    assert all(r["found"] and r["centred"] and r["landed_on_cobot"] for r in rows), summary(rows)
    errors = [r["landing_error_m"] for r in rows]
    assert statistics.median(errors) <= PAD_MEDIAN_M, summary(rows)
    assert max(errors) <= PAD_MAX_M, summary(rows)


@pytest.mark.parametrize("tree", ["cobot_search", "square_search", "lawnmower_search", "expanding_square_search"])
def test_joint_missions_succeed_over_20_seeds(tree):
    check_landed_on_pad(run_seeds(tree, "office"))


def test_forward_return_land_succeeds_over_20_seeds():
    check_landed_on_pad(run_seeds("forward_return_land", "paper"))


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


def test_hand_written_lawnmower_xml_needs_no_new_python():
    """A Repeat of FlyLegs in XML, target moved 1.0 m to the left of the first rows so that
    only the second cycle of the Repeat can see it."""
    rows = run_seeds(str(DATA / "lawnmower_repeat.xml"), "office", move_target=(8.0, 5.4))
    check_landed_on_pad(rows)



@pytest.mark.parametrize("tree,world", [("forward_return_land", "paper"), ("cobot_search", "office")])
def test_noise_free_missions_land_on_the_pad(tree, world):
    """`--noise none` is where users start debugging a tree: with no drift to nudge it, the
    descent onto the pad must still finish, not hover in the gain-scaled dead band."""
    from mission.missions import sim_mission

    result = sim_mission(tree, world, seed=0, noise="none").run()
    assert result.status == "succeeded" and result.landed_on_cobot, (result.reason, result.mission_time_s)
    assert result.landing_error_m < 0.10


def test_a_tello_mission_flies_on_the_tello_camera():
    """The Tello's bottom camera is 510 px, not the AR.Drone's 700: the leaves, odometry
    and the improved controller take it from the profile; the forward search finds the
    target, centres over it (within 50 px on the Tello's camera) and lands."""
    from mission.missions import sim_mission

    mission = sim_mission("forward_search", "paper", seed=1, noise="nominal", profile="tello",
                          controller="improved")
    assert mission.context.camera.fx == 510.0
    assert mission.context.make_controller().gains.focal_px == 510.0
    result = mission.run()
    assert result.status == "succeeded" and result.centred and result.landed, (result.reason, result.mission_time_s)
