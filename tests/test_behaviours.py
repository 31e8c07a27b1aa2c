"""Mission leaves and the runner on the simulator: statuses, ports, one command per tick,
safe ends (issue 4)."""

from __future__ import annotations

import pytest
from py_trees.common import Status

from behaviours import (CentreOnMarker, CoBotNavigate, FlyLeg, FollowPattern, Hover, Land, MarkerVisible,
                        TakeOff, register_mission_leaves)
from behaviours.base import PortError
from mission.bt import Sequence
from mission.builders import BUNDLED
from mission.missions import mission_registry, sim_mission, tree_names, tree_path
from mission.registry import default_registry
from mission.xml import TreeError, export_tree, load_tree, tree_nodes_model
from robots.interfaces import FlightState


def run(tree, world, **kw):
    mission = sim_mission(tree, world, **kw)
    return mission, mission.run()


def test_bundled_trees_equal_their_builders_exports():
    registry = mission_registry()
    assert set(tree_names()) == set(BUNDLED)
    for name, builder in BUNDLED.items():
        text = tree_path(name).read_text()
        assert text == export_tree(builder(), registry), name
        # and they load back to the same export (round trip)
        assert export_tree(load_tree(tree_path(name), registry), registry) == text


def test_every_mission_leaf_is_in_the_palette():
    model = tree_nodes_model(register_mission_leaves(default_registry()))
    for leaf in ("CoBotNavigate", "TakeOff", "FlyLeg", "FollowPattern", "MarkerVisible", "CentreOnMarker",
                 "Hover", "ReverseTrajectory", "Land"):
        assert f'ID="{leaf}"' in model
    assert '<Condition ID="MarkerVisible">' in model


@pytest.mark.parametrize("make,message", [
    (lambda: FlyLeg(direction="forward", distance=1.0, duration=2.0), "exactly one of 'distance' or 'duration'"),
    (lambda: FlyLeg(direction="forward"), "exactly one of 'distance' or 'duration'"),
    (lambda: FlyLeg(direction="sideways", distance=1.0), "port 'direction'"),
    (lambda: FlyLeg(direction="forward", distance="far"), "expects a number"),
    (lambda: FollowPattern(pattern="square"), "side"),
    (lambda: FollowPattern(pattern="square", side=1.0, step=0.5), "no parameter 'step'"),
    (lambda: CentreOnMarker(), "'marker'"),
    (lambda: Hover(duration=-1.0), "expects a number in \\[0, 3600\\], got -1.0"),
])
def test_bad_ports_fail_when_the_tree_is_built(make, message):
    with pytest.raises(PortError, match=message):
        make()


def test_bad_ports_in_xml_name_file_and_line(tmp_path):
    path = tmp_path / "bad.xml"
    path.write_text('<root BTCPP_format="4"><BehaviorTree ID="T"><Sequence>\n'
                    '<FlyLeg direction="forward" distance="1" duration="2"/>\n'
                    '</Sequence></BehaviorTree></root>')
    with pytest.raises(TreeError, match=r"bad.xml: line 2: .*exactly one of 'distance' or 'duration'"):
        load_tree(path, mission_registry())


def test_a_tree_driving_to_an_unknown_place_is_refused_before_the_mission():
    from robots.schema import ConfigError
    with pytest.raises(ConfigError, match=r"office.yaml: places: the tree drives the CoBot to 'kitchen', which "
                                          r"world 'office' does not have \(its places are dock, "):
        sim_mission(Sequence([CoBotNavigate(goal="kitchen")]), "office", noise="none")


def test_cobot_navigate_refuses_while_the_drone_flies():
    from mission.bt import ForceSuccess, ScriptCondition

    with pytest.raises(TreeError, match="CoBotNavigate needs the drone landed"):     # certain: before flight
        sim_mission(Sequence([TakeOff(), CoBotNavigate(goal="office"), Land()]), "office", noise="none")
    # A Land the tree may skip: only the flight tells, and the leaf refuses to drive.
    tree = Sequence([TakeOff(), ForceSuccess(Sequence([ScriptCondition(code="false"), Land()])),
                     CoBotNavigate(goal="office"), Land()])
    mission, result = run(tree, "office", noise="none")
    assert result.status == "failed" and "not landed" in result.reason
    assert result.landed        # the runner still brought it down
    assert mission.sim.cobot.read().state.value == "idle"


def test_take_off_hover_land():
    tree = Sequence([TakeOff(altitude=1.0), Hover(duration=2.0), Land()])
    mission, result = run(tree, "paper", noise="none")
    assert result.status == "succeeded" and result.landed_on_cobot
    assert result.landing_error_m == pytest.approx(0.0, abs=1e-6)   # no drift at noise none
    assert 6.0 < result.mission_time_s < 12.0


def test_runner_sends_hover_when_no_leaf_commands_and_one_command_per_tick():
    sources = []
    mission = sim_mission(Sequence([TakeOff(), FlyLeg(direction="forward", duration=1.0), Land()]), "paper",
                          noise="none")
    mission.runner.observers.append(lambda tick: sources.append(tick.source))
    result = mission.run()
    assert result.status == "succeeded"
    assert "runner" in sources and "FlyLeg" in sources
    assert mission.sim.drone.commands_sent == result.ticks      # exactly one per tick
    assert result.commands_conflicting == 0


def test_marker_visible_keeps_its_answer_over_a_dropped_frame():
    from behaviours.context import OBSERVATION_KEY
    import py_trees
    mission = sim_mission(Sequence([TakeOff(), Hover(duration=0.5)]), "centre", noise="none")
    node = MarkerVisible(marker="target")
    node.setup(context=mission.context, now_ns=mission.sim.clock.time_of)
    sim = mission.sim
    sim.drone.takeoff()
    while sim.drone.state != FlightState.FLYING:
        sim.step()
    obs = sim.drone.read()
    py_trees.blackboard.Blackboard.set(OBSERVATION_KEY.replace("@", "/"), obs)
    node.now_ns = lambda: sim.now_ns
    assert node.update() == Status.SUCCESS
    dropped = type(obs)(frame=None, stamp_ns=obs.stamp_ns + 1, navdata=obs.navdata)
    py_trees.blackboard.Blackboard.set(OBSERVATION_KEY.replace("@", "/"), dropped)
    assert node.update() == Status.SUCCESS


def test_centre_on_marker_fails_when_the_marker_stays_lost():
    tree = Sequence([TakeOff(), CentreOnMarker(marker="target", lost_timeout=1.0)])
    mission, result = run(tree, "paper", noise="none")     # the target is 2 m away: never seen
    assert result.status == "not_found" and result.reason == "target not found"
    assert any(e["text"] == "target lost for 1.0 s" and e["node"] == "CentreOnMarker" for e in result.events)
    assert result.landed


def test_time_limit_halts_and_lands():
    from mission.config import load_config
    config = load_config().with_overrides(mission_time_s=12.0)
    tree = Sequence([TakeOff(), FlyLeg(direction="forward", duration=60.0), Land()])
    mission, result = run(tree, "paper", noise="none", config=config)
    assert result.status == "timeout" and result.landed
    assert 12.0 <= result.mission_time_s < 12.0 + 15.0


def test_exception_in_a_tick_lands_first_then_propagates():
    mission = sim_mission(Sequence([TakeOff(), Hover(duration=30.0)]), "paper", noise="none")

    def explode(tick):
        if tick.index == 150:
            raise RuntimeError("boom")
    mission.runner.observers.append(explode)
    with pytest.raises(RuntimeError, match="boom"):
        mission.run()
    assert mission.sim.drone.read().navdata.state == FlightState.LANDED


def test_the_runner_ticks_like_bt_cpp_tick_once():
    # A Repeat of 120 synchronous cycles finishes within one control tick (Tree::tickOnce()
    # re-ticks on each wake-up), so it adds no ticks to the mission.
    registry = mission_registry()
    looped = load_tree('<root BTCPP_format="4"><BehaviorTree><Sequence><Script code="n := 0"/>'
                       '<Repeat num_cycles="120"><Script code="n += 1"/></Repeat><TakeOff/><Land/></Sequence>'
                       '</BehaviorTree></root>', registry)
    plain = load_tree('<root BTCPP_format="4"><BehaviorTree><Sequence><Script code="n := 120"/><TakeOff/><Land/>'
                      '</Sequence></BehaviorTree></root>', registry)
    _, with_loop = run(looped, "centre", noise="none")
    import py_trees
    assert py_trees.blackboard.Blackboard.storage["/n"] == 120
    _, without = run(plain, "centre", noise="none")
    assert with_loop.tree_status == without.tree_status == "SUCCESS"
    assert with_loop.ticks == without.ticks



def _fast_arrival(brake: bool) -> tuple[float, float]:
    """Fly at the target 2 m ahead at 400 px of imagined offset (0.9 m/s), centre on it:
    (how far past it the drone went, seconds to centre), noise-free."""
    from mission.bt import ForceFailure, ReactiveFallback
    reach = ReactiveFallback([MarkerVisible(marker="target"),
                              ForceFailure(FlyLeg(direction="forward", distance=3.0, offset_px=400.0))])
    tree = Sequence([TakeOff(), reach, CentreOnMarker(marker="target", brake=brake), Land()])
    mission = sim_mission(tree, "paper", noise="none")
    target_x = mission.sim.world.marker("target").x
    past = []
    mission.runner.observers.append(lambda tick: past.append(tick.truth.drone.x - target_x))
    result = mission.run()
    assert result.status == "succeeded", result.reason
    return max(past), result.centring_s["target"][0]


def test_a_fast_arrival_brakes_over_the_marker_instead_of_swinging_past_it():
    # The paper's P law has no damping: arriving fast, its small command toward the marker
    # lets the drone coast on (the velocity pole is 0.58 /s) and swing back. Hovering while
    # navdata's speed would carry it past lets the firmware brake. Measured: 0.14 m past
    # and centred in 0.40 s with the brake, 0.43 m and 0.53 s without.
    braked_past, braked_s = _fast_arrival(brake=True)
    coasted_past, coasted_s = _fast_arrival(brake=False)
    assert coasted_past > 0.3 and braked_past < 0.5 * coasted_past, (braked_past, coasted_past)
    assert braked_s < coasted_s


@pytest.mark.parametrize("seed", [0, 2, 3])
def test_a_pad_lost_low_during_the_descent_is_steered_back_to_at_the_tuned_gain(seed):
    # The Tello comes home fast and overshoots the pad on the way down. With 0.1 s of video
    # latency (a real Tello's is 0.1-0.2 s) steering back to the last sighting at the paper
    # law's full pixel gain 0.6 m up swung it wider across the pad on each pass: these seeds
    # timed out or landed on the floor (measured before the fix: 3 of 3, and 3 of 6 seeds
    # 0-5). At the reference altitude's gain they centre and land on the pad.
    from robots.sim.faults import parse_fault

    lag = parse_fault("latency_spike:after=takeoff,at=0,duration=0,video=0.1,command=0.05")
    _, result = run("forward_return_land", "paper", seed=seed, profile="tello", faults=[lag])
    assert result.status == "succeeded" and result.landed_on_cobot, (result.reason, result.events[-3:])
    assert result.landing_error_m < 0.1
