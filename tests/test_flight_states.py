"""The check before flight: a leaf that certainly runs in the wrong flight state (a leg
before any TakeOff, a CoBot drive with the drone in the air) is refused at validation and
before `run`/`sweep` fly, with the node's file and line, exit 2, one sentence; what only the
flight can tell fails in flight with the node's file and line (tree and chart)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mission.cli import main
from mission.missions import mission_registry, sim_mission, tree_names, tree_path
from mission.xml import TreeError, check_flight_states, load_tree


def write(tmp_path: Path, body: str, name: str = "tree.xml", extra: str = "") -> Path:
    path = tmp_path / name
    path.write_text(f'<root BTCPP_format="4" main_tree_to_execute="M">\n  <BehaviorTree ID="M">\n{body}\n'
                    f'  </BehaviorTree>\n{extra}</root>\n')
    return path


def one_sentence(capsys) -> str:
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert "\n" not in err and "Traceback" not in err, err
    return err


def refusal(tmp_path: Path, body: str, extra: str = "") -> str | None:
    """The check's sentence for the tree, or None when it passes."""
    root = load_tree(write(tmp_path, body, extra=extra), mission_registry())
    try:
        check_flight_states(root)
    except TreeError as exc:
        return str(exc)
    return None


NO_TAKEOFF = """    <Sequence>
      <FlyLeg direction="forward" distance="2"/>
      <Land/>
    </Sequence>"""

# The second case: the search comes before its TakeOff, after a CoBot drive.
SEARCH_BEFORE_TAKEOFF = """    <Sequence>
      <CoBotNavigate goal="office"/>
      <FollowPattern pattern="square" side="1.0"/>
      <TakeOff/>
      <Land/>
    </Sequence>"""


def test_validate_refuses_a_leg_before_any_take_off_with_its_file_and_line(tmp_path, capsys):
    tree = write(tmp_path, NO_TAKEOFF)
    assert main(["tree", "validate", str(tree)]) == 2
    assert one_sentence(capsys) == (f"cosearch: {tree}: line 4: FlyLeg needs the drone flying, but on every way to "
                                    "it the drone is on the ground (no TakeOff comes before it)")


def test_run_refuses_a_search_before_its_take_off_before_the_cobot_drives(tmp_path, capsys):
    tree = write(tmp_path, SEARCH_BEFORE_TAKEOFF)
    out = tmp_path / "run"
    assert main(["run", str(tree), "--world", "office", "--out", str(out)]) == 2
    assert one_sentence(capsys).endswith(f"{tree}: line 5: FollowPattern needs the drone flying, but on every way "
                                         "to it the drone is on the ground (no TakeOff comes before it)")
    assert not out.exists()       # nothing flew, nothing drove, nothing was written


def test_sweep_refuses_it_before_any_trial(tmp_path, capsys):
    tree = write(tmp_path, NO_TAKEOFF)
    assert main(["sweep", "--task", str(tree), "--trials", "2", "--jobs", "1", "--out", str(tmp_path / "s")]) == 2
    assert f"{tree}: line 4: FlyLeg needs the drone flying" in one_sentence(capsys)


def test_a_cobot_drive_with_the_drone_in_the_air_is_refused(tmp_path):
    said = refusal(tmp_path, """    <Sequence>
      <TakeOff/>
      <CoBotNavigate goal="office"/>
      <Land/>
    </Sequence>""")
    assert said is not None and said.endswith("line 5: CoBotNavigate needs the drone landed, but on every way to it "
                                              "the drone is flying (no Land comes before it)")


def test_a_subtree_flown_before_take_off_names_the_leaf_and_the_subtree(tmp_path):
    extra = """  <BehaviorTree ID="Legs">
    <FlyLeg name="out" direction="left" distance="1"/>
  </BehaviorTree>
"""
    said = refusal(tmp_path, """    <Sequence>
      <SubTree ID="Legs"/>
      <TakeOff/>
      <SubTree ID="Legs"/>
      <Land/>
    </Sequence>""", extra)
    assert said is not None and said.endswith("line 11: FlyLeg 'out' (in SubTree 'Legs' on line 4) needs the drone "
                                              "flying, but on every way to it the drone is on the ground (no TakeOff "
                                              "comes before it)")


@pytest.mark.parametrize("body", [
    # a Parallel or a reactive control with nothing in it that takes off
    """    <Parallel success_count="1"><FlyLeg distance="1"/><Hover duration="1"/></Parallel>""",
    """    <ReactiveSequence><BatteryOk/><FlyLeg distance="1"/></ReactiveSequence>""",
    # a Fallback whose first branch cannot reach its TakeOff
    """    <Fallback><Sequence><AlwaysFailure/><TakeOff/></Sequence><FlyLeg distance="1"/></Fallback>""",
    # a loop around a leg, the TakeOff after it
    """    <Sequence><Repeat num_cycles="2"><FlyLeg distance="1"/></Repeat><TakeOff/></Sequence>""",
])
def test_certainly_grounded_legs_are_refused_through_any_control(tmp_path, body):
    said = refusal(tmp_path, body)
    assert said is not None and "FlyLeg needs the drone flying" in said


def test_a_centring_before_the_take_off_is_refused(tmp_path):
    said = refusal(tmp_path, """    <Sequence><CentreOnMarker marker="home"/><TakeOff/></Sequence>""")
    assert said is not None and "CentreOnMarker needs the drone flying" in said


@pytest.mark.parametrize("body", [
    # the TakeOff may be skipped: known only in flight
    """    <Fallback><Sequence><ScriptCondition code="false"/><TakeOff/></Sequence><FlyLeg distance="1"/></Fallback>""",
    # take off inside a Parallel or a reactive control: the order is the tick's
    """    <Parallel success_count="1"><TakeOff/><FlyLeg distance="1"/></Parallel>""",
    """    <ReactiveSequence><BatteryOk/><Sequence><TakeOff/><FlyLeg distance="1"/></Sequence></ReactiveSequence>""",
    # a loop that lands and takes off again: the leg after the TakeOff is flown
    """    <Repeat num_cycles="2"><Sequence><TakeOff/><FlyLeg distance="1"/><Land/>"""
    """<CoBotNavigate goal="office"/></Sequence></Repeat>""",
    # a TakeOff under a decorator that may skip or cut it
    """    <Sequence><Timeout msec="3000"><TakeOff/></Timeout><FlyLeg distance="1"/></Sequence>""",
    """    <Sequence><TakeOff _skipIf="false"/><FlyLeg distance="1"/></Sequence>""",
])
def test_what_cannot_be_decided_is_not_refused(tmp_path, body):
    assert refusal(tmp_path, body) is None


def test_a_leaf_of_ones_own_may_take_off_so_it_is_not_refused_after_one(tmp_path, capsys):
    leaves = tmp_path / "lift_leaves.py"
    leaves.write_text('''from mission.api import MissionLeaf, Status


class Lift(MissionLeaf):
    """Take off by hand (a leaf that does not say what it does to the flight state)."""

    def update(self):
        return Status.SUCCESS


class Steady(MissionLeaf):
    """Needs the drone flying and leaves it so."""

    FLIGHT_NEEDED = "flying"
    FLIGHT_AFTER = "unchanged"

    def update(self):
        return Status.SUCCESS
''')
    unknown = write(tmp_path, "    <Sequence><Lift/><FlyLeg distance=\"1\"/></Sequence>", "unknown.xml")
    assert main(["tree", "validate", str(unknown), "--leaves", str(leaves)]) == 0
    declared = write(tmp_path, "    <Sequence><Steady/><TakeOff/></Sequence>", "declared.xml")
    assert main(["tree", "validate", str(declared), "--leaves", str(leaves)]) == 2
    assert one_sentence(capsys).endswith(f"{declared}: line 3: Steady needs the drone flying, but on every way to it "
                                         "the drone is on the ground (no TakeOff comes before it)")


def test_the_api_validates_as_the_command_does(tmp_path):
    from mission.api import validate_tree

    with pytest.raises(TreeError, match=r"line 4: FlyLeg needs the drone flying"):
        validate_tree(write(tmp_path, NO_TAKEOFF))


def test_a_tree_built_in_python_is_checked_too():
    from behaviours import FlyLeg, Land
    from mission.bt import Sequence

    root = Sequence([FlyLeg(name="first", direction="forward", distance=1.0), Land()], name="M")
    with pytest.raises(TreeError, match=r"^tree: FlyLeg 'first' needs the drone flying, but on every way to it the "
                                        r"drone is on the ground \(no TakeOff comes before it\)$"):
        sim_mission(root, "paper")


@pytest.mark.parametrize("name", tree_names())
def test_every_bundled_tree_passes(name):
    check_flight_states(load_tree(tree_path(name), mission_registry()))


def test_a_chart_activity_on_the_ground_names_the_node_file_and_line(tmp_path, capsys):
    chart = tmp_path / "legs.scxml"
    chart.write_text("""<?xml version="1.0" encoding="UTF-8"?>
<scxml xmlns="http://www.w3.org/2005/07/scxml" version="1.0" name="Legs" initial="leg">
  <state id="leg">
    <invoke type="cosearch" id="leg" src="node:FlyLeg">
      <param name="distance" expr="2.0"/>
    </invoke>
    <transition event="done.invoke.leg" target="done"/>
    <transition event="error.invoke.leg" target="failed"/>
  </state>
  <final id="done"/>
  <final id="failed"/>
</scxml>
""")
    out = tmp_path / "run"
    assert main(["run", str(chart), "--world", "paper", "--no-log", "--out", str(out)]) == 1
    reason = json.loads((out / "result.json").read_text())["reason"]
    assert reason == (f"legs: chart ended in failed ({chart}:4: leg: the drone is on the ground; a TakeOff must "
                      "come before it)")
