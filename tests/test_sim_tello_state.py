"""The simulated Tello's state string (issue 31): under `real` (tello_v2) navdata carries
what the Tello's SDK state string carries, at its resolution (whole dm/s along the
power-on heading, whole cm of ToF, whole % and degrees) and its rate (a packet every
100 ms), the same values robots/tello/state.py would hand the mission; the Tello's other
levels, and tello_v1, fly bit for bit as before; bad state-string values in a profile are
one sentence naming the field."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path

import pytest

from control.command import VelocityCommand
from logs.reader import log_info
from mission.missions import sim_mission
from mission.recording import record_mission
from mission.testing import assert_replays
import robots
from robots.interfaces import FlightState
from robots.profiles import load_profile, parse_profile
from robots.schema import ConfigError, load_yaml
from robots.sim.simulator import Scene, Simulation
from robots.tello.state import TelloState, navdata_from_state
from simworld import fingerprint, make_world

TELLO = load_profile("tello")
# sha256 prefixes of simworld's fingerprint (seed 5), computed on the
# commit before the state-string fields (4cf57f1): the Tello's levels other than `real`,
# and `real` as tello_v1 flew it, must not move.
BEFORE_THE_STATE_STRING = {"none": "82fe4b88fb46fdbe", "nominal": "f917c55f7dad85c6",
                           "harsh": "73f7439efd839cca", "tello_v1": "3e1ca36a210439ef"}


@pytest.fixture(scope="module")
def scene() -> Scene:
    return Scene.build(make_world())


def _flown(scene: Scene, seconds: float, seed: int = 3) -> tuple[Simulation, list]:
    """A `real` Tello flying a turning, sideways-drifting leg: (simulation, [(navdata, truth yaw)] per tick)."""
    sim = Simulation(scene, TELLO, seed=seed, noise="real")
    sim.drone.takeoff()
    ticks = []
    for t in range(int(seconds * TELLO.camera.frame_rate)):
        ticks.append((sim.drone.read().navdata, sim.drone.s.yaw))
        sim.drone.send(VelocityCommand(0.3, 0.1, 0.0, 0.3 if t % 90 < 45 else -0.2))
        sim.step()
    return sim, ticks


@pytest.mark.parametrize("level", ["none", "nominal", "harsh"])
def test_the_tellos_other_levels_fly_exactly_as_before(scene, level):
    sim = Simulation(scene, TELLO, seed=5, noise=level)
    assert sim.estimates.model.exact and sim.drone.state_string is None
    assert fingerprint(sim) == BEFORE_THE_STATE_STRING[level]


def test_tello_v1_flies_exactly_as_before(scene):
    level = dataclasses.replace(TELLO.noise["real"], estimation="tello_v1")
    profile = dataclasses.replace(TELLO, noise={**TELLO.noise, "real": level})
    sim = Simulation(scene, profile, seed=5, noise="real")
    assert sim.drone.state_string is None           # tello_v1 sets no state-string field
    assert fingerprint(sim) == BEFORE_THE_STATE_STRING["tello_v1"]


def _whole(value: float, quantum: float) -> bool:
    return abs(value / quantum - round(value / quantum)) < 1e-6


def test_the_real_tello_reports_its_state_string_at_the_sdks_resolution(scene):
    sim, ticks = _flown(scene, 6.0)
    yaw0 = sim.drone.state_string.yaw0
    flying = [nav for nav, _ in ticks if nav.state == FlightState.FLYING]
    assert len(flying) > 100
    for nav in flying:
        assert _whole(nav.altitude_m, 0.01) and nav.altitude_m >= 0.10       # tof: whole cm
        assert _whole(nav.battery_pct, 1.0)                                 # bat: whole %
        assert all(_whole(a, math.radians(1)) for a in nav.attitude)        # whole degrees
        # vgx, vgy: whole dm/s along the power-on heading, turned into the body by the
        # whole-degree yaw, so turning back by that yaw gives whole dm/s again
        forward, left = nav.velocity
        b = nav.attitude[2] - yaw0
        along, side = math.cos(b) * forward - math.sin(b) * left, math.sin(b) * forward + math.cos(b) * left
        assert _whole(along, 0.1) and _whole(side, 0.1)
    # and it is the flight that moved, not a quiet hover that reads 0 throughout
    assert max(abs(nav.velocity[0]) for nav in flying) >= 0.2
    assert len({nav.velocity for nav in flying}) > 10


def test_the_simulated_values_are_what_the_real_backend_makes_of_the_state_string(scene):
    sim, ticks = _flown(scene, 4.0)
    conventions = TELLO.conventions
    assert sim.drone.state_string.yaw0 == 0.0      # the wire yaw is then the reported one
    for nav, _ in ticks[-30:]:
        # The state string the simulated Tello sent: its navdata back onto the wire.
        roll, pitch, yaw = conventions.wire_attitude(*nav.attitude)
        yaw_cw = math.radians(round(math.degrees(yaw)) * conventions.attitude_sign[2])
        vgx, vgy = conventions.wire_velocity(*nav.velocity, yaw_cw)
        assert _whole(vgx, 1.0) and _whole(vgy, 1.0)
        state = TelloState(pitch=round(math.degrees(pitch)), roll=round(math.degrees(roll)),
                           yaw=round(math.degrees(yaw)), vgx=round(vgx), vgy=round(vgy), vgz=0, templ=60,
                           temph=63, tof=round(nav.altitude_m * 100), h=0, bat=round(nav.battery_pct),
                           baro=0.0, time=1, agx=0.0, agy=0.0, agz=-1000.0)
        backend = navdata_from_state(state, nav.state, conventions)
        assert backend.altitude_m == pytest.approx(nav.altitude_m, abs=1e-9)
        assert backend.battery_pct == nav.battery_pct
        assert backend.velocity == pytest.approx(nav.velocity, abs=1e-9)
        assert backend.attitude == pytest.approx(nav.attitude, abs=1e-9)


def test_a_packet_comes_every_100_ms_and_the_flight_state_is_always_current(scene):
    _, ticks = _flown(scene, 4.0)
    navs = [nav for nav, _ in ticks]
    # 30 Hz ticks, 10 Hz packets: each packet is what navdata holds for 3 ticks
    packets = [i for i in range(1, len(navs)) if dataclasses.replace(navs[i], state=navs[i - 1].state) != navs[i - 1]]
    gaps = {b - a for a, b in zip(packets, packets[1:])}
    assert gaps == {3}
    # take-off ends between two packets: the state changes on the tick it changes
    changes = [i for i in range(1, len(navs)) if navs[i].state != navs[i - 1].state]
    assert changes and any(i not in packets for i in changes)


def test_a_real_tello_log_names_tello_v2_and_replays(tmp_path):
    path = tmp_path / "tello.mcap"
    mission = sim_mission("forward_search", "office", seed=4, noise="real", time_limit_s=5.0, profile="tello")
    record_mission(mission, path)
    estimation = json.loads(log_info(path).metadata["cosearch.run"]["estimation"])
    assert estimation["model"] == "tello_v2" and estimation["version"] == 2
    assert_replays(path)


def _tello_data() -> dict:
    return copy.deepcopy(load_yaml(Path(robots.__file__).parent / "platforms" / "tello.yaml"))


@pytest.mark.parametrize("field, value", [
    ("velocity_quantum_mps", 10.0),     # cm/s for m/s
    ("navdata_period_s", 100),          # ms for s
    ("altitude_quantum_m", -0.01),
    ("altitude_floor_m", 10),           # cm for m
    ("battery_quantum_pct", 50),
    ("velocity_sigma_mps", "fast"),
])
def test_a_bad_state_string_value_is_one_sentence_naming_the_field(field, value):
    data = _tello_data()
    data["estimation"]["tello_v2"][field] = value
    with pytest.raises(ConfigError) as caught:
        parse_profile(data, "t.yaml")
    message = str(caught.value)
    assert field in message and "t.yaml" in message and "\n" not in message


def test_the_ardrones_v1_model_flies_as_before_the_state_string(scene):
    ardrone = load_profile("ardrone2")
    level = dataclasses.replace(ardrone.noise["real"], estimation="ardrone_v1")
    sim = Simulation(scene, dataclasses.replace(ardrone, noise={**ardrone.noise, "real": level}), seed=5, noise="real")
    assert sim.drone.state_string is None           # ardrone_v1 sets no state-string field
    assert fingerprint(sim) == "766f84a2a95977c0"   # computed on 4cf57f1 (real was ardrone_v1), as above
