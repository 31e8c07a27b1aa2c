"""PidController: paper eq. 1-4 with ARCHITECTURE.md's sign, presets, saturation, PID parts,
and a closed-loop check against a toy tum_ardrone model of the AR.Drone 2.0."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import numpy as np

from control import PidController, VelocityCommand, imagined_target
from tests.platform_constants import CAMERA, CENTRE, controller, improved_gains, paper_gains

DT = 1 / 30
K = 0.0005


class ToyDrone:
    """Noise-free AR.Drone 2.0 (tum_ardrone): tilt first order (tau 0.1 s) toward
    cmd * max_tilt, v' = 0.58 (17.8 sin(tilt) - v), optional command delay and velocity bias.
    Body frame = floor frame (no yaw). Positions (forward, left) metres."""

    def __init__(self, altitude=1.0, delay_ticks=0, bias=(0.0, 0.0), focal=CAMERA.fx, substeps=4):
        self.alt, self.f, self.sub = altitude, focal, substeps
        self.pos = [0.0, 0.0]
        self.vel = [0.0, 0.0]
        self.tilt = [0.0, 0.0]
        self.bias = bias
        self.queue = deque([VelocityCommand()] * delay_ticks)

    def step(self, cmd: VelocityCommand, dt: float) -> None:
        self.queue.append(cmd)
        cmd = self.queue.popleft()
        h = dt / self.sub
        a_tilt = 1 - math.exp(-h / 0.1)
        a_vel = 1 - math.exp(-0.58 * h)
        for _ in range(self.sub):
            for i, c in enumerate((cmd.vx, cmd.vy)):
                self.tilt[i] += (c * 0.26 - self.tilt[i]) * a_tilt
                self.vel[i] += (17.8 * math.sin(self.tilt[i]) - self.vel[i]) * a_vel
                self.pos[i] += (self.vel[i] + self.bias[i]) * h

    def marker_uv(self, marker):
        # Image up = forward, image right = body -y; pixel error = position error * f / alt.
        ex = (marker[0] - self.pos[0]) * self.f / self.alt
        ey = (marker[1] - self.pos[1]) * self.f / self.alt
        return (320.0 - ey, 180.0 - ex)


def centre_on(gains, marker, altitude=1.0, seconds=30.0, delay_ticks=0, bias=(0.0, 0.0)):
    """Closed loop on a static marker. Returns (settling time s, overshoot m, final error px)."""
    drone = ToyDrone(altitude, delay_ticks, bias)
    ctrl = PidController(gains)
    dist = math.hypot(*marker)
    ux, uy = marker[0] / dist, marker[1] / dist
    last_outside, furthest = 0.0, 0.0
    err = 0.0
    for k in range(int(seconds / DT)):
        uv = drone.marker_uv(marker)
        err = math.hypot(uv[0] - 320, uv[1] - 180)
        if err > gains.threshold_px:
            last_outside = (k + 1) * DT
        furthest = max(furthest, drone.pos[0] * ux + drone.pos[1] * uy)
        drone.step(ctrl.command(uv, DT, altitude_m=altitude), DT)
    return last_outside, max(0.0, furthest - dist), err


# --------------------------------------------------------------------------- paper law


def test_forward_imagined_marker_gives_exactly_plus_0_05():
    cmd = controller("paper").command((320, 80), DT)
    assert cmd.vx == 0.05
    assert cmd.vy == 0.0
    assert cmd.vz == 0.0 and cmd.yaw_rate == 0.0
    assert math.copysign(1.0, cmd.vy) == 1.0  # 0.0, not -0.0, in logs


@pytest.mark.parametrize(
    "direction, vx, vy",
    [("forward", 0.05, 0.0), ("back", -0.05, 0.0), ("left", 0.0, 0.05), ("right", 0.0, -0.05)],
)
def test_cardinal_directions_fly_toward_the_marker(direction, vx, vy):
    target = imagined_target(direction, 100, CENTRE)
    cmd = controller("paper").command(target, DT)
    assert (cmd.vx, cmd.vy) == (vx, vy)


def test_sign_convention_from_raw_pixels():
    ctrl = controller("paper")
    # Marker right of centre (u > 320): e_u > 0, vy = -k e_u < 0 = fly right (body y is left).
    assert ctrl.command((420, 180), DT).vy == pytest.approx(-K * 100)
    # Marker below centre (v > 180) is behind the drone.
    assert ctrl.command((320, 330), DT).vx == pytest.approx(-K * 150)
    cmd = ctrl.command((500, 0), DT)
    assert cmd.vx == pytest.approx(K * 180) and cmd.vy == pytest.approx(-K * 180)


def test_inside_threshold_hovers_and_boundary_is_inclusive():
    ctrl = controller("paper")
    assert ctrl.command((320, 180), DT).is_hover
    assert ctrl.command((350, 220), DT).is_hover  # |e| = 50 exactly
    assert ctrl.within_threshold((350, 220))
    cmd = ctrl.command((351, 220), DT)  # |e| = 50.6
    assert not ctrl.within_threshold((351, 220))
    assert cmd.vx == pytest.approx(-K * 40) and cmd.vy == pytest.approx(-K * 31)
    # Euclidean, not per axis: each axis is inside 50 but the distance is not.
    assert not ctrl.within_threshold((360, 220))
    assert not ctrl.command((360, 220), DT).is_hover


def test_paper_ignores_altitude_and_dt():
    ctrl = controller("paper")
    a = ctrl.command((320, 30), DT, altitude_m=0.5)
    b = ctrl.command((320, 30), 0.2, altitude_m=3.0)
    assert a == b == VelocityCommand(vx=K * 150)


def test_saturation_clips_to_max_and_keeps_direction():
    ctrl = controller("paper")
    assert ctrl.command((320, 180 - 5000), DT).vx == 1.0
    assert ctrl.command((320 + 9000, 180), DT).vy == -1.0
    cmd = ctrl.command((320 + 4000, 180 - 2000), DT)  # raw (vx, vy) = (1.0, -2.0)
    assert cmd.vy == -1.0
    assert cmd.vx == pytest.approx(0.5)
    assert ctrl.terms.saturated
    small = replace(paper_gains(), max_command=0.3)
    cmd = PidController(small).command((320, -1000), DT)
    assert cmd.vx == pytest.approx(0.3)


def test_none_target_hovers_and_resets():
    ctrl = controller("improved")
    for _ in range(30):
        ctrl.command((320, 130), DT)
    assert ctrl.integral != (0.0, 0.0)
    assert ctrl.command(None, DT).is_hover
    assert ctrl.integral == (0.0, 0.0)


def test_make_controller_names_and_error():
    assert controller("paper").gains == paper_gains()
    assert controller(" Improved ").gains == improved_gains()
    with pytest.raises(ValueError, match=r"Unknown controller 'pid'; expected one of: improved, paper\."):
        controller("pid")


@pytest.mark.parametrize("dt", [0.0, -0.1, math.nan, math.inf])
def test_bad_dt_is_rejected(dt):
    with pytest.raises(ValueError, match="dt_s"):
        controller("paper").command((320, 80), dt)


def test_bad_altitude_and_gains_are_rejected():
    with pytest.raises(ValueError, match="altitude_m"):
        controller("improved").command((320, 80), DT, altitude_m=0.0)
    with pytest.raises(ValueError, match="max_command"):
        replace(paper_gains(), max_command=1.5)
    with pytest.raises(ValueError, match="kp"):
        replace(paper_gains(), kp=-1.0)


def test_presets_are_as_documented():
    paper = paper_gains()
    assert (paper.kp, paper.ki, paper.kd, paper.threshold_px) == (0.0005, 0.0, 0.0, 50.0)
    assert paper.hover_inside_threshold and not paper.metric and not paper.imagined_feedforward
    improved = improved_gains()
    assert improved.ki > 0 and improved.kd > 0 and improved.metric
    assert improved.integral_limit is not None and improved.derivative_tau_s > 0


# --------------------------------------------------------------------------- improved parts


def test_improved_scales_pixels_by_altitude():
    # 100 px is outside the 80 px integral zone and the first call has no derivative: pure P.
    low = controller("improved").command((320, 80), DT, altitude_m=1.0)
    high = controller("improved").command((320, 80), DT, altitude_m=2.0)
    assert low.vx == pytest.approx(1.0 * 100 / CAMERA.fx)
    assert high.vx == pytest.approx(2 * low.vx)
    nominal = controller("improved").command((320, 80), DT)
    assert nominal == low  # nominal altitude 1 m


def test_improved_flies_imagined_targets_by_feedforward():
    ctrl = controller("improved")
    assert ctrl.command((320, 80), DT, imagined=True) == VelocityCommand(vx=0.05)
    # An imagined offset inside the threshold still flies (paper would hover).
    assert ctrl.command((320, 150), DT, imagined=True).vx == pytest.approx(0.015)
    assert controller("paper").command((320, 150), DT, imagined=True).is_hover
    # Constant for as long as the leg lasts: no integral creeps in.
    for _ in range(300):
        cmd = ctrl.command((420, 180), DT, imagined=True)
    assert cmd == VelocityCommand(vy=-0.05)
    assert ctrl.integral == (0.0, 0.0)


def test_integral_is_clamped():
    g = improved_gains()
    ctrl = PidController(g)
    for _ in range(3000):  # 100 s at a constant 70 px error inside the integral zone
        cmd = ctrl.command((320, 110), DT)
    i_fwd = ctrl.terms.i[0]
    assert i_fwd == pytest.approx(g.integral_limit)
    assert g.ki * abs(ctrl.integral[0]) <= g.integral_limit + 1e-12
    assert cmd.vx == pytest.approx(ctrl.terms.p[0] + g.integral_limit)


def test_integration_freezes_while_saturated():
    g = replace(improved_gains(), integral_limit=None, integral_zone_px=None, ki=1.0)
    ctrl = PidController(g)
    for _ in range(300):  # 2 m ahead: P alone saturates
        ctrl.command((320, 180 - 1400), DT)
    assert ctrl.terms.saturated
    assert ctrl.integral == (0.0, 0.0)
    # Not saturated: it integrates (the freeze above was the anti-windup, not a dead integrator).
    ctrl.reset()
    for _ in range(30):
        ctrl.command((320, 160), DT)
    assert ctrl.integral[0] == pytest.approx(20 / CAMERA.fx * 30 * DT)


def test_integral_only_inside_zone():
    ctrl = controller("improved")
    for _ in range(60):
        ctrl.command((320, 80), DT)  # 100 px > 80 px zone
    assert ctrl.integral == (0.0, 0.0)


def test_derivative_damps_approach_and_does_not_kick_on_new_target():
    ctrl = controller("improved")
    # Marker approaching the centre at 150 px/s: the drone moves toward it, D brakes.
    for k in range(20):
        ctrl.command((320, 180 - 150 + 5 * k), DT)
    assert ctrl.terms.p[0] > 0 and ctrl.terms.d[0] < 0
    # Filtered: after 0.67 s (6.7 filter time constants) of constant rate, D = -kd * speed.
    speed = 150 / CAMERA.fx  # m/s at 1 m altitude
    assert ctrl.terms.d[0] == pytest.approx(-0.8 * speed, rel=0.02)
    # A jump to another target is a setpoint change, not motion: no derivative kick.
    ctrl.command((320 + 200, 180 + 200), DT)
    assert ctrl.terms.d == (0.0, 0.0)


def test_derivative_is_low_pass_filtered():
    raw = PidController(replace(improved_gains(), derivative_tau_s=0.0))
    filt = controller("improved")
    for ctrl in (raw, filt):
        ctrl.command((320, 100), DT)
        ctrl.command((320, 110), DT)  # one 10 px step
    alpha = DT / (0.1 + DT)
    assert raw.terms.d[0] == pytest.approx(-0.8 * (10 / CAMERA.fx) / DT)
    assert filt.terms.d[0] == pytest.approx(alpha * raw.terms.d[0])


# --------------------------------------------------------------------------- properties

finite_px = st.floats(-1e5, 1e5, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(
    name=st.sampled_from(["paper", "improved"]),
    targets=st.lists(st.tuples(finite_px, finite_px), min_size=1, max_size=20),
    dt=st.floats(1e-3, 0.5),
    altitude=st.one_of(st.none(), st.floats(0.1, 5.0)),
    imagined=st.booleans(),
)
def test_commands_always_within_range(name, targets, dt, altitude, imagined):
    ctrl = controller(name)
    limit = ctrl.gains.max_command
    for uv in targets:
        cmd = ctrl.command(uv, dt, altitude_m=altitude, imagined=imagined)
        assert -limit <= cmd.vx <= limit and -limit <= cmd.vy <= limit
        assert cmd.vz == 0.0 and cmd.yaw_rate == 0.0


@settings(max_examples=200, deadline=None)
@given(name=st.sampled_from(["paper", "improved"]), u=finite_px, v=finite_px)
def test_first_command_points_at_the_target(name, u, v):
    ctrl = controller(name)
    cmd = ctrl.command((u, v), DT)
    e_fwd, e_left = -(v - 180), -(u - 320)
    if ctrl.gains.hover_inside_threshold and math.hypot(e_fwd, e_left) <= 50:
        assert cmd.is_hover
    else:
        assert cmd.vx * e_fwd + cmd.vy * e_left >= 0
        assert cmd.vx * e_left - cmd.vy * e_fwd == pytest.approx(0.0, abs=1e-9)  # no sideways part


# --------------------------------------------------------------------------- closed loop


@pytest.mark.parametrize("altitude", [0.7, 1.0, 1.5])
@pytest.mark.parametrize("marker", [(0.3, 0.0), (0.2, -0.15), (-0.1, 0.25)])
def test_improved_converges_faster_than_paper_with_bounded_overshoot(altitude, marker):
    paper_t, paper_over, paper_err = centre_on(paper_gains(), marker, altitude)
    imp_t, imp_over, imp_err = centre_on(improved_gains(), marker, altitude)
    # Paper converges, slowly (its P gain is 0.35 /m at 1 m: poles near 0.6-1 rad/s).
    assert paper_t < 25.0 and paper_err <= 50.0
    assert imp_t < 2.0
    assert imp_t < 0.5 * paper_t
    assert imp_over <= 0.05  # m
    assert imp_err < 2.0  # keeps centring inside the threshold instead of coasting


def test_improved_tolerates_latency_and_drift():
    # ~0.2 s of command + video delay (6 frames) and a 0.27 m/s drift: still settles, paper
    # cannot hold the marker at all (it needs 116 px of error to fight that drift).
    imp_t, imp_over, imp_err = centre_on(
        improved_gains(), (0.3, 0.0), 1.0, delay_ticks=6, bias=(0.1, 0.25)
    )
    assert imp_t < 5.0 and imp_over < 0.1 and imp_err < 5.0
    paper_t, _, paper_err = centre_on(paper_gains(), (0.3, 0.0), 1.0, delay_ticks=6, bias=(0.1, 0.25))
    assert paper_err > 50.0


def test_paper_controller_is_equations_1_to_4():
    """PaperController is what controller("paper") flies, and it is the P law of
    eq. 1-4: vx = -k e_v, vy = -k e_u, zero inside 50 px, the same numbers as the general
    PID class with the paper's gains."""
    from control import PaperController
    paper = controller("paper")
    assert isinstance(paper, PaperController)
    general = PidController(paper_gains())
    rng = np.random.default_rng(4)
    for u, v in rng.uniform([-400, -300], [1000, 700], size=(200, 2)):
        a, b = paper.command((u, v), DT), general.command((u, v), DT)
        assert (a.vx, a.vy) == (b.vx, b.vy)
    assert paper.command((320, 80), DT).vx == pytest.approx(0.05)
    assert paper.command((320 + 30, 180 + 30), DT) == VelocityCommand.hover()
    assert isinstance(controller("improved", focal_px=510.0), PidController)
    assert controller("improved", focal_px=510.0).gains.focal_px == 510.0


def test_descent_scaling_scales_error_and_hover_radius_below_the_reference_altitude():
    from control import DescentScaling
    d = DescentScaling()
    centre = (320.0, 180.0)
    assert d.aim((420.0, 180.0), centre, 1.2, 50.0, DT) == ((420.0, 180.0), 50.0)
    aim, hover_px = d.aim((420.0, 180.0), centre, 0.5, 50.0, DT)
    assert aim == pytest.approx((370.0, 180.0)) and hover_px == pytest.approx(25.0)
    # 60 px out at 0.5 m is outside the 50 px success radius: the paper's law must not hover
    # there (with the unscaled radius the scaled 30 px would sit inside its 50 px band)
    paper = controller("paper", focal_px=700.0)
    aim, hover_px = DescentScaling().aim((380.0, 180.0), centre, 0.5, 50.0, DT)
    assert paper.command(aim, DT, hover_px=hover_px).vy < 0.0
    assert paper.command(aim, DT) == VelocityCommand.hover()
    aim, hover_px = DescentScaling().aim((360.0, 180.0), centre, 0.5, 50.0, DT)     # 40 px: inside
    assert paper.command(aim, DT, hover_px=hover_px) == VelocityCommand.hover()


def test_descent_scaling_frees_a_drone_stuck_outside_the_threshold():
    from control import DescentScaling
    centre = (320.0, 180.0)
    # still 80 px out for a second at 0.5 m: one frame on the unscaled error (and radius)
    stuck = DescentScaling()
    aims = [stuck.aim((400.0, 180.0), centre, 0.5, 50.0, DT) for _ in range(40)]
    assert aims[0][0] == pytest.approx((360.0, 180.0))
    assert ((400.0, 180.0), 50.0) in aims[25:]


# --------------------------------------------------------------------------- velocity and attitude


def test_improved_brakes_on_the_velocity_estimate_from_the_first_frame():
    # On the target, moving forward at 0.5 m/s: the navdata velocity is there at once,
    # where a derivative of the (late) image has no previous frame yet.
    g = improved_gains()
    cmd = PidController(g).command((320, 180), DT, altitude_m=1.0, velocity=(0.5, 0.0))
    assert cmd.vx == pytest.approx(-g.kd * 0.5)
    assert cmd.vy == pytest.approx(0.0)
    # Without one it falls back to the image: nothing to differentiate on the first frame.
    assert PidController(g).command((320, 180), DT, altitude_m=1.0).vx == pytest.approx(0.0)
    # The paper's law takes the argument and ignores it.
    assert controller("paper").command((320, 180), DT, velocity=(0.5, 0.0)).is_hover


def test_improved_integrates_only_while_the_drone_is_still():
    # 70 px inside the integral zone: passing through at 0.3 m/s winds nothing up; held
    # still there, the integral grows to trim the offset.
    moving, still = controller("improved"), controller("improved")
    for _ in range(60):
        moving.command((320, 110), DT, altitude_m=1.0, velocity=(0.3, 0.0))
        still.command((320, 110), DT, altitude_m=1.0, velocity=(0.0, 0.0))
    assert moving.integral == (0.0, 0.0)
    assert still.integral[0] == pytest.approx(60 * DT * 70 / CAMERA.fx)


def test_attitude_history_gives_the_attitude_at_a_frame_stamp():
    from control import AttitudeHistory
    history = AttitudeHistory(keep_ns=100_000_000)
    assert history.at(0) is None
    for i, roll in enumerate([0.0, 0.03, 0.06, -0.03]):
        history.record(i * 33_000_000, (roll, -roll))
    history.record(66_000_000, (9.0, 9.0))     # an out-of-order stamp is ignored
    assert history.at(49_500_000) == pytest.approx((0.045, -0.045))   # halfway between 33 and 66 ms
    assert history.at(99_000_000) == pytest.approx((-0.03, 0.03))     # newest
    assert history.at(200_000_000) == pytest.approx((-0.03, 0.03))
    history.record(250_000_000, (0.1, 0.1))    # older than keep_ns is dropped
    assert history.at(0) == pytest.approx((-0.03, 0.03))
