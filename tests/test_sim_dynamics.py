"""Dynamics fitted to the ARDrone 2.0: step responses, take-off and landing, delays, drift."""

from __future__ import annotations

import math

import numpy as np
import pytest

from control.command import VelocityCommand
from robots.interfaces import FlightState
from robots.sim.dynamics import CommandLink, DroneState, FlightDrift, FlightModel
from robots.sim.simulator import Simulation


def test_tilt_follows_command_with_time_constant(ardrone):
    model = FlightModel(ardrone.dynamics)
    s = DroneState(z=1.0)
    dt = 1 / 1000
    for _ in range(100):   # 0.1 s = one time constant
        model.step(s, VelocityCommand(vx=0.5), dt)
    target = 0.5 * ardrone.dynamics.max_tilt_rad
    assert s.pitch / target == pytest.approx(1 - math.exp(-1), abs=0.01)
    for _ in range(900):
        model.step(s, VelocityCommand(vx=0.5), dt)
    assert s.pitch == pytest.approx(target, rel=1e-3)


def test_velocity_settles_at_tum_ardrone_steady_state(ardrone):
    """v' = 0.58 (17.8 sin(tilt) - v): steady speed 17.8 sin(tilt), time constant 1/0.58 s."""
    model = FlightModel(ardrone.dynamics)
    s = DroneState(z=1.0, yaw=math.radians(30))
    dt = 1 / 120
    steady = 17.8 * math.sin(0.05 * ardrone.dynamics.max_tilt_rad)
    speeds = []
    for i in range(int(20 / dt)):
        model.step(s, VelocityCommand(vx=0.05), dt)
        speeds.append(math.hypot(s.vx, s.vy))
    assert speeds[-1] == pytest.approx(steady, rel=1e-3)
    # After one velocity time constant (plus the short tilt lag) ~63 % of the steady speed.
    tau = 1 / 0.58
    assert speeds[int((tau + 0.1) / dt)] / steady == pytest.approx(1 - math.exp(-1), abs=0.03)
    # Forward in the body frame is along the heading in the world.
    assert math.atan2(s.vy, s.vx) == pytest.approx(math.radians(30), abs=1e-3)


def test_lateral_command_sign(ardrone):
    model = FlightModel(ardrone.dynamics)
    s = DroneState(z=1.0)
    for _ in range(600):
        model.step(s, VelocityCommand(vy=0.2), 1 / 120)
    assert s.vy > 0.1 and abs(s.vx) < 1e-9          # +vy is left (north at yaw 0)
    assert s.roll < 0                                # left needs the left side down


def test_vertical_and_yaw_first_order(ardrone):
    model = FlightModel(ardrone.dynamics)
    s = DroneState(z=1.0)
    tau = ardrone.dynamics.climb_tau_s
    dt = 1 / 1000
    for _ in range(int(tau / dt)):
        model.step(s, VelocityCommand(vz=1.0, yaw_rate=1.0), dt)
    assert s.vz / ardrone.dynamics.max_climb_mps == pytest.approx(1 - math.exp(-1), abs=0.01)
    assert s.yaw_rate == pytest.approx(ardrone.dynamics.max_yaw_rate_rad_s
                                       * (1 - math.exp(-tau / ardrone.dynamics.yaw_tau_s)), rel=0.01)


def test_command_link_delays_and_keeps_order(ardrone):
    link = CommandLink(ardrone.latency, jitter=True, rng=np.random.default_rng(1))
    link.send(0, VelocityCommand(vx=0.1))
    link.send(1_000_000, VelocityCommand(vx=0.2))
    assert link.at(50_000_000) == VelocityCommand()            # nothing yet at 50 ms
    assert link.at(200_000_000) == VelocityCommand(vx=0.2)     # both arrived, in order
    exact = CommandLink(ardrone.latency, jitter=False, rng=np.random.default_rng(1))
    exact.send(0, VelocityCommand(vx=0.3))
    assert exact.at(99_999_999) == VelocityCommand()
    assert exact.at(100_000_000) == VelocityCommand(vx=0.3)


def fly(sim: Simulation, seconds: float, command: VelocityCommand = VelocityCommand()) -> None:
    for _ in range(int(round(seconds * 30))):   # physics only: no frame is read
        sim.drone.send(command)
        sim.step()


def test_takeoff_climbs_to_altitude_and_drifts(paper_scene, ardrone):
    offsets = []
    for seed in range(6):
        sim = Simulation(paper_scene, ardrone, seed=seed, noise="nominal")
        start = (sim.drone.s.x, sim.drone.s.y)
        assert sim.drone.read().navdata.state == FlightState.LANDED
        sim.drone.takeoff()
        fly(sim, 0.5)
        assert sim.drone.read().navdata.state == FlightState.TAKING_OFF
        fly(sim, 2.0)
        nav = sim.drone.read().navdata
        assert nav.state == FlightState.FLYING
        # 1.0 m above the deck it took off from: the deck is 0.35 m above the floor.
        assert sim.drone.s.z == pytest.approx(0.35 + 1.0, abs=1e-6)
        offsets.append(math.hypot(sim.drone.s.x - start[0], sim.drone.s.y - start[1]))
    # 2-10 cm in a random direction (calibrated: the paper's task 1 starts with the
    # marker in view); the first half second of flight drifts a little more
    assert all(0.01 <= o <= 0.15 for o in offsets), offsets
    assert np.std(offsets) > 0.01


def test_altitude_is_measured_above_what_is_below(paper_scene, ardrone):
    sim = Simulation(paper_scene, ardrone, seed=0, noise="none")
    sim.drone.takeoff()
    fly(sim, 3.0)
    assert sim.drone.read().navdata.altitude_m == pytest.approx(1.0, abs=0.05)   # over the deck
    fly(sim, 6.0, VelocityCommand(vx=0.1))
    assert sim.drone.read().navdata.altitude_m == pytest.approx(1.35, abs=0.05)  # over the floor


def test_noise_none_means_no_drift(paper_scene, ardrone):
    sim = Simulation(paper_scene, ardrone, seed=5, noise="none")
    sim.drone.takeoff()
    fly(sim, 10.0)
    start = paper_scene.world.places["start"]
    assert math.hypot(sim.drone.s.x - start.x, sim.drone.s.y - start.y) < 1e-9


def _hover_drift(scene, profile, noise: str, seeds=range(8)) -> list[float]:
    drifts = []
    for seed in seeds:
        sim = Simulation(scene, profile, seed=seed, noise=noise)
        sim.drone.takeoff()
        fly(sim, 2.5)
        x0, y0 = sim.drone.s.x, sim.drone.s.y
        fly(sim, 10.0)
        drifts.append(math.hypot(sim.drone.s.x - x0, sim.drone.s.y - y0))
    return drifts


def test_hover_drifts_by_the_estimator_error_only(paper_scene, ardrone):
    """The firmware holds its optical-flow estimate at zero, so a 10 s hover at nominal
    moves the drone by the estimator's error (centimetres), while the harsh model, whose
    hover ignores the disturbance, wanders several times farther."""
    nominal = np.median(_hover_drift(paper_scene, ardrone, "nominal"))
    harsh = np.median(_hover_drift(paper_scene, ardrone, "harsh"))
    assert 0.005 < nominal < 0.15, nominal
    assert harsh > 3 * nominal, (nominal, harsh)


def test_hover_holds_the_estimate_against_a_steady_disturbance(ardrone):
    """With a constant disturbance and a constant estimator error, the hover that holds
    the estimate settles at ground velocity = -error; the harsh hover (braking the air
    velocity) lets the disturbance through."""
    for holds, expected in ((True, (-0.01, 0.004)), (False, (0.03, -0.02))):
        model = FlightModel(ardrone.dynamics, hover_holds_estimate=holds)
        s = DroneState(z=1.0, vx=0.2, drift_x=0.03, drift_y=-0.02, estimate_error_x=0.01,
                       estimate_error_y=-0.004)
        for _ in range(int(10 / 0.005)):
            model.step(s, VelocityCommand(), 0.005)
        assert s.ground_velocity == pytest.approx(expected, abs=1e-4), holds


def test_hover_navdata_velocity_reads_about_zero(paper_scene, ardrone):
    """What the hover holds at zero is navdata's velocity estimate."""
    sim = Simulation(paper_scene, ardrone, seed=3, noise="nominal")
    sim.drone.takeoff()
    fly(sim, 6.0)
    estimate = []
    for _ in range(90):
        fly(sim, 1 / 30)
        estimate.append(sim.drone.read().navdata.velocity)
    assert np.hypot(*np.mean(estimate, axis=0)) < 0.015   # white noise 0.03 m/s over 90 frames


def test_disturbance_acts_in_commanded_flight(paper_scene, ardrone):
    """The same 8 s leg at the paper's command ends at different places on different
    seeds at nominal drift, and exactly on the line without noise."""
    ends = []
    for seed in range(6):
        sim = Simulation(paper_scene, ardrone, seed=seed, noise="nominal")
        sim.drone.takeoff()
        fly(sim, 2.5)
        y0 = sim.drone.s.y
        fly(sim, 8.0, VelocityCommand(vx=0.05))
        ends.append(sim.drone.s.y - y0)
    assert np.std(ends) > 0.01


def test_drift_parameters_within_profile_ranges(ardrone):
    rng = np.random.default_rng(0)
    calibrated = ardrone.drift["calibrated"]
    draws = [FlightDrift.draw(calibrated, 1.0, rng) for _ in range(500)]
    for field in ("sigma_mps", "correlation_s", "estimator_sigma_mps", "estimator_correlation_s"):
        lo, hi = getattr(calibrated, field)
        assert all(lo - 1e-12 <= getattr(d, field) <= hi + 1e-12 for d in draws), field
    assert all(d.hover_holds_estimate for d in draws)
    harsh = ardrone.drift["harsh"]
    draws = [FlightDrift.draw(harsh, 1.0, rng) for _ in range(2000)]
    assert all(0.02 <= d.sigma_mps <= 0.05 for d in draws)
    assert all(2.0 <= d.correlation_s <= 5.0 for d in draws)
    assert all(0.01 - 1e-12 <= math.hypot(*d.bias) <= 0.03 + 1e-12 for d in draws)
    assert all(0.10 - 1e-12 <= math.hypot(*d.takeoff_offset) <= 0.30 + 1e-12 for d in draws)
    episodes = [d.episode for d in draws if d.episode is not None]
    assert 0.10 <= len(episodes) / len(draws) <= 0.15          # about 1 flight in 8
    # strong enough to push a marker out of a 0.5 m footprint
    assert all(math.hypot(*e.velocity) * e.duration_s >= 0.3 for e in episodes)
    assert not any(d.hover_holds_estimate for d in draws)
    none = FlightDrift.draw(calibrated, 0.0, rng)
    assert none.sigma_mps == 0 and none.bias == (0.0, 0.0) and none.episode is None
    assert none.estimator_sigma_mps == 0


def test_battery_drains_in_flight(paper_scene, ardrone):
    sim = Simulation(paper_scene, ardrone, seed=0, noise="none")
    sim.drone.takeoff()
    fly(sim, 36.0)
    expected = 100.0 - 100.0 * 36.0 / ardrone.battery.flight_time_s
    assert sim.drone.read().navdata.battery_pct == pytest.approx(expected, abs=0.2)


def test_commands_are_ignored_while_landed(paper_scene, ardrone):
    sim = Simulation(paper_scene, ardrone, seed=0, noise="none")
    x0 = sim.drone.s.x
    fly(sim, 2.0, VelocityCommand(vx=1.0))
    assert sim.drone.s.x == x0 and sim.drone.state == FlightState.LANDED


def test_zero_command_is_firmware_hover_that_brakes(ardrone):
    """ardrone_autonomy sends hover mode for an all-zero cmd_vel: the firmware brakes on its
    optical flow, so the air velocity decays with hover_tau_s instead of the free 1/0.58 s."""
    model = FlightModel(ardrone.dynamics)
    s = DroneState(z=1.0, yaw=0.4)
    for _ in range(int(15 * 120)):
        model.step(s, VelocityCommand(vx=0.05), 1 / 120)
    v0 = math.hypot(s.vx, s.vy)
    for _ in range(int(ardrone.dynamics.hover_tau_s * 120)):
        model.step(s, VelocityCommand(), 1 / 120)
    # within one hover time constant (plus the tilt lag) most of the speed is gone
    assert math.hypot(s.vx, s.vy) < 0.5 * v0
    for _ in range(int(3 * 120)):
        model.step(s, VelocityCommand(), 1 / 120)
    assert math.hypot(s.vx, s.vy) < 0.01 * v0
