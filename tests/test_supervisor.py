"""The safety supervisor: watchdog, link loss, battery, geofence; and its place in the runner."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from py_trees.behaviour import Behaviour
from py_trees.common import Status

from control import VelocityCommand
from mission.config import parse_config
from mission.hardware import FixedCoBot, HardwareBackend
from mission.supervisor import Geofence, SafetyLimits, SafetySupervisor
from robots.interfaces import Drone, FlightState, LinkStatus, NavData, Observation
from robots.schema import ConfigError


class FakeDrone(Drone):
    """Records what it is told; navdata and link ages are set by the test."""

    def __init__(self) -> None:
        self.sent: list[tuple[float, VelocityCommand]] = []
        self.landed_calls = 0
        self.state = FlightState.FLYING
        self.battery = 80.0
        self.altitude = 1.0
        self.link_status = LinkStatus()

    def takeoff(self) -> None:
        self.state = FlightState.FLYING

    def land(self) -> None:
        self.landed_calls += 1
        self.state = FlightState.LANDED

    def send(self, command: VelocityCommand) -> None:
        self.sent.append((time.monotonic(), command))

    def read(self) -> Observation:
        return Observation(np.zeros((360, 640, 3), np.uint8), 0, NavData(self.altitude, self.battery, self.state))

    def link(self) -> LinkStatus:
        return self.link_status


class ManualClock:
    def __init__(self) -> None:
        self.ns = 0

    def __call__(self) -> int:
        return self.ns

    def at(self, seconds: float) -> None:
        self.ns = int(seconds * 1e9)


def make(limits: SafetyLimits | None = None):
    drone, clock, events = FakeDrone(), ManualClock(), []
    sup = SafetySupervisor(drone, limits or SafetyLimits(), clock,
                           lambda stamp, node, text, level: events.append((stamp, node, text, level)))
    return sup, drone, clock, events


FORWARD = VelocityCommand(vx=0.5)


def test_watchdog_hovers_once_after_the_command_timeout():
    sup, drone, clock, events = make()
    sup.sent(0)
    clock.at(0.25)
    sup.check_watchdog()
    assert drone.sent == []
    clock.at(0.31)
    sup.check_watchdog()
    assert [c for _, c in drone.sent] == [VelocityCommand.hover()]
    assert events[-1][1] == "supervisor" and "watchdog" in events[-1][2]
    clock.at(0.6)
    sup.check_watchdog()
    assert len(drone.sent) == 1          # one hover per silence, not a flood
    sup.sent(clock.ns)
    clock.at(1.0)
    sup.check_watchdog()
    assert len(drone.sent) == 2          # a new silence hovers again


def test_link_loss_hovers_then_lands_after_the_grace_period():
    sup, drone, clock, events = make(SafetyLimits(link_timeout_s=1.0, link_grace_s=2.0))
    obs = drone.read()
    assert sup.review(obs, FORWARD, "FlyLeg").command == FORWARD
    drone.link_status = LinkStatus(navdata_age_s=1.2, video_age_s=0.1)
    clock.at(1.0)
    verdict = sup.review(obs, FORWARD, "FlyLeg")
    assert verdict.command.is_hover and verdict.source == "supervisor" and verdict.abort is None
    assert "link lost: no navdata" in events[-1][2]
    clock.at(2.9)
    assert sup.review(obs, FORWARD, "FlyLeg").abort is None
    assert drone.landed_calls == 0
    clock.at(3.1)
    verdict = sup.review(obs, FORWARD, "FlyLeg")
    assert verdict.abort is not None and "link lost" in verdict.abort
    assert drone.landed_calls == 1
    assert events[-1][3] == "error"


def test_link_restored_within_the_grace_period_hands_control_back():
    sup, drone, clock, events = make()
    obs = drone.read()
    drone.link_status = LinkStatus(video_age_s=1.5)
    assert sup.review(obs, FORWARD, "FlyLeg").command.is_hover
    drone.link_status = LinkStatus()
    clock.at(1.0)
    verdict = sup.review(obs, FORWARD, "FlyLeg")
    assert verdict.command == FORWARD and verdict.source == "FlyLeg"
    assert events[-1][2] == "link restored"


def test_battery_low_raises_the_flag_once_and_critical_lands():
    sup, drone, clock, events = make(SafetyLimits(battery_low_pct=20, battery_critical_pct=8))
    drone.battery = 25
    sup.review(drone.read(), FORWARD, "FlyLeg")
    assert not sup.battery_low
    drone.battery = 19
    sup.review(drone.read(), FORWARD, "FlyLeg")
    sup.review(drone.read(), FORWARD, "FlyLeg")
    assert sup.battery_low
    assert sum("battery low" in e[2] for e in events) == 1
    drone.battery = 7
    verdict = sup.review(drone.read(), FORWARD, "FlyLeg")
    assert verdict.abort is not None and "battery critical" in verdict.abort
    assert drone.landed_calls == 1


def test_geofence_removes_the_outward_part_of_a_command():
    sup, drone, _, events = make(SafetyLimits(geofence=Geofence(radius_m=2.0, land_margin_m=0.5)))
    obs = drone.read()
    inside = sup.review(obs, VelocityCommand(vx=0.5, vy=0.2), "FlyLeg", position=(1.0, 0.0))
    assert inside.command == VelocityCommand(vx=0.5, vy=0.2)
    outside = sup.review(obs, VelocityCommand(vx=0.5, vy=0.2), "FlyLeg", position=(2.2, 0.0))
    assert outside.source == "supervisor"
    assert outside.command.vx == 0.0 and outside.command.vy == pytest.approx(0.2)   # along the fence stays
    inward = sup.review(obs, VelocityCommand(vx=-0.5), "FlyLeg", position=(2.2, 0.0))
    assert inward.command == VelocityCommand(vx=-0.5)      # going back in is allowed
    assert any("geofence: outside" in e[2] for e in events)
    beyond = sup.review(obs, VelocityCommand(vx=0.5), "FlyLeg", position=(0.0, 2.6))
    assert beyond.abort is not None and "geofence" in beyond.abort and drone.landed_calls == 1


def test_geofence_altitude_ceiling():
    sup, drone, _, _ = make(SafetyLimits(geofence=Geofence(max_altitude_m=1.5)))
    drone.altitude = 1.6
    verdict = sup.review(drone.read(), VelocityCommand(vx=0.3, vz=0.8), "CentreOnMarker")
    assert verdict.command == VelocityCommand(vx=0.3, vz=0.0)
    down = sup.review(drone.read(), VelocityCommand(vz=-0.5), "CentreOnMarker")
    assert down.command == VelocityCommand(vz=-0.5)


def test_odometry_lost_in_flight_for_its_limit_lands():
    sup, drone, clock, events = make(SafetyLimits(odometry_lost_s=3.0, odometry_min_quality=0.3))
    obs = drone.read()
    assert sup.review(obs, FORWARD, "FlyLeg", odometry_quality=0.1).abort is None
    clock.at(2.0)
    assert sup.review(obs, FORWARD, "FlyLeg", odometry_quality=0.0).abort is None     # no step: 0
    clock.at(2.5)
    assert sup.review(obs, FORWARD, "FlyLeg", odometry_quality=None).abort is None    # no frame: no evidence
    clock.at(3.0)
    verdict = sup.review(obs, FORWARD, "FlyLeg", odometry_quality=0.2)
    assert verdict.abort is not None and verdict.abort.startswith("visual odometry lost")
    assert drone.landed_calls == 1 and events[-1][3] == "error"


def test_one_reliable_odometry_step_restarts_the_count_and_the_ground_does_not_count():
    sup, drone, clock, _ = make(SafetyLimits(odometry_lost_s=3.0))
    obs = drone.read()
    sup.review(obs, FORWARD, "FlyLeg", odometry_quality=0.1)
    clock.at(2.9)
    sup.review(obs, FORWARD, "FlyLeg", odometry_quality=0.9)       # the floor is back in view
    clock.at(5.0)
    assert sup.review(obs, FORWARD, "FlyLeg", odometry_quality=0.1).abort is None
    clock.at(7.9)
    assert sup.review(obs, FORWARD, "FlyLeg", odometry_quality=0.1).abort is None
    drone.state = FlightState.LANDED                               # on the deck it does not count
    clock.at(20.0)
    assert sup.review(drone.read(), FORWARD, "FlyLeg", odometry_quality=0.0).abort is None
    off, drone2, clock2, _ = make(SafetyLimits(odometry_lost_s=0.0))    # 0: the rule is off
    off.review(drone2.read(), FORWARD, "FlyLeg", odometry_quality=0.0)
    clock2.at(60.0)
    assert off.review(drone2.read(), FORWARD, "FlyLeg", odometry_quality=0.0).abort is None


def test_a_drone_that_left_the_floor_lands_instead_of_flying_on_blind():
    # Found by the Tello with 0.2 s of video latency overshooting home off the floor's edge
    # (before CentreOnMarker's arrival brake): reversing on odometry that measured only camera
    # noise there, it flew on for the rest of the mission and ended 540 m away. Here a 6 m
    # leg backward leaves the paper's 6 x 4 m floor on purpose. Without the rule the leg
    # "closed" on that odometry after 57 s, 13.4 m from the pad, and the mission reported
    # success (measured); with it the drone lands after 3 s over the void.
    from behaviours import FlyLeg, Land, TakeOff
    from mission.bt import Sequence
    from mission.missions import sim_mission

    tree = Sequence([TakeOff(), FlyLeg(direction="back", distance=6.0), Land()])
    result = sim_mission(tree, "paper", seed=0).run()
    assert result.status == "aborted" and "visual odometry lost" in result.reason, result.reason
    assert result.landed and result.landing_error_m < 6.0 and result.mission_time_s < 30.0


def test_safety_section_of_the_mission_config():
    config = parse_config({"markers": {"target": {"colour": "pink"}},
                           "safety": {"battery_low_pct": 30, "geofence": {"radius_m": 4}}}, "m.yaml")
    assert config.safety.battery_low_pct == 30
    assert config.safety.geofence == Geofence(radius_m=4.0)
    with pytest.raises(ConfigError, match=r"m.yaml: safety.geofence: expected radius_m and/or max_altitude_m"):
        parse_config({"markers": {}, "safety": {"geofence": {}}}, "m.yaml")
    with pytest.raises(ConfigError, match=r"m.yaml: safety.*battery_critical_pct <= battery_low_pct"):
        parse_config({"markers": {}, "safety": {"battery_low_pct": 10, "battery_critical_pct": 15}}, "m.yaml")
    assert parse_config({"markers": {}, "safety": {"odometry_lost_s": 0}}, "m.yaml").safety.odometry_lost_s == 0
    with pytest.raises(ConfigError, match=r"m.yaml: safety.odometry_min_quality"):
        parse_config({"markers": {}, "safety": {"odometry_min_quality": 2}}, "m.yaml")
    with pytest.raises(ConfigError, match=r"safety.*unknown|safety.*watchdog"):
        parse_config({"markers": {}, "safety": {"watchdog": 1}}, "m.yaml")


# In the runner ------------------------------------------------------------------------------
class StallOnce(Behaviour):
    """Issues a forward command every tick; on tick 3 blocks for `stall_s` (a stuck leaf)."""

    def __init__(self, stall_s: float, ticks: int) -> None:
        super().__init__("StallOnce")
        self.stall_s, self.ticks, self.count = stall_s, ticks, 0

    def update(self) -> Status:
        import py_trees
        self.count += 1
        if self.count == 3:
            time.sleep(self.stall_s)
        py_trees.blackboard.Blackboard.set("/cmd_vel", (FORWARD, self.name))
        return Status.SUCCESS if self.count >= self.ticks else Status.RUNNING


def _context(drone):
    from mission.config import load_config
    from mission.missions import build_context
    from robots.profiles import load_profile

    context, _ = build_context(load_config(), load_profile("ardrone2"), drone, FixedCoBot())
    return context


def test_a_stuck_tick_on_a_live_backend_is_caught_by_the_watchdog_thread():
    from mission.runner import MissionRunner

    drone = FakeDrone()
    backend = HardwareBackend(drone, FixedCoBot(), frame_rate=30.0)
    runner = MissionRunner(StallOnce(0.6, 8), _context(drone), backend)
    result = runner.run()
    assert result.status == "succeeded"
    hovers = [(t, c) for t, c in drone.sent if c.is_hover]
    forwards = [t for t, c in drone.sent if c == FORWARD]
    # The stall begins after the 2nd forward; the watchdog hovers about 0.3 s later, while
    # the tick is still stuck (before the 3rd forward).
    assert hovers and forwards[1] < hovers[0][0] < forwards[2]
    assert 0.25 <= hovers[0][0] - forwards[1] <= 0.55
    assert any(e.node == "supervisor" and "watchdog" in e.text for e in runner.context.events)


def test_a_supervisor_landing_ends_the_mission_as_aborted():
    from mission.runner import MissionRunner

    drone = FakeDrone()
    drone.link_status = LinkStatus(navdata_age_s=9.0, video_age_s=9.0)
    backend = HardwareBackend(drone, FixedCoBot(), frame_rate=50.0)
    runner = MissionRunner(StallOnce(0.0, 10_000), _context(drone), backend,
                           safety=SafetyLimits(link_timeout_s=0.5, link_grace_s=0.2))
    result = runner.run()
    assert result.status == "aborted" and result.reason.startswith("supervisor: link lost")
    assert drone.landed_calls >= 1 and drone.state == FlightState.LANDED
    # While the link was lost nothing but hover went out.
    assert all(c.is_hover for _, c in drone.sent[1:])


def test_geofence_holds_a_simulated_forward_search_inside_its_radius():
    from mission.config import load_config
    from mission.missions import sim_mission

    config = load_config()
    fence = Geofence(radius_m=1.0, land_margin_m=0.6)
    config = config.with_overrides(safety=SafetyLimits(geofence=fence), mission_time_s=25.0)
    mission = sim_mission("forward_search", "paper", seed=3, config=config)
    takeoff: list[tuple[float, float]] = []
    distance: list[float] = []

    def watch(tick):
        if tick.observation.navdata.state == FlightState.FLYING:
            xy = (tick.truth.drone.x, tick.truth.drone.y)
            takeoff[:] = takeoff or [xy]
            distance.append(math.dist(xy, takeoff[0]))

    mission.runner.observers.append(watch)
    result = mission.run()
    assert result.status in ("timeout", "not_found", "failed", "aborted")    # the target is 2 m out
    assert max(distance) < fence.radius_m + fence.land_margin_m + 0.15
    assert any(e["node"] == "supervisor" and "geofence" in e["text"] for e in result.events)
