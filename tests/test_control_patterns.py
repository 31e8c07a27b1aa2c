"""Imagined targets, leg timing, pattern generators, the registry and the executor."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from control import (
    Direction,
    Leg,
    ParamSpec,
    PatternExecutor,
    PatternRegistry,
    VelocityCommand,
    coverage_area,
    default_patterns,
    direction_of,
    imagined_target,
    polyline,
    total_duration,
    total_length,
)
from tests.platform_constants import CAMERA, CENTRE, SPEED, controller

DT = 1 / 30
V100 = 17.8 * math.sin(0.0005 * 100 * 0.26)  # steady speed at a 100 px offset, m/s


class ToyDrone:
    """Noise-free tum_ardrone model (tilt tau 0.1 s, v' = 0.58 (gain sin(tilt) - v)); gain
    can differ from the SpeedModel's to play a mis-modelled drone. hover_brake: an all-zero
    command is the firmware's hover, v' = -v / 0.5 (else the drone coasts freely)."""

    def __init__(self, gain=17.8, substeps=4, hover_brake=False):
        self.gain, self.sub, self.hover_brake = gain, substeps, hover_brake
        self.pos, self.vel, self.tilt = [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]

    def step(self, cmd: VelocityCommand, dt: float) -> None:
        h = dt / self.sub
        a_tilt, a_vel = 1 - math.exp(-h / 0.1), 1 - math.exp(-0.58 * h)
        if self.hover_brake and cmd.vx == 0 and cmd.vy == 0:
            for _ in range(self.sub):
                for i in range(2):
                    self.tilt[i] = 0.0
                    self.vel[i] *= math.exp(-h / 0.5)
                    self.pos[i] += self.vel[i] * h
            return
        for _ in range(self.sub):
            for i, c in enumerate((cmd.vx, cmd.vy)):
                self.tilt[i] += (c * 0.26 - self.tilt[i]) * a_tilt
                self.vel[i] += (self.gain * math.sin(self.tilt[i]) - self.vel[i]) * a_vel
                self.pos[i] += self.vel[i] * h


# --------------------------------------------------------------------------- imagined targets


@pytest.mark.parametrize(
    "direction, uv",
    [("forward", (320, 80)), ("back", (320, 280)), ("left", (220, 180)), ("right", (420, 180))],
)
def test_cardinal_imagined_targets_are_exact(direction, uv):
    assert imagined_target(direction, 100, CENTRE) == uv
    assert imagined_target(Direction.parse(direction).angle_rad, 100, CENTRE) == uv


def test_angles_radians_degrees_and_far_offsets():
    assert imagined_target(math.pi / 2, 100, CENTRE) == (220, 180)  # counter-clockwise = left
    assert imagined_target("90deg", 100, CENTRE) == (220, 180)
    assert imagined_target("-90 degrees", 100, CENTRE) == (420, 180)
    assert imagined_target("3.141592653589793rad", 100, CENTRE) == (320, 280)
    assert imagined_target("forward", 300, CENTRE) == (320, -120)  # outside the frame
    u, v = imagined_target("45deg", 100, CENTRE)
    assert u == pytest.approx(320 - 100 / math.sqrt(2)) and v == pytest.approx(180 - 100 / math.sqrt(2))
    assert imagined_target("forward", 100, (0, 0)) == (0, -100)


@pytest.mark.parametrize("bad", ["up", "", "90 furlongs", None, True, [1, 2]])
def test_direction_parse_errors(bad):
    with pytest.raises(ValueError, match="direction"):
        Direction.parse(bad)


def test_direction_wraps_and_negative_offset_rejected():
    assert Direction(3 * math.pi / 2) == Direction.parse("right")
    assert Direction.parse("back").angle_rad == math.pi
    assert Direction.from_degrees(450).degrees == pytest.approx(90)
    with pytest.raises(ValueError, match="offset_px"):
        imagined_target("forward", -1, CENTRE)


@given(angle=st.floats(-10, 10), offset=st.floats(1, 1000))
def test_direction_of_inverts_imagined_target(angle, offset):
    back = direction_of(imagined_target(angle, offset, CENTRE), CENTRE)
    assert math.cos(back.angle_rad - angle) == pytest.approx(1.0)


def test_imagined_target_flies_its_direction():
    ctrl = controller("paper")
    for deg in range(0, 360, 15):
        a = math.radians(deg)
        cmd = ctrl.command(imagined_target(a, 200, CENTRE), DT)
        assert cmd.vx == pytest.approx(0.1 * math.cos(a)) and cmd.vy == pytest.approx(0.1 * math.sin(a))


# --------------------------------------------------------------------------- speed and legs


def test_leg_duration_formula():
    speed = SPEED
    assert speed.speed_for_offset(100) == pytest.approx(0.23139, abs=1e-5)
    assert Leg("forward", distance_m=2.0).duration(SPEED) == pytest.approx(2.0 / V100)
    assert Leg("forward", distance_m=2.0).duration(SPEED) == pytest.approx(8.643, abs=1e-3)
    other = dataclasses.replace(SPEED, gain=10.0, max_tilt=0.3)
    expected = 1.5 / (10.0 * math.sin(0.0005 * 300 * 0.3))
    assert Leg(0.0, distance_m=1.5, offset_px=300).duration(other) == pytest.approx(expected)
    timed = Leg("left", duration_s=10.0, offset_px=100)
    assert timed.length(SPEED) == pytest.approx(10 * V100)
    assert timed.displacement(SPEED) == pytest.approx((0.0, 10 * V100))


def test_leg_validation():
    with pytest.raises(ValueError, match="exactly one"):
        Leg(0.0)
    with pytest.raises(ValueError, match="exactly one"):
        Leg(0.0, distance_m=1.0, duration_s=1.0)
    with pytest.raises(ValueError, match="distance_m"):
        Leg(0.0, distance_m=-1.0)
    with pytest.raises(ValueError, match="offset_px"):
        Leg(0.0, distance_m=1.0, offset_px=0)
    with pytest.raises(ValueError, match="SpeedModel.gain"):
        dataclasses.replace(SPEED, gain=0)
    assert Leg("left", distance_m=1).direction == math.pi / 2


def test_speed_model_saturates_like_the_drone():
    speed = SPEED
    assert speed.command_for_offset(5000) == 1.0
    assert speed.speed_for_offset(5000) == pytest.approx(17.8 * math.sin(0.26))


# --------------------------------------------------------------------------- generators

REG = default_patterns()


def test_forward():
    legs = REG.legs("forward", distance=2.0)
    assert legs == [Leg(0.0, distance_m=2.0)]
    assert total_length(legs, SPEED) == 2.0
    assert total_duration(legs, SPEED) == pytest.approx(2.0 / V100)


def test_square_side_1():
    legs = REG.legs("square", side=1)
    assert len(legs) == 4
    assert total_length(legs, SPEED) == pytest.approx(4.0)
    pts = polyline(legs, SPEED)
    np.testing.assert_allclose(pts, [[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], atol=1e-12)
    right = polyline(REG.legs("square", side=1, turn="right"), SPEED)
    np.testing.assert_allclose(right[1:3], [[1, 0], [1, -1]], atol=1e-12)
    assert [leg.offset_px for leg in REG.legs("square", side=1, offset_px=300)] == [300.0] * 4


def test_expanding_square_leg_lengths_and_turns():
    legs = REG.legs("expanding_square", step=0.5, legs=7)
    assert [leg.distance_m for leg in legs] == [0.5, 0.5, 1.0, 1.0, 1.5, 1.5, 2.0]
    turns = [math.remainder(b.direction - a.direction, 2 * math.pi) for a, b in zip(legs, legs[1:])]
    assert turns == pytest.approx([math.pi / 2] * 6)
    pts = polyline(legs, SPEED)
    np.testing.assert_allclose(
        pts, [[0, 0], [0.5, 0], [0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5], [1, -0.5], [1, 1], [-1, 1]], atol=1e-12
    )
    assert total_length(legs, SPEED) == pytest.approx(8.0)
    # Each ring encloses the previous: the path never crosses back over the start.
    assert np.all(np.linalg.norm(pts[2:], axis=1) > 0.5)


def test_lawnmower_rows_and_length():
    legs = REG.legs("lawnmower", width=2.0, length=3.0, spacing=0.7)
    rows = [leg for leg in legs if leg.direction in (0.0, math.pi)]
    steps = [leg for leg in legs if abs(leg.direction) == math.pi / 2]
    assert len(rows) == 4  # ceil(2 / 0.7) + 1
    assert all(leg.distance_m == 3.0 for leg in rows)
    assert [leg.direction for leg in rows] == [0.0, math.pi, 0.0, math.pi]
    assert all(leg.distance_m == pytest.approx(2.0 / 3) for leg in steps)
    assert all(leg.direction == math.pi / 2 for leg in steps)
    assert total_length(legs, SPEED) == pytest.approx(4 * 3.0 + 2.0)
    pts = polyline(legs, SPEED)
    assert pts[:, 0].min() == pytest.approx(0) and pts[:, 0].max() == pytest.approx(3)
    assert pts[:, 1].min() == pytest.approx(0) and pts[:, 1].max() == pytest.approx(2)
    exact = REG.legs("lawnmower", width=2.0, length=1.0, spacing=0.5)
    assert sum(1 for leg in exact if leg.direction in (0.0, math.pi)) == 5
    single = REG.legs("lawnmower", width=0, length=1.0, spacing=0.5)
    assert single == [Leg(0.0, distance_m=1.0)]


def test_waypoints():
    legs = REG.legs("waypoints", points="1,0; 1,1 ;1,1; 0,0")
    assert len(legs) == 3  # the repeated point adds no leg
    np.testing.assert_allclose(polyline(legs, SPEED), [[0, 0], [1, 0], [1, 1], [0, 0]], atol=1e-12)
    assert total_length(legs, SPEED) == pytest.approx(2 + math.sqrt(2))
    assert REG.legs("waypoints", points=[(0, -2)]) == [Leg(-math.pi / 2, distance_m=2.0)]


# --------------------------------------------------------------------------- coverage


def test_coverage_of_a_straight_line():
    area = coverage_area(polyline([Leg(0.0, distance_m=3.0)], SPEED), footprint_width_m=1.0, resolution_m=0.01)
    assert area == pytest.approx(3.0 * 1.0 + math.pi * 0.25, rel=0.01)


def test_coverage_does_not_double_count_overlap():
    back_and_forth = polyline([Leg(0.0, distance_m=3.0), Leg(math.pi, distance_m=3.0)], SPEED)
    single = polyline([Leg(0.0, distance_m=3.0)], SPEED)
    assert coverage_area(back_and_forth, 1.0) == pytest.approx(coverage_area(single, 1.0))


@pytest.mark.parametrize(
    "name, params",
    [
        ("forward", {"distance": 2.0}),
        ("square", {"side": 2.0}),
        ("lawnmower", {"width": 2.0, "length": 3.0, "spacing": 0.5}),
        ("expanding_square", {"step": 0.5, "legs": 8}),
        ("waypoints", {"points": "1,0; 1,1; 2,1"}),
    ],
)
def test_coverage_of_each_generator(name, params):
    legs = REG.legs(name, **params)
    width = CAMERA.footprint_m(1.0)[1]  # the narrow side of the 1 m footprint, 0.51 m
    area = coverage_area(polyline(legs, SPEED), width)
    length = total_length(legs, SPEED)
    assert 0 < area <= length * width + math.pi * width**2 / 4 + 0.05
    assert area >= 0.5 * length * width


def test_lawnmower_covers_its_rectangle_when_spacing_fits_the_footprint():
    width = 0.5
    legs = REG.legs("lawnmower", width=2.0, length=3.0, spacing=width)
    pts = polyline(legs, SPEED)
    # Cells of the 3 x 2 rectangle seen by a footprint of width 0.5 (rows 0.5 apart).
    area = coverage_area(pts, width, resolution_m=0.01)
    inside = 3.0 * 2.0 + 2 * (3.0 + 2.0) * width / 2 + math.pi * (width / 2) ** 2  # grown rectangle
    assert area == pytest.approx(inside, rel=0.05)
    wide = coverage_area(polyline(REG.legs("lawnmower", width=2.0, length=3.0, spacing=1.0), SPEED), width, 0.01)
    assert wide < 0.8 * area  # gaps between rows


# --------------------------------------------------------------------------- registry


def test_registry_errors_are_clear():
    with pytest.raises(ValueError, match=r"unknown pattern 'spiral'; registered patterns: expanding_square"):
        REG.legs("spiral")
    with pytest.raises(ValueError, match=r"pattern 'square' needs parameter 'side'"):
        REG.legs("square")
    with pytest.raises(ValueError, match=r"pattern 'square' has no parameter 'sid'; its parameters are: side"):
        REG.legs("square", sid=1)
    with pytest.raises(ValueError, match=r"pattern 'square' parameter 'side': expected a number, got the string 'abc'"):
        REG.legs("square", side="abc")
    with pytest.raises(ValueError, match=r"parameter 'side': expected a positive number"):
        REG.legs("square", side="-1")
    with pytest.raises(ValueError, match=r"parameter 'side': expected a finite number"):
        REG.legs("square", side="nan")
    with pytest.raises(ValueError, match=r"parameter 'legs': expected a whole number of at least 1, got 2.5"):
        REG.legs("expanding_square", step=1, legs="2.5")
    with pytest.raises(ValueError, match=r"parameter 'turn': expected one of 'left', 'right', got the string 'up'"):
        REG.legs("square", side=1, turn="up")
    with pytest.raises(ValueError, match=r"pattern 'lawnmower': .* more than 1000; widen the spacing"):
        REG.legs("lawnmower", width=10, length=1, spacing=0.001)
    with pytest.raises(ValueError, match=r"parameter 'points': each waypoint needs exactly two"):
        REG.legs("waypoints", points="1,2,3")


def test_registry_accepts_xml_strings():
    assert REG.legs("square", side=" 1.5 ", offset_px="200") == REG.legs("square", side=1.5, offset_px=200.0)
    assert REG.legs("expanding_square", step="1", legs="4.0") == REG.legs("expanding_square", step=1, legs=4)


def test_registries_are_owned_by_the_caller():
    a, b = default_patterns(), default_patterns()
    a.register("zigzag", lambda n, offset_px: [Leg(0.5 * (-1) ** i, distance_m=1, offset_px=offset_px) for i in range(n)],
               [ParamSpec("n", lambda v: int(v))], "test pattern")
    assert "zigzag" in a.names() and "zigzag" not in b.names()
    assert len(a.legs("zigzag", n="3")) == 3
    assert a.get("zigzag").param_names() == ("n", "offset_px")
    with pytest.raises(ValueError, match="already registered"):
        a.register("zigzag", lambda offset_px: [])
    a.register("zigzag", lambda offset_px: [], replace=True)
    assert a.legs("zigzag") == []
    assert PatternRegistry().names() == ()


# --------------------------------------------------------------------------- executor


def test_executor_steps_through_legs_with_correct_timing():
    legs = [Leg("forward", distance_m=1.0), Leg("left", duration_s=2.0, offset_px=200)]
    ex = PatternExecutor(legs, SPEED, centre=CENTRE)
    assert ex.state.phase == "flying" and ex.state.leg_index == 0 and ex.state.leg_count == 2
    targets = []
    while (t := ex.step(DT)) is not None:
        targets.append(t)
        if len(targets) == 10:
            assert ex.state.elapsed_s == pytest.approx(10 * DT)
            assert ex.state.leg_duration_s == pytest.approx(1.0 / V100)
    first = round((1.0 / V100) / DT)
    assert targets[:first] == [(320, 80)] * first
    assert targets[first:] == [(120, 180)] * (len(targets) - first)
    assert len(targets) - first == 60
    assert ex.state.phase == "done" and ex.state.leg_index == 2
    assert ex.step(DT) is None
    ex.reset()
    assert ex.state.phase == "flying" and ex.step(DT) == (320, 80)


@settings(max_examples=50, deadline=None)
@given(
    durations=st.lists(st.floats(0.0, 5.0), min_size=1, max_size=6),
    dt=st.sampled_from([1 / 30, 1 / 15, 0.1]),
)
def test_executor_total_time_does_not_drift(durations, dt):
    ex = PatternExecutor([Leg(0.0, duration_s=d) for d in durations], SPEED, centre=CENTRE)
    ticks = 0
    while ex.step(dt) is not None:
        ticks += 1
    assert abs(ticks * dt - sum(durations)) <= dt / 2 + 1e-9


def fly_executor(ex, drone, speed, odometry, seconds=60):
    ctrl = controller("paper")
    for _ in range(int(seconds / DT)):
        target = ex.step(DT, tuple(drone.pos) if odometry else None)
        cmd = VelocityCommand() if target is None else ctrl.command(target, DT, imagined=True)
        drone.step(cmd, DT)
    return drone.pos


def test_time_legs_land_on_the_planned_vertex_with_the_true_model():
    legs = default_patterns().legs("square", side=1.0)
    pos = fly_executor(PatternExecutor(legs, SPEED, centre=CENTRE), ToyDrone(), SPEED, odometry=False)
    assert math.hypot(*pos) < 0.03


def test_odometry_closes_legs_on_distance_when_the_speed_model_is_wrong():
    legs = [Leg("forward", distance_m=2.0)]
    fast = 17.8 * 1.3  # the drone is 30 % faster than the model thinks
    timed = fly_executor(PatternExecutor(legs, SPEED, centre=CENTRE), ToyDrone(gain=fast), SPEED, odometry=False)
    assert timed[0] == pytest.approx(2.6, abs=0.05)  # time closing overshoots by 30 %
    ex = PatternExecutor(legs, SPEED, close_on="odometry", centre=CENTRE)
    measured = fly_executor(ex, ToyDrone(gain=fast, hover_brake=True), SPEED, odometry=True)
    assert measured[0] == pytest.approx(2.0, abs=0.1)
    assert ex.state.phase == "done"


def test_odometry_progress_in_state_and_timeout():
    # Steady flight at the model's speed: the leg starts braking once progress + the hover
    # brake's distance reaches 1 m, hovers (the image centre) until the drone has stopped
    # along the leg, then the next leg starts.
    ex = PatternExecutor([Leg("forward", distance_m=1.0), Leg("back", distance_m=1.0)], SPEED, close_on="odometry",
                         centre=CENTRE)
    brake = V100 * (0.1 + 0.5)
    x, braking_at = 0.0, None
    for _ in range(200):
        target = ex.step(DT, (x, 0.0))
        if ex.state.phase == "braking":
            braking_at = x
            assert target == (320, 180)
            break
        assert ex.state.progress_m == pytest.approx(x)
        x += V100 * DT
    assert braking_at == pytest.approx(1.0 - brake, abs=V100 * DT + 1e-6)
    v, braked_s = V100, 0.0
    while ex.state.leg_index == 0:            # the firmware's hover brake, v' = -v / 0.5
        v *= math.exp(-DT / 0.5)
        x += v * DT
        ex.step(DT, (x, 0.0))
        braked_s += DT
    assert ex.state.phase == "flying"
    assert braked_s < PatternExecutor.BRAKE_MAX_S - 0.3    # it saw the drone stop
    assert x == pytest.approx(1.0, abs=0.04)
    # The next leg's progress counts from the planned vertex (1, 0), not from where the leg
    # closed or from the start: at 0.6 m it is 0.4 m "into" the leg back.
    ex.step(DT, (0.6, 0.05))
    assert ex.state.progress_m == pytest.approx(0.4)
    # No odometry at all: the leg ends after timeout_factor x its planned duration.
    lost = PatternExecutor([Leg("forward", distance_m=1.0)], SPEED, close_on="odometry", timeout_factor=2.0, centre=CENTRE)
    ticks = 0
    while lost.step(DT) is not None:
        ticks += 1
    assert ticks * DT == pytest.approx(2 * 1.0 / V100, abs=DT)


def test_executor_rejects_bad_options():
    with pytest.raises(ValueError, match="close_on"):
        PatternExecutor([], SPEED, close_on="distance", centre=CENTRE)
    with pytest.raises(ValueError, match="dt_s"):
        PatternExecutor([Leg(0.0, duration_s=1)], SPEED, centre=CENTRE).step(0)
    assert PatternExecutor([], SPEED, centre=CENTRE).step(DT) is None
