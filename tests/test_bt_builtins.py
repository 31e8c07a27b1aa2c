"""Status rules of the BT.CPP 4.10 built-ins added for issue 15, from BT.CPP's sources and
tests (gtest_if_then_else.cpp, gtest_while_do_else.cpp, gtest_try_catch.cpp,
gtest_switch.cpp, gtest_parallel.cpp, gtest_loop.cpp, gtest_updates.cpp,
gtest_preconditions.cpp): halting, SKIPPED (py_trees INVALID) and resets; and a property
test that every registered node survives export and load."""

from __future__ import annotations

import py_trees
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from py_trees.behaviour import Behaviour

from behaviours.base import PortError, PortsMixin, format_value, reset_blackboard
from mission import bt
from mission.bt import SKIPPED, attach_conditions, conditions_of, tick_once
from mission.xml import TreeError, build_tree, export_tree, load_tree, parse_document
from tests.test_bt_support import F, R, S, Scripted, registry, tick

REG = registry()
REG.register_enums({"LEFT": 90, "RIGHT": 270})


@pytest.fixture(autouse=True)
def clean_blackboard():
    reset_blackboard()
    yield
    reset_blackboard()


def storage(key: str):
    return py_trees.blackboard.Blackboard.storage.get("/" + key)


def xml(body: str) -> Behaviour:
    root = load_tree(f'<root BTCPP_format="4"><BehaviorTree ID="Main">{body}</BehaviorTree></root>', REG)
    root.setup(now_ns=lambda: 0)
    return root


# --- controls -------------------------------------------------------------------------


def test_async_sequence_yields_after_each_synchronous_success() -> None:
    a, b = Scripted("S"), Scripted("S")
    seq = bt.AsyncSequence([a, b])
    assert tick(seq) == R and a.ticks == 1 and b.ticks == 0 and bt.take_wake_up(seq)
    assert tick(seq) == S and b.ticks == 1
    assert tick_once(bt.AsyncSequence([Scripted("S"), Scripted("S"), Scripted("S")])) == S
    failing = bt.AsyncSequence([Scripted("S"), Scripted("F"), Scripted("S")])
    assert tick_once(failing) == F and failing.children[2].ticks == 0
    assert tick_once(failing) == F and failing.children[0].ticks == 2   # restarts from the first


def test_async_fallback_yields_after_each_synchronous_failure() -> None:
    a, b = Scripted("F"), Scripted("S")
    node = bt.AsyncFallback([a, b])
    assert tick(node) == R and bt.take_wake_up(node) and b.ticks == 0
    assert tick(node) == S and a.ticks == 1 and b.ticks == 1
    assert tick_once(bt.AsyncFallback([Scripted("F"), Scripted("F")])) == F


def test_parallel_all_waits_for_every_child_and_counts_failures() -> None:
    slow, fail, ok = Scripted("RRS"), Scripted("F"), Scripted("S")
    node = bt.ParallelAll([slow, fail, ok], max_failures=2)
    assert tick(node) == R and tick(node) == R
    assert fail.ticks == 1 and ok.ticks == 1        # finished children are not ticked again
    assert tick(node) == S                          # one failure < max_failures 2
    assert tick(bt.ParallelAll([Scripted("F"), Scripted("F"), Scripted("S")], max_failures=2)) == F
    assert tick(bt.ParallelAll([Scripted("F"), Scripted("S")])) == F     # default max_failures 1
    running = Scripted("R")
    halted = bt.ParallelAll([running, Scripted("S")])
    tick(halted)
    halted.stop(py_trees.common.Status.INVALID)
    assert running.halts == 1


def test_if_then_else_ticks_the_condition_once_per_run() -> None:
    condition, then, otherwise = Scripted("S"), Scripted("RS"), Scripted("S")
    node = bt.IfThenElse([condition, then, otherwise])
    assert tick(node) == R and tick(node) == S
    assert condition.ticks == 1 and then.ticks == 2 and otherwise.ticks == 0
    assert tick(bt.IfThenElse([Scripted("F"), Scripted("S")])) == F       # two children: FAILURE
    assert tick(bt.IfThenElse([Scripted("F"), Scripted("S"), Scripted("F")])) == F
    halted = bt.IfThenElse([Scripted("S"), Scripted("R")])
    tick(halted)
    halted.stop(py_trees.common.Status.INVALID)
    assert halted.children[1].halts == 1 and halted._branch == 0


def test_while_do_else_rechecks_and_halts_the_other_branch() -> None:
    flag = Scripted("SF")
    do, otherwise = Scripted("R"), Scripted("R")
    node = bt.WhileDoElse([flag, do, otherwise])
    assert tick(node) == R and do.ticks == 1
    assert tick(node) == R and do.halts == 1 and otherwise.ticks == 1
    assert tick(bt.WhileDoElse([Scripted("F"), Scripted("S")])) == F


def test_try_catch_runs_the_catch_child_then_fails() -> None:
    first, second, catch = Scripted("S"), Scripted("F"), Scripted("RS")
    node = bt.TryCatch([first, second, catch])
    assert tick(node) == R and catch.ticks == 1
    assert tick(node) == F and catch.ticks == 2 and first.ticks == 1
    assert tick(bt.TryCatch([Scripted("S"), Scripted("S"), Scripted("S")])) == S
    cleanup = Scripted("R")
    on_halt = bt.TryCatch([Scripted("R"), cleanup], catch_on_halt=True)
    tick(on_halt)
    on_halt.stop(py_trees.common.Status.INVALID)
    assert cleanup.ticks == 1 and cleanup.halts == 1      # ticked once on halt, then halted
    quiet = bt.TryCatch([Scripted("R"), Scripted("S")])
    tick(quiet)
    quiet.stop(py_trees.common.Status.INVALID)
    assert quiet.children[1].ticks == 0


def test_switch_matches_strings_numbers_and_enums_and_halts_the_old_case() -> None:
    root = xml('<Sequence><Script code="mode := 2"/>'
               '<Switch3 variable="{mode}" case_1="1" case_2="2.0" case_3="RIGHT">'
               '<Script code="hit := 1"/><Script code="hit := 2"/><Script code="hit := 3"/>'
               '<Script code="hit := 0"/></Switch3></Sequence>')
    assert tick(root) == S and storage("hit") == 2
    root = xml('<Sequence><Script code="mode := RIGHT"/>'
               '<Switch2 variable="{mode}" case_1="LEFT" case_2="RIGHT">'
               '<Script code="hit := 1"/><Script code="hit := 2"/><Script code="hit := 0"/></Switch2></Sequence>')
    assert tick(root) == S and storage("hit") == 2
    first, default = Scripted("R"), Scripted("S")
    switch = bt.Switch2([first, Scripted("S"), default], variable="{v}", case_1="a", case_2="b")
    py_trees.blackboard.Blackboard.set("/v", "a")
    assert tick(switch) == R
    py_trees.blackboard.Blackboard.set("/v", "zzz")
    assert tick(switch) == S and first.halts == 1 and default.ticks == 1
    with pytest.raises(TreeError, match="exactly 3 child nodes"):
        xml('<Switch2 variable="a"><AlwaysSuccess/><AlwaysSuccess/></Switch2>')


# --- decorators -----------------------------------------------------------------------


def test_loop_string_pops_one_value_per_tick_then_returns_if_empty() -> None:
    root = xml('<LoopString queue="north;east;south" value="{dir}"><Script code="seen := dir"/></LoopString>')
    assert [tick(root) for _ in range(4)] == [R, R, R, S]
    assert storage("seen") == "south"
    assert tick(root) == R and storage("seen") == "north"           # a new run copies the literal again
    empty = xml('<LoopInt queue="" value="{i}" if_empty="FAILURE"><AlwaysSuccess/></LoopInt>')
    assert tick(empty) == F
    skipped = xml('<LoopInt queue="" value="{i}" if_empty="SKIPPED"><AlwaysSuccess/></LoopInt>')
    assert tick(skipped) == SKIPPED


def test_loop_over_a_blackboard_list_pops_it_in_place_and_stops_at_a_failure() -> None:
    legs = [1.5, 2.0, 3.0]
    py_trees.blackboard.Blackboard.set("/legs", legs)
    child = Scripted("SF")
    node = bt.LoopDouble(child, queue="{legs}", value="{leg}")
    assert tick(node) == R and legs == [2.0, 3.0] and storage("leg") == 1.5
    assert tick(node) == F and legs == [3.0]
    py_trees.blackboard.Blackboard.set("/text", "true;false")
    flags = bt.LoopBool(Scripted("S"), queue="{text}", value="{flag}")
    assert tick(flags) == R and storage("flag") is True and storage("text") == "true;false"


def test_loop_over_a_blackboard_string_converts_it_once_for_the_nodes_life() -> None:
    """BT.CPP's LoopNode converts a string port value only while it holds no queue and
    keeps the converted queue: a second run over the same string has nothing left."""
    py_trees.blackboard.Blackboard.set("/areas", "lab;kitchen")
    node = bt.LoopString(Scripted("SSSS"), queue="{areas}", value="{area}", if_empty="FAILURE")
    assert [tick(node) for _ in range(3)] == [R, R, F] and storage("area") == "kitchen"
    py_trees.blackboard.Blackboard.set("/areas", "office")        # not read again
    assert tick(node) == F and storage("area") == "kitchen"
    node.stop(py_trees.common.Status.INVALID)                       # a halt keeps it too
    assert tick(node) == F


def test_loops_refuse_bad_literals_when_built() -> None:
    with pytest.raises(PortError, match="expects an integer, got 'x'"):
        bt.LoopInt(Scripted("S"), queue="1;x", value="{i}")
    with pytest.raises(PortError, match="SUCCESS, FAILURE or SKIPPED"):
        bt.LoopString(Scripted("S"), queue="a", value="{s}", if_empty="DONE")


def test_precondition_checks_once_until_the_child_finishes() -> None:
    root = xml('<Sequence><Script code="go := 1"/><Precondition if="go == 1" else="SKIPPED">'
               '<Script code="ran := 1"/></Precondition></Sequence>')
    assert tick(root) == S and storage("ran") == 1
    no = xml('<Precondition if="false" else="SUCCESS"><Script code="ran := 2"/></Precondition>')
    assert tick(no) == S and storage("ran") == 1
    child = Scripted("RS")
    node = bt.Precondition(child, **{"if": "{flag}"})
    py_trees.blackboard.Blackboard.set("/flag", "x := 1; x == 1")
    assert tick(node) == R
    py_trees.blackboard.Blackboard.set("/flag", "false")
    assert tick(node) == S and child.ticks == 2                     # not re-checked while running


def test_updated_nodes_follow_the_entry_write_count() -> None:
    root = xml('<Sequence><Script code="n := 1"/><WasEntryUpdated entry="n"/>'
               '<ForceSuccess><WasEntryUpdated entry="{missing}"/></ForceSuccess></Sequence>')
    assert tick(root) == S
    checker = bt.WasEntryUpdated(entry="k")
    assert tick(checker) == F                        # unset
    writer = bt.ScriptNode(code="k := 1")
    tree = bt.Sequence([writer, bt.SkipUnlessUpdated(Scripted("S"), entry="k")])
    assert tick(tree) == S and tree.children[1].decorated.ticks == 1
    waiting = bt.WaitValueUpdate(Scripted("S"), entry="k")
    holder = bt.Sequence([waiting])
    assert tick(holder) == S                          # k was written once since this node's start
    assert tick(holder) == R                          # not written again: WaitValueUpdate keeps RUNNING
    skip = bt.SkipUnlessUpdated(Scripted("S"), entry="k")
    tick(skip)
    assert tick(skip) == SKIPPED


def test_sleep_and_unset_blackboard() -> None:
    clock = [0]
    sleep = bt.Sleep(msec=50)
    sleep.setup(now_ns=lambda: clock[0])
    assert tick(sleep) == R
    clock[0] = 49_000_000
    assert tick(sleep) == R
    clock[0] = 50_000_000
    assert tick(sleep) == S
    assert tick(bt.Sleep(msec=0)) == S
    root = xml('<Sequence><Script code="gone := 1"/><UnsetBlackboard key="gone"/>'
               '<UnsetBlackboard key="never_set"/></Sequence>')
    assert tick(root) == S and storage("gone") is None


def test_sequence_star_is_refused_as_bt_cpp_refuses_it_by_default() -> None:
    with pytest.raises(TreeError, match="SequenceStar is BT.CPP 3's name.*SequenceWithMemory"):
        xml("<SequenceStar><AlwaysSuccess/></SequenceStar>")


# --- pre- and post-conditions ---------------------------------------------------------


def test_pre_conditions_in_bt_cpp_order_and_post_conditions() -> None:
    root = xml('<Sequence><Script code="a := 1; log := \'\'"/>'
               '<AlwaysFailure _failureIf="a == 2" _successIf="a == 1" _onSuccess="log := log .. \'s\'"'
               ' _post="log := log .. \'p\'"/>'
               '<AlwaysSuccess _skipIf="a == 1" _onSuccess="log := log .. \'never\'"/>'
               '<ForceSuccess><AlwaysSuccess _failureIf="true" _successIf="true" _onFailure="log := log .. \'f\'"/>'
               '</ForceSuccess></Sequence>')
    assert tick(root) == S and storage("log") == "spf"


def test_while_halts_a_running_node_and_it_is_skipped() -> None:
    child = Scripted("R")
    node = bt.KeepRunningUntilFailure(child)
    attach_conditions(node, {"_while": "go", "_onHalted": "halted := 1"})
    py_trees.blackboard.Blackboard.set("/go", True)
    assert tick(node) == R
    py_trees.blackboard.Blackboard.set("/go", False)
    assert tick(node) == SKIPPED and child.halts == 1 and storage("halted") == 1
    assert tick(bt.Sequence([node, Scripted("S")])) == S     # a Sequence steps over SKIPPED


def test_skip_if_is_not_rechecked_while_running() -> None:
    child = Scripted("RRS")
    node = bt.ForceSuccess(child)
    attach_conditions(node, {"_skipIf": "skip"})
    py_trees.blackboard.Blackboard.set("/skip", False)
    assert tick(node) == R
    py_trees.blackboard.Blackboard.set("/skip", True)
    assert tick(node) == R and tick(node) == S and child.ticks == 3
    assert tick(node) == SKIPPED


def test_a_script_error_while_ticking_names_node_attribute_and_position() -> None:
    root = xml('<AlwaysSuccess name="Probe" _post="count += 1"/>')
    with pytest.raises(PortError, match=r"AlwaysSuccess 'Probe': _post: blackboard entry 'count' does not exist "
                                        r"yet; use ':=' to create it at character 7 of script 'count \+= 1'"):
        tick(root)


def test_script_errors_on_load_name_node_and_position() -> None:
    with pytest.raises(TreeError, match=r"line 1: Script 'Set': port 'code': expected a value, got '\)' at "
                                        r"character 6 of script"):
        xml('<Script name="Set" code="x := )"/>')
    with pytest.raises(TreeError, match=r"Sequence: _while: invalid token '\$' at character 1"):
        xml('<Sequence _while="$x"><AlwaysSuccess/></Sequence>')
    with pytest.raises(TreeError, match=r"SubTree 'S': _skipIf: the string that starts here is not closed"):
        load_tree('<root BTCPP_format="4" main_tree_to_execute="M"><BehaviorTree ID="M">'
                  '<SubTree ID="S" _skipIf="\'x"/></BehaviorTree><BehaviorTree ID="S"><AlwaysSuccess/>'
                  '</BehaviorTree></root>', REG)


# --- every node survives export and load ----------------------------------------------

SCRIPTS = st.sampled_from(["x := 1", "a + 1 > 2", "s := 'leg' .. 2", "true", "n += 1; n < 3", "LEFT == 90"])
TEXT = st.text(alphabet="abc xyz-_.;:", max_size=8)
REFERENCE = st.sampled_from(["{k}", "{goal.x}", "{my-key}", "{@root}"])


def port_values(spec) -> st.SearchStrategy:
    values = {}
    for port in spec.ports:
        if port.direction == "output":
            strategy = REFERENCE
        elif port.name in ("code", "if"):
            strategy = SCRIPTS
        elif port.name in ("if_empty", "else"):
            strategy = st.sampled_from(["SUCCESS", "FAILURE", "SKIPPED"])
        elif port.name == "queue":
            item = {int: st.integers(-9, 9).map(str), float: st.floats(-9, 9).map(format_value),
                    bool: st.sampled_from(["true", "false"]), str: st.text(alphabet="abc", max_size=3)}
            strategy = st.lists(item[spec.cls.ITEM], max_size=3).map(";".join)
        elif port.type is int:
            low = int(port.minimum) if port.minimum is not None else -3
            strategy = st.integers(max(low, -3), 20 if spec.id not in ("Parallel", "ParallelAll") else 1)
        elif port.type is bool:
            strategy = st.booleans()
        elif port.type is float:
            strategy = st.floats(0, 100)
        elif spec.id in ("SetBlackboard", "UnsetBlackboard") and port.name != "value":
            strategy = st.sampled_from(["k", "goal.x", "my-key"])
        elif spec.id in ("WasEntryUpdated", "SkipUnlessUpdated", "WaitValueUpdate"):
            strategy = st.sampled_from(["k", "{k}", "{goal.x}"])
        else:
            strategy = st.one_of(TEXT, REFERENCE)
        values[port.name] = strategy if port.required else st.one_of(st.none(), strategy)
    return st.fixed_dictionaries(values).map(lambda d: {k: v for k, v in d.items() if v is not None})


def child_count(spec) -> int:
    rule = spec.children
    if rule in ("0", "1"):
        return int(rule)
    if rule.startswith(">="):
        return int(rule[2:])
    return int(rule.split("..")[0])


CONDITIONS = st.dictionaries(st.sampled_from(bt.scripted.PRE_CONDITIONS + bt.scripted.POST_CONDITIONS), SCRIPTS,
                             max_size=2)
NODE_IDS = sorted(spec.id for spec in REG if spec.builtin)


def signature(node: Behaviour) -> tuple:
    conditions = conditions_of(node)
    values = {k: format_value(v) for k, v in node.port_values().items()} if isinstance(node, PortsMixin) else {}
    return (REG.id_of(node), node.name, values, conditions.sources if conditions else {},
            tuple(signature(c) for c in node.children))


@settings(max_examples=len(NODE_IDS) * 6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(NODE_IDS).flatmap(lambda node_id: st.tuples(
    st.just(node_id), port_values(REG.get(node_id)), CONDITIONS, st.sampled_from([None, "Named node"]))))
def test_every_built_in_survives_export_and_load(case: tuple) -> None:
    node_id, ports, conditions, name = case
    spec = REG.get(node_id)
    children = [bt.AlwaysSuccess() for _ in range(child_count(spec))]
    node = spec.build(name or node_id, children, ports)
    if conditions:
        attach_conditions(node, conditions, REG.enums)
    holder = bt.Sequence([node], name="Holder")
    text = export_tree(holder, REG)
    loaded = build_tree(parse_document(text, REG), REG)   # random keys: no dataflow to check
    assert signature(loaded) == signature(holder)
    assert export_tree(loaded, REG) == text


def test_the_property_test_covers_all_41_built_ins_and_the_registry_has_42_with_subtree() -> None:
    assert len(NODE_IDS) == 41 and "SubTree" not in NODE_IDS
    assert {"Switch6", "LoopString", "WaitValueUpdate", "ScriptCondition", "TryCatch"} <= set(NODE_IDS)


def test_writes_from_outside_the_tree_count_as_updates() -> None:
    # the runner writes @observation and @battery_low every tick with set_entry
    from behaviours.base import set_entry

    checker = bt.WasEntryUpdated(entry="@battery_low")
    set_entry("/battery_low", False)
    assert tick(checker) == S and tick(checker) == F
    set_entry("/battery_low", False)      # the same value written again is an update, as in BT.CPP
    assert tick(checker) == S
