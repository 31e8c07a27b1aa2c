"""Trajectory record, reversal and the way home, checked in a noise-free toy AR.Drone model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from control import (
    Leg,
    PatternExecutor,
    Segment,
    SegmentPlayer,
    Trajectory,
    VelocityCommand,
    default_patterns,
    polyline,
)
from tests.platform_constants import CAMERA, CENTRE, SPEED, controller as controller_for

DT = 1 / 30
V100 = 17.8 * math.sin(0.0005 * 100 * 0.26)


class ToyDrone:
    """Noise-free tum_ardrone model: body tilt tau 0.1 s toward cmd * 0.26 rad, floor-frame
    velocity v' = 0.58 (17.8 R(yaw) sin(tilt) - v) (yawing turns the thrust, not the
    momentum), yaw at yaw_rate * 1.75 rad/s. Floor frame = body frame at the start."""

    def __init__(self, substeps=4, altitude=1.0):
        self.sub, self.alt = substeps, altitude
        self.pos, self.vel, self.tilt, self.yaw = [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], 0.0

    def step(self, cmd: VelocityCommand, dt: float) -> None:
        h = dt / self.sub
        a_tilt, a_vel = 1 - math.exp(-h / 0.1), 1 - math.exp(-0.58 * h)
        for _ in range(self.sub):
            for i, c in enumerate((cmd.vx, cmd.vy)):
                self.tilt[i] += (c * 0.26 - self.tilt[i]) * a_tilt
            fx, fy = 17.8 * math.sin(self.tilt[0]), 17.8 * math.sin(self.tilt[1])
            cy, sy = math.cos(self.yaw), math.sin(self.yaw)
            self.vel[0] += (cy * fx - sy * fy - self.vel[0]) * a_vel
            self.vel[1] += (sy * fx + cy * fy - self.vel[1]) * a_vel
            self.pos[0] += self.vel[0] * h
            self.pos[1] += self.vel[1] * h
            self.yaw += cmd.yaw_rate * 1.75 * h

    def marker_uv(self, marker):
        # Body-frame pixel error of a floor marker (the AR.Drone's focal length).
        dx, dy = marker[0] - self.pos[0], marker[1] - self.pos[1]
        cy, sy = math.cos(self.yaw), math.sin(self.yaw)
        fwd, left = cy * dx + sy * dy, -sy * dx + cy * dy
        return (CENTRE[0] - left * CAMERA.fx / self.alt, CENTRE[1] - fwd * CAMERA.fx / self.alt)


def settle(drone, seconds=10.0):
    for _ in range(int(seconds / DT)):
        drone.step(VelocityCommand(), DT)


def fly_legs(drone, legs, trajectory, controller="paper"):
    """Fly legs by imagined targets, recording every command sent."""
    ctrl = controller_for(controller)
    ex = PatternExecutor(legs, SPEED, centre=CENTRE)
    while (target := ex.step(DT)) is not None:
        cmd = ctrl.command(target, DT, imagined=True)
        trajectory.record(cmd, DT)
        drone.step(cmd, DT)


def play(drone, trajectory):
    player = SegmentPlayer(trajectory)
    while (cmd := player.step(DT)) is not None:
        drone.step(cmd, DT)


# --------------------------------------------------------------------------- record


def test_record_merges_identical_commands():
    t = Trajectory()
    a, b = VelocityCommand(vx=0.05), VelocityCommand(vy=-0.05)
    for _ in range(30):
        t.record(a, DT)
    t.record(b, 0.5)
    t.record(b, 0.25)
    t.record(a, DT)
    assert [s.command for s in t.segments] == [a, b, a]
    assert [s.duration_s for s in t.segments] == pytest.approx([1.0, 0.75, DT])
    assert t.duration_s == pytest.approx(1.75 + DT)
    with pytest.raises(ValueError, match="dt_s"):
        t.record(a, 0.0)


def test_reversed_plays_negated_segments_in_reverse_order():
    t = Trajectory()
    t.record(VelocityCommand(vx=0.05), 2.0)
    t.record(VelocityCommand(vy=0.1, yaw_rate=0.2), 1.0)
    t.record(VelocityCommand(), 0.5)
    r = t.reversed()
    assert r.segments == (
        Segment(VelocityCommand(), 0.5),
        Segment(VelocityCommand(vy=-0.1, yaw_rate=-0.2), 1.0),
        Segment(VelocityCommand(vx=-0.05), 2.0),
    )
    assert all(math.copysign(1, s.command.vx) == 1 for s in r.segments[:2])  # 0.0, not -0.0
    assert r.reversed().segments == t.segments


def test_estimated_displacement_from_the_speed_model():
    legs = default_patterns().legs("square", side=1.0)
    t = Trajectory.from_legs(legs, SPEED)
    assert len(t) == 4
    np.testing.assert_allclose(t.polyline(SPEED), polyline(legs, SPEED), atol=1e-9)
    assert t.displacement(SPEED) == pytest.approx((0.0, 0.0), abs=1e-9)
    one = Trajectory.from_legs([Leg("forward", distance_m=1.0)], SPEED)
    assert one.displacement(SPEED) == pytest.approx((1.0, 0.0))
    assert one.reversed().displacement(SPEED) == pytest.approx((-1.0, 0.0))
    # Flying forward while yawing one full turn ends where it started (a circle).
    circle = Trajectory([Segment(VelocityCommand(vx=0.05, yaw_rate=0.1), 2 * math.pi / 0.175)])
    assert circle.displacement(SPEED) == pytest.approx((0.0, 0.0), abs=1e-9)
    quarter = Trajectory([Segment(VelocityCommand(vx=0.05, yaw_rate=0.1), (math.pi / 2) / 0.175)])
    r = V100 / 0.175
    assert quarter.displacement(SPEED) == pytest.approx((r, r))


def test_reversed_legs_round_trip():
    legs = [Leg("forward", distance_m=1.0), Leg("left", distance_m=0.5, offset_px=200)]
    t = Trajectory.from_legs(legs, SPEED)
    t.record(VelocityCommand(), 3.0)  # hovering over the marker
    home = t.reversed_legs(SPEED)
    assert len(home) == 2  # the hover is dropped
    assert home[0].direction == pytest.approx(-math.pi / 2) and home[0].offset_px == pytest.approx(200)
    assert home[0].duration_s == pytest.approx(legs[1].duration(SPEED))
    assert home[1].direction == pytest.approx(math.pi) and home[1].offset_px == pytest.approx(100)
    total = np.asarray(t.displacement(SPEED)) + np.asarray(Trajectory.from_legs(home, SPEED).displacement(SPEED))
    assert total == pytest.approx((0.0, 0.0), abs=1e-9)
    t.record(VelocityCommand(yaw_rate=0.1), 1.0)
    with pytest.raises(ValueError, match="yaw"):
        t.reversed_legs(SPEED)


def test_segment_player_timing():
    player = SegmentPlayer([Segment(VelocityCommand(vx=0.1), 0.5), Segment(VelocityCommand(vy=0.1), 1.0)])
    out = []
    while (cmd := player.step(DT)) is not None:
        out.append(cmd)
    assert out == [VelocityCommand(vx=0.1)] * 15 + [VelocityCommand(vy=0.1)] * 30
    assert player.done


# --------------------------------------------------------------------------- closed loop


def test_square_search_centre_on_marker_then_fly_home():
    drone, record = ToyDrone(), Trajectory()
    legs = default_patterns().legs("square", side=1.2)[:3]  # three sides, ends at (0, 1.2)
    fly_legs(drone, legs, record)
    # The marker turns up off to one side: centre on it (improved PID), recording that motion.
    marker = (drone.pos[0] + 0.25, drone.pos[1] - 0.15)
    ctrl = controller_for("improved")
    for _ in range(int(4.0 / DT)):
        cmd = ctrl.command(drone.marker_uv(marker), DT, altitude_m=1.0)
        record.record(cmd, DT)
        drone.step(cmd, DT)
    assert math.dist(drone.pos, marker) < 0.02
    assert math.hypot(*drone.pos) > 0.9
    play(drone, record.reversed())
    settle(drone)
    assert math.hypot(*drone.pos) < 0.05


def test_reversal_with_yaw_returns_home():
    drone, record = ToyDrone(), Trajectory()
    for cmd, seconds in [(VelocityCommand(vx=0.08), 3.0), (VelocityCommand(vx=0.05, yaw_rate=0.3), 4.0),
                         (VelocityCommand(vy=-0.06), 2.0)]:
        for _ in range(int(seconds / DT)):
            record.record(cmd, DT)
            drone.step(cmd, DT)
    assert math.hypot(*drone.pos) > 1.0
    play(drone, record.reversed())
    settle(drone)
    # 2.1 rad of yaw while moving is not exactly reversible: the thrust direction lags the
    # heading by the tilt time constant, in opposite senses out and back (~7 cm here).
    assert math.hypot(*drone.pos) < 0.1
    assert drone.yaw == pytest.approx(0.0, abs=1e-9)
    # Replaying without negating the yaw would leave the drone far off.
    wrong = Trajectory(Segment(VelocityCommand(-s.command.vx, -s.command.vy, 0.0, s.command.yaw_rate), s.duration_s)
                       for s in reversed(record.segments))
    drone2 = ToyDrone()
    play(drone2, record)
    play(drone2, wrong)
    settle(drone2)
    assert math.hypot(*drone2.pos) > 0.5


def test_reversal_needs_the_negated_commands():
    # Sanity check of the test rig: replaying the record forward again does not go home.
    drone, record = ToyDrone(), Trajectory()
    fly_legs(drone, [Leg("forward", distance_m=1.0)], record)
    play(drone, record)
    settle(drone)
    assert drone.pos[0] == pytest.approx(2.0, abs=0.05)


leg_strategy = st.builds(
    Leg,
    direction=st.floats(-math.pi, math.pi),
    distance_m=st.floats(0.05, 1.2),
    offset_px=st.floats(60.0, 400.0),
)


@settings(max_examples=25, deadline=None)
@given(legs=st.lists(leg_strategy, min_size=1, max_size=4), controller=st.sampled_from(["paper", "improved"]))
def test_reversal_of_any_leg_list_returns_near_start(legs, controller):
    drone, record = ToyDrone(substeps=2), Trajectory()
    fly_legs(drone, legs, record, controller)
    settle(drone, 3.0)  # hovering at the far end (recorded or not, no displacement)
    play(drone, record.reversed())
    settle(drone)
    assert math.hypot(*drone.pos) < 0.05
    # The speed-model estimate of the record also says we came home.
    assert np.hypot(*(np.asarray(record.displacement(SPEED)) + record.reversed().displacement(SPEED))) < 1e-9


def test_without_hover_and_truncated():
    t = Trajectory()
    t.record(VelocityCommand(vx=0.05), 2.0)
    t.record(VelocityCommand(), 1.0)
    t.record(VelocityCommand(vy=0.05), 1.5)
    moving = t.without_hover()
    assert [s.duration_s for s in moving.segments] == [2.0, 1.5]
    left = moving.truncated(2.0)          # the last 2 s were flown back
    assert len(left) == 1 and left.segments[0].duration_s == pytest.approx(1.5)
    assert left.segments[0].command == VelocityCommand(vx=0.05)
    assert moving.truncated(0.0).duration_s == pytest.approx(3.5)
    assert moving.truncated(10.0).duration_s == 0.0


def test_player_reports_time_played():
    player = SegmentPlayer([Segment(VelocityCommand(vx=0.1), 0.5), Segment(VelocityCommand(vy=0.1), 0.5)])
    for _ in range(21):
        player.step(1 / 30)
    assert player.played_s == pytest.approx(21 / 30, abs=1e-9)
