"""Typed ports, {key} references, SetBlackboard and SubTree blackboard scoping."""

from __future__ import annotations

import py_trees
import pytest
from py_trees.blackboard import Blackboard
from py_trees.common import Access

from behaviours.base import REQUIRED, Leaf, Port, PortError, Scope, reset_blackboard
from mission.bt import SetBlackboard, Sequence, SubTree
from tests.test_bt_support import F, S, IsClear, Move, tick


@pytest.fixture(autouse=True)
def clean_blackboard():
    reset_blackboard()
    yield
    reset_blackboard()


def put(key: str, value: object) -> None:
    client = py_trees.blackboard.Client(name="test")
    client.register_key(key, Access.WRITE)
    client.set(key, value)


# --- ports ----------------------------------------------------------------------------

def test_xml_strings_are_converted_to_the_port_types() -> None:
    leaf = Move(distance="0.5", label="north", count="3", fast="true")
    assert leaf.port("distance") == 0.5 and leaf.port("label") == "north"
    assert leaf.port("count") == 3 and leaf.port("fast") is True
    assert leaf.port_values() == {"distance": "0.5", "label": "north", "count": "3", "fast": "true"}


def test_python_literals_and_defaults() -> None:
    leaf = Move(distance=2)
    assert leaf.port("distance") == 2.0 and isinstance(leaf.port("distance"), float)
    assert leaf.port("label") == "leg" and leaf.port("count") == 1 and leaf.port("fast") is False
    assert leaf.port_values() == {"distance": 2}
    assert Move.ports()[0] == Port("distance", float, REQUIRED, "metres to move")
    assert Move.description() == "Test action with one port of each type."


@pytest.mark.parametrize("ports, words", [
    ({"distance": "far"}, ["Move", "'distance'", "a number", "'far'"]),
    ({"distance": 1, "count": True}, ["'count'", "an integer"]),
    ({"distance": 1, "count": "-1"}, ["'count'", "at least 0"]),
    ({"distance": 1, "fast": "yes"}, ["'fast'", "true or false"]),
    ({"distance": "nan"}, ["'distance'", "a number"]),
    ({}, ["'distance'", "required"]),
    ({"distanse": 1}, ["unknown port 'distanse'", "did you mean 'distance'?"]),
    ({"distance": "{bad key}"}, ["not a valid blackboard reference"]),
])
def test_port_errors_are_one_clear_sentence(ports: dict, words: list[str]) -> None:
    with pytest.raises(PortError) as info:
        Move(**ports)
    message = str(info.value)
    assert all(word in message for word in words), message
    assert "\n" not in message


def test_output_ports_need_a_reference() -> None:
    with pytest.raises(PortError, match="output.*blackboard reference"):
        IsClear(seen="x")


def test_port_definitions_are_checked() -> None:
    with pytest.raises(ValueError):
        Port("x", list)
    with pytest.raises(ValueError):
        Port("x", int, "three")
    with pytest.raises(ValueError):
        Port("_x", int)


def test_references_read_and_write_the_root_blackboard() -> None:
    put("/obstacle", "none")
    leaf = IsClear()
    assert tick(leaf) == S
    assert Blackboard.storage["/last_seen"] == "none"


def test_blackboard_strings_are_converted_and_wrong_types_rejected() -> None:
    put("/d", "1.5")
    assert Move(distance="{d}").port("distance") == 1.5
    put("/d", [1])
    with pytest.raises(PortError, match="reads {d}"):
        Move(distance="{d}").port("distance")


def test_reading_an_unset_key_is_a_port_error() -> None:
    with pytest.raises(PortError, match="not set"):
        tick(IsClear())


def test_setup_keeps_the_context_and_the_mission_clock() -> None:
    leaf, context = Move(distance=1), object()
    py_trees.trees.BehaviourTree(Sequence([leaf])).setup(context=context, now_ns=lambda: 7)
    assert leaf.context is context and leaf.now_ns() == 7


class Interruptible(Leaf):
    """Counts halts; overrides terminate() and still gets halt()."""

    def __init__(self) -> None:
        super().__init__()
        self.halted = 0
        self.terminated: list = []

    def update(self):
        return py_trees.common.Status.RUNNING

    def terminate(self, new_status):
        self.terminated.append(new_status)
        super().terminate(new_status)

    def halt(self) -> None:
        self.halted += 1


def test_halt_is_called_only_for_an_interrupted_leaf() -> None:
    leaf = Interruptible()
    tick(leaf)
    leaf.stop(py_trees.common.Status.INVALID)
    leaf.stop(py_trees.common.Status.INVALID)
    assert leaf.halted == 1 and len(leaf.terminated) == 2


# --- SetBlackboard --------------------------------------------------------------------

def test_set_blackboard_then_reference() -> None:
    seq = Sequence([SetBlackboard(value="none", output_key="obstacle"), IsClear()])
    assert tick(seq) == S
    assert Blackboard.storage["/obstacle"] == "none" and Blackboard.storage["/last_seen"] == "none"


def test_set_blackboard_copies_a_value_with_its_type() -> None:
    put("/n", 3)
    assert tick(SetBlackboard(value="{n}", output_key="m")) == S
    assert Blackboard.storage["/m"] == 3


def test_set_blackboard_converts_a_string_for_an_existing_typed_entry() -> None:
    put("/n", 3)
    tick(SetBlackboard(value="42", output_key="n"))
    assert Blackboard.storage["/n"] == 42
    with pytest.raises(PortError, match="holds a int"):
        tick(SetBlackboard(value="many", output_key="n"))


# --- SubTree scoping ------------------------------------------------------------------

def test_subtree_keys_are_local_by_default() -> None:
    tick(SubTree("Search", SetBlackboard(value="1", output_key="x")))
    assert Blackboard.storage == {"/Search/x": "1"}


def test_subtree_remapping_writes_the_parent_key() -> None:
    tick(SubTree("Search", SetBlackboard(value="hi", output_key="target"), target="{found}"))
    assert Blackboard.storage == {"/found": "hi"}


def test_subtree_same_name_shorthand() -> None:
    tick(SubTree("Search", SetBlackboard(value="hi", output_key="target"), target="{=}"))
    assert Blackboard.storage == {"/target": "hi"}


def test_subtree_literal_is_a_local_constant() -> None:
    node = SubTree("Search", IsClear(what="{target}"), target="none")
    py_trees.trees.BehaviourTree(node).setup()
    assert tick(node) == S
    assert Blackboard.storage["/Search/target"] == "none"
    assert Blackboard.storage["/Search/last_seen"] == "none"


def test_subtree_constants_come_back_after_a_blackboard_reset() -> None:
    node = SubTree("Search", IsClear(what="{target}"), target="none")
    py_trees.trees.BehaviourTree(node).setup()
    reset_blackboard()
    assert tick(node) == S


def test_autoremap_shares_keys_by_name_except_private_ones() -> None:
    inner = Sequence([SetBlackboard(value="1", output_key="x"), SetBlackboard(value="2", output_key="_y")])
    tick(SubTree("Search", inner, autoremap=True))
    assert Blackboard.storage == {"/x": "1", "/Search/_y": "2"}


def test_at_prefix_means_the_root_blackboard() -> None:
    deep = SubTree("Outer", SubTree("Inner", SetBlackboard(value="1", output_key="@top")))
    tick(deep)
    assert Blackboard.storage == {"/top": "1"}


def test_two_instances_of_a_subtree_have_separate_scopes() -> None:
    seq = Sequence([SubTree("Leg", SetBlackboard(value="a", output_key="x")),
                    SubTree("Leg", SetBlackboard(value="b", output_key="x"))])
    tick(seq)
    assert Blackboard.storage == {"/Leg/x": "a", "/Leg_2/x": "b"}


def test_remaps_chain_through_nested_subtrees() -> None:
    inner = SubTree("Inner", SetBlackboard(value="deep", output_key="y"), y="{x}")
    tick(SubTree("Outer", inner, x="{result}"))
    assert Blackboard.storage == {"/result": "deep"}


def test_a_subtree_reads_the_parent_through_a_remap() -> None:
    put("/obstacle_in_main", "none")
    node = SubTree("Check", IsClear(), obstacle="{obstacle_in_main}", last_seen="{seen_in_main}")
    assert tick(node) == S
    assert Blackboard.storage["/seen_in_main"] == "none"


def test_scope_resolution_order() -> None:
    root = Scope()
    child = Scope(root.child_namespace("S"), root, remapping={"a": "b"}, constants={"c": 1}, autoremap=True)
    assert child.resolve("a") == "/b" and child.resolve("c") == "/S/c"
    assert child.resolve("d") == "/d" and child.resolve("_d") == "/S/_d" and child.resolve("@e") == "/e"
    assert root.child_namespace("S") == "/S_2/" and root.child_namespace("a-b") == "/a_b/"


def test_a_failing_subtree_returns_failure() -> None:
    assert tick(SubTree("Check", IsClear(what="rock"))) == F


def test_subtree_remapping_names_and_references_are_checked() -> None:
    with pytest.raises(PortError, match="not a valid blackboard key name"):
        SubTree("S", Move(distance=1), remapping={"a-b": "{x}"})
    with pytest.raises(PortError, match="not a valid blackboard reference"):
        SubTree("S", Move(distance=1), target="{a b}")
