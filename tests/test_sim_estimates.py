"""The estimate-noise models (robots.estimation, robots.sim.estimates; issue 31): each
model's draws against its configured values, seeded determinism and independent streams,
the bundled levels other than `real` flying exactly as before the models, bad profile
values refused in one sentence naming the field, and the model recorded in the log."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from logs.reader import log_info
from mission.estimate_draws import heading_growth
from mission.missions import sim_mission
from mission.recording import record_mission
from mission.testing import assert_replays
import robots
from robots.estimation import EXACT, EstimateModel
from robots.interfaces import CoBotState, FlightState, Pose2D
from robots.profiles import NOISE_LEVELS, load_profile, parse_profile
from robots.schema import ConfigError, load_yaml
from robots.sim.estimates import AirframeTruth, AttitudeEstimate, LocalisationError
from robots.sim.simulator import Scene, Simulation
from simworld import fingerprint, make_world

ARDRONE2 = load_profile("ardrone2")
REAL_MODEL = ARDRONE2.noise_level("real").estimation   # the model `real` flies (ardrone_v3)
REAL = ARDRONE2.estimate_model_for(ARDRONE2.noise_level("real"))
# sha256 prefixes of 150 ticks of navdata, CoBot status, truth and frames (the fingerprint
# of simworld), computed on the commit before the estimate models (821049a): the bundled levels
# must keep flying bit for bit as they did.
BEFORE_THE_MODELS = {"none": "e02fbb8f43b1fbeb", "nominal": "6906a5904d085927", "harsh": "2d78e68e0a255f3a"}


@pytest.fixture(scope="module")
def scene() -> Scene:
    return Scene.build(make_world())


# The bundled levels -----------------------------------------------------------------------
@pytest.mark.parametrize("level", NOISE_LEVELS)
def test_the_bundled_levels_fly_exactly_as_before_the_models(scene, level):
    sim = Simulation(scene, ARDRONE2, seed=5, noise=level)
    assert sim.estimates.name == EXACT and sim.estimates.model.exact
    assert sim.estimates.attitude is None and sim.estimates.localisation is None and sim.estimates.airframe is None
    assert sim.drone.dynamics is ARDRONE2.dynamics
    assert fingerprint(sim) == BEFORE_THE_MODELS[level]


def test_real_changes_the_estimates_but_no_other_stream(scene):
    nominal = Simulation(scene, ARDRONE2, seed=5, noise="nominal")
    real = Simulation(scene, ARDRONE2, seed=5, noise="real")
    # The drift, link and video draws are the nominal level's: the models have their own streams.
    assert real.drone.drift == nominal.drone.drift
    assert real.drone.video_delay_ns == nominal.drone.video_delay_ns
    assert real.faults.to_json() == nominal.faults.to_json()
    assert real.estimates.airframe is not None and real.drone.dynamics != ARDRONE2.dynamics
    assert fingerprint(real) != BEFORE_THE_MODELS["nominal"]


def test_the_same_seed_gives_the_same_estimates_and_another_seed_others(scene):
    a = fingerprint(Simulation(scene, ARDRONE2, seed=7, noise="real"))
    b = fingerprint(Simulation(scene, ARDRONE2, seed=7, noise="real"))
    c = fingerprint(Simulation(scene, ARDRONE2, seed=8, noise="real"))
    assert a == b != c


def test_navdata_reports_the_estimate_and_the_cobot_its_localisation(scene):
    sim = Simulation(scene, ARDRONE2, seed=3, noise="real")
    sim.drone.takeoff()
    sim.run_for(5.0)
    nav = sim.drone.read().navdata
    s = sim.drone.s
    assert nav.attitude != (s.roll, s.pitch, s.yaw)
    assert abs(math.remainder(nav.attitude[2] - s.yaw, math.tau)) < 0.2
    reported = sim.cobot.read().pose
    assert reported != sim.cobot.pose and math.dist((reported.x, reported.y), (sim.cobot.pose.x, sim.cobot.pose.y)) < 0.3


# Each model's statistics ------------------------------------------------------------------
def test_attitude_white_noise_and_bias_match_the_model():
    model = EstimateModel(attitude_sigma_rad=0.002, attitude_bias_rad=(0.004, 0.008), yaw_sigma_rad=0.003)
    est = AttitudeEstimate(model, np.random.default_rng(1))
    assert all(0.004 <= abs(b) <= 0.008 for b in est.tilt_bias)
    samples = np.array([est.estimate(0.1, -0.05, 1.0) for _ in range(20000)])
    assert np.mean(samples[:, 0]) - 0.1 == pytest.approx(est.tilt_bias[0], abs=1e-4)
    assert np.mean(samples[:, 1]) + 0.05 == pytest.approx(est.tilt_bias[1], abs=1e-4)
    assert np.std(samples[:, 0]) == pytest.approx(0.002, rel=0.03)
    assert np.std(samples[:, 2]) == pytest.approx(0.003, rel=0.03)
    assert np.mean(samples[:, 2]) == pytest.approx(1.0, abs=1e-4)     # no yaw error without a gyro bias


def test_the_gyro_bias_random_walks_at_the_configured_rate_and_integrates_into_yaw():
    walk, dt, steps = 0.0005, 1 / 120, 2400            # 20 s
    biases, errors = [], []
    for seed in range(300):
        est = AttitudeEstimate(EstimateModel(gyro_bias_walk_rad_s=walk), np.random.default_rng(seed))
        for _ in range(steps):
            est.step(dt)
        biases.append(est.gyro_bias)
        errors.append(est.yaw_error)
    # A random walk from zero: sd walk * sqrt(T); its integral: sd walk * T^1.5 / sqrt(3).
    t = steps * dt
    assert np.std(biases) == pytest.approx(walk * math.sqrt(t), rel=0.12)
    assert np.std(errors) == pytest.approx(walk * t ** 1.5 / math.sqrt(3), rel=0.12)


def test_a_constant_gyro_bias_drifts_the_yaw_linearly():
    est = AttitudeEstimate(EstimateModel(gyro_bias_rad_s=(0.001, 0.001)), np.random.default_rng(2))
    for _ in range(1200):
        est.step(1 / 120)
    assert abs(est.yaw_error) == pytest.approx(0.001 * 10.0, rel=1e-9)


def _hover_turns(scene, model: EstimateModel) -> tuple[float, float, float]:
    """Fly `model` as `real`'s: the gyro's signed bias, then how far navdata's yaw and the
    true yaw turn over 8 s of hover after take-off (2 s) and 3 s of hover."""
    profile = dataclasses.replace(ARDRONE2, estimation={**ARDRONE2.estimation, REAL_MODEL: model})
    sim = Simulation(scene, profile, seed=1, noise="real")
    signed = sim.estimates.attitude.gyro_bias
    sim.drone.takeoff()
    sim.run_for(5.0)
    nav0, true0 = sim.drone.read().navdata.attitude[2], sim.drone.s.yaw
    sim.run_for(8.0)
    return (signed, math.remainder(sim.drone.read().navdata.attitude[2] - nav0, math.tau),
            math.remainder(sim.drone.s.yaw - true0, math.tau))


@pytest.mark.parametrize("loop_on_gyro", [True, False])
def test_the_yaw_loop_holds_the_gyro_so_a_biased_gyro_turns_the_airframe_not_the_report(scene, loop_on_gyro):
    """The firmware's yaw loop holds the rate its gyro measures: in hover with a biased gyro
    the drone truly turns at minus the bias while navdata's yaw holds still (ardrone_v2).
    Without the loop on the gyro (ardrone_v1) the airframe holds and the report drifts."""
    bias = 0.01
    signed, nav_turn, true_turn = _hover_turns(
        scene, EstimateModel(version=2, gyro_bias_rad_s=(bias, bias), yaw_loop_on_gyro=loop_on_gyro))
    assert abs(signed) == bias
    if loop_on_gyro:
        assert true_turn == pytest.approx(-signed * 8.0, rel=0.01)
        assert abs(nav_turn) < 1e-3 * bias * 8.0
    else:
        assert true_turn == 0.0
        assert nav_turn == pytest.approx(signed * 8.0, rel=0.01)


def test_with_the_yaw_loop_and_a_fused_heading_the_report_follows_the_turning_airframe(scene):
    """ardrone_v3: the yaw loop still turns the airframe at minus the bias, but the
    magnetometer fusion pulls the estimate toward the true heading, so navdata's yaw follows
    the turn to within bias * tau (the fusion's steady lag) instead of holding still."""
    bias, tau = 0.01, 2.0
    signed, nav_turn, true_turn = _hover_turns(
        scene, EstimateModel(version=3, gyro_bias_rad_s=(bias, bias), yaw_loop_on_gyro=True, heading_fusion_s=tau))
    assert true_turn == pytest.approx(-signed * 8.0, rel=0.01)
    assert abs(nav_turn - true_turn) < bias * tau
    assert abs(nav_turn) > 0.5 * bias * 8.0


def test_the_real_levels_heading_error_stays_bounded_over_a_long_mission_where_the_gyro_alone_drifts():
    """ardrone_v3 (the `real` level) fuses the magnetometer: after 10 minutes its heading
    error is still a few degrees (measured over 200 seeds at dt 1/120: median 3.2, p95 8.4),
    where ardrone_v2's unbounded random walk has gone far (median 184 deg)."""
    v2, v3 = ARDRONE2.estimation["ardrone_v2"], ARDRONE2.estimate_model_for(ARDRONE2.noise_level("real"))
    assert v3.fused_heading and not v2.fused_heading
    # 40 seeds at dt 0.05 s (the model's steps are exact for any dt; 1/120 s would take minutes)
    bounded = heading_growth("ardrone2", REAL_MODEL, 40, (20.0, 600.0), dt=0.05)
    unbounded = heading_growth("ardrone2", "ardrone_v2", 40, (600.0,), dt=0.05)
    assert bounded[600.0][1] < 12.6                   # p95: 1.5x the measured
    assert bounded[600.0][0] < 5.0                    # median
    assert unbounded[600.0][0] > 60.0
    # ...and a 20 s flight, the paper's tasks, sees what v2 gave it: about a degree.
    assert bounded[20.0][0] < 2.0


def _odometry_over_truth(seed: int) -> float:
    """A 3 m forward leg under `real`: the odometry's distance over the true one, minus 1."""
    from behaviours import FlyLeg, Land, TakeOff
    from mission.bt import Sequence
    tree = Sequence([TakeOff(altitude=1.0), FlyLeg(direction="forward", distance=3.0), Land()])
    mission = sim_mission(tree, make_world(), seed=seed, noise="real")
    flying = []
    mission.runner.observers.append(lambda tick: flying.append((tick.truth.drone.x, tick.truth.drone.y,
                                                                tick.context.odometry_position))
                                    if tick.observation.navdata.state == FlightState.FLYING else None)
    mission.run()
    (x0, y0, o0), (x1, y1, o1) = flying[0], flying[-1]
    return math.dist(o0, o1) / math.dist((x0, y0), (x1, y1)) - 1.0


def test_the_yaw_estimates_noise_costs_the_odometry_no_steps():
    """The runner leaves out the odometry step of a frame pair the drone turned across; the
    yaw estimate's white noise (0.2 deg a sample) once passed for turning one tick in
    twelve, and the odometry read a 3 m leg 7-10 % short. Now an uncommanded change under
    2 deg is noise: measured over these seeds 0.1-1.2 % short, as under nominal."""
    errors = [_odometry_over_truth(seed) for seed in range(4)]
    assert max(abs(e) for e in errors) < 0.02, errors


def test_heading_jumps_come_at_the_configured_rate_and_sizes():
    model = EstimateModel(heading_jump_rate_per_s=0.5, heading_jump_rad=(0.02, 0.1))
    est = AttitudeEstimate(model, np.random.default_rng(4))
    sizes, before = [], 0.0
    for _ in range(120 * 400):                       # 400 s: 200 jumps expected
        est.step(1 / 120)
        if est.yaw_error != before:
            sizes.append(abs(est.yaw_error - before))
            before = est.yaw_error
    assert est.jumps == len(sizes)
    assert abs(est.jumps - 200) < 3 * math.sqrt(200)
    assert min(sizes) >= 0.02 - 1e-12 and max(sizes) <= 0.1 + 1e-12
    assert np.mean(sizes) == pytest.approx(0.06, abs=0.006)


def test_the_attitude_is_quantised_as_the_tello_sends_it():
    tello = load_profile("tello")
    model = tello.estimate_model_for(tello.noise_level("real"))
    est = AttitudeEstimate(model, np.random.default_rng(0))
    for value in est.estimate(0.1234, -0.0567, 2.0):
        steps = value / math.radians(1)
        assert steps == pytest.approx(round(steps), abs=1e-3)   # whole degrees (Tello SDK 2.0)


def test_cobot_localisation_per_stop_and_slowly_varying():
    model = EstimateModel(cobot_stop_sigma_m=0.03, cobot_stop_sigma_rad=0.035, cobot_drift_sigma_m=0.02,
                          cobot_drift_sigma_rad=0.01, cobot_drift_correlation_s=10.0)
    loc = LocalisationError(model, np.random.default_rng(5))
    dt, offsets, slow = 1 / 120, [], []
    for i in range(120 * 2000):
        arrived = i % 600 == 0                      # an arrival every 5 s
        loc.step(dt, arrived)
        if arrived:
            offsets.append(loc.stop_offset)
        if i % 120 == 0:
            slow.append(loc.slow)
    offsets, slow = np.array(offsets), np.array(slow)
    assert loc.stops == len(offsets) + 1
    assert np.std(offsets[:, 0]) == pytest.approx(0.03, rel=0.08)
    assert np.std(offsets[:, 2]) == pytest.approx(0.035, rel=0.08)
    assert np.std(slow[:, 1]) == pytest.approx(0.02, rel=0.2)
    assert np.std(slow[:, 2]) == pytest.approx(0.01, rel=0.2)
    # Correlated over its time constant: the autocorrelation at 10 s lag is about 1/e.
    x = slow[:, 0] - slow[:, 0].mean()
    assert np.dot(x[:-10], x[10:]) / np.dot(x, x) == pytest.approx(math.exp(-1), abs=0.12)
    # A stop's offset holds between arrivals.
    held = loc.stop_offset
    loc.step(dt, False)
    assert loc.stop_offset == held
    pose = loc.apply(Pose2D(1.0, 2.0, 0.5))
    assert (pose.x - 1.0, pose.y - 2.0) == pytest.approx(loc.error[:2])


def test_the_cobot_draws_a_new_offset_when_it_arrives(scene):
    sim = Simulation(scene, ARDRONE2, seed=2, noise="real")
    first = sim.estimates.localisation.stop_offset
    sim.cobot.navigate_to("b")
    while sim.cobot.state == CoBotState.MOVING:
        sim.step()
    assert sim.estimates.localisation.stops == 2 and sim.estimates.localisation.stop_offset != first


def test_the_airframe_differs_from_the_speed_model_by_the_configured_spread():
    model = EstimateModel(speed_gain_sigma=0.05, speed_drag_sigma=0.05)
    draws = [AirframeTruth.draw(ARDRONE2.dynamics, model, np.random.default_rng(s)) for s in range(2000)]
    gains = np.array([d.gain_scale for d in draws])
    assert np.std(gains) == pytest.approx(0.05, rel=0.08) and abs(np.mean(gains) - 1) < 0.005
    assert np.std([d.drag_scale for d in draws]) == pytest.approx(0.05, rel=0.08)
    d = draws[0]
    assert d.dynamics.velocity_gain_mps == pytest.approx(ARDRONE2.dynamics.velocity_gain_mps * d.gain_scale)
    assert d.dynamics.max_tilt_rad == ARDRONE2.dynamics.max_tilt_rad       # only gain and drag move


# The profile ---------------------------------------------------------------------------
def _profile_data() -> dict:
    return copy.deepcopy(load_yaml(Path(robots.__file__).parent / "platforms" / "ardrone2.yaml"))


@pytest.mark.parametrize("edit, field", [
    (lambda d: d["estimation"]["ardrone_v1"].update(yaw_sigma_rad=3.5), "yaw_sigma_rad"),
    (lambda d: d["estimation"]["ardrone_v1"].update(heading_jump_rad=[0.1, 0.01]), "heading_jump_rad"),
    (lambda d: d["estimation"]["ardrone_v1"].update(cobot_stop_sigma_m=-0.1), "cobot_stop_sigma_m"),
    (lambda d: d["estimation"]["ardrone_v1"].update(gyro_bias_walk=0.1), "gyro_bias_walk"),
    (lambda d: d["estimation"]["ardrone_v1"].pop("version"), "version"),
    (lambda d: d["estimation"]["ardrone_v2"].update(yaw_loop_on_gyro="yes"), "yaw_loop_on_gyro"),
    (lambda d: d["estimation"]["ardrone_v3"].update(heading_fusion_s=0), "magnetometer_sigma_rad"),
    (lambda d: d["estimation"]["ardrone_v3"].update(gyro_bias_correlation_s=0.1), "gyro_bias_correlation_s"),
    (lambda d: d["noise"]["real"].update(estimation="ardrone_v9"), "estimation"),
    (lambda d: d["estimation"].update(exact={"version": 1, "yaw_sigma_rad": 0.01}), "exact"),
])
def test_a_bad_estimation_value_is_one_sentence_naming_the_field(edit, field):
    data = _profile_data()
    edit(data)
    with pytest.raises(ConfigError) as caught:
        parse_profile(data, "p.yaml")
    message = str(caught.value)
    assert field in message and "p.yaml" in message and "\n" not in message


def test_a_profile_from_before_the_models_flies_exact_estimates():
    data = _profile_data()
    del data["estimation"]
    del data["noise"]["real"]
    profile = parse_profile(data, "old.yaml")
    assert list(profile.estimation) == [EXACT]
    assert all(profile.estimate_model_for(level).exact for level in profile.noise.values())


# The log -------------------------------------------------------------------------------
@pytest.mark.parametrize("noise, model, version", [("real", "ardrone_v3", 3), ("nominal", EXACT, 1)])
def test_the_log_records_the_model_and_a_real_log_replays(tmp_path, noise, model, version):
    path = tmp_path / f"{noise}.mcap"
    mission = sim_mission("forward_search", "office", seed=4, noise=noise, time_limit_s=6.0)
    record_mission(mission, path)
    estimation = json.loads(log_info(path).metadata["cosearch.run"]["estimation"])
    assert estimation["model"] == model and estimation["version"] == version
    assert ("gain_scale" in estimation) == (noise == "real")
    if noise == "real":
        assert estimation["gain_scale"] == mission.sim.estimates.airframe.gain_scale
        assert_replays(path)
