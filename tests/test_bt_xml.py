"""BT.CPP v4 XML: validation errors (file, line, one sentence), safety, export and the
load -> export -> load identity."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
import py_trees
from py_trees.behaviour import Behaviour

from behaviours.base import PortsMixin, format_value, is_reference, reset_blackboard
from mission import bt
from mission.xml import (MAX_BYTES, MAX_DEPTH, MAX_NODES, TreeError, export_tree, load_tree, parse_document,
                         render_tree, to_dot, tree_nodes_model)
from tests.badinput import run_cli
from tests.test_bt_support import S, IsClear, Move, registry, tick

REG = registry()


@pytest.fixture(autouse=True)
def clean_blackboard():
    reset_blackboard()
    yield
    reset_blackboard()


def doc(body: str, root_attrs: str = 'BTCPP_format="4"') -> str:
    return f'<?xml version="1.0"?>\n<root {root_attrs}>\n{body}\n</root>\n'


def tree(body: str, tree_id: str = "Main") -> str:
    return f'  <BehaviorTree ID="{tree_id}">\n{body}\n  </BehaviorTree>'


def error_for(tmp_path: Path, text: str, name: str = "mission.xml", **kwargs) -> str:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    with pytest.raises(TreeError) as info:
        load_tree(path, REG, **kwargs)
    message = str(info.value)
    assert message.startswith(f"{path}: line "), message
    assert "\n" not in message
    return message


# --- loading --------------------------------------------------------------------------

MISSION = doc(tree("""    <Sequence name="mission">
      <Move distance="2.5" label="out"/>
      <SubTree ID="Search" obstacle="{obstacle}" _autoremap="false"/>
      <RetryUntilSuccessful num_attempts="3"><Condition ID="IsClear" what="none"/></RetryUntilSuccessful>
    </Sequence>""") + "\n" + tree("""    <ReactiveFallback>
      <IsClear/>
      <ForceFailure><Move distance="1"/></ForceFailure>
    </ReactiveFallback>""", "Search"), 'BTCPP_format="4" main_tree_to_execute="Main"')


def test_load_builds_py_trees_nodes_with_names_and_ports() -> None:
    root = load_tree(MISSION, REG)
    assert isinstance(root, bt.Sequence) and root.name == "mission"
    move, sub, retry = root.children
    assert isinstance(move, Move) and move.port_values() == {"distance": "2.5", "label": "out"}
    assert isinstance(sub, bt.SubTree) and sub.tree_id == "Search" and sub.remapping == {"obstacle": "{obstacle}"}
    assert isinstance(sub.decorated, bt.ReactiveFallback)
    assert isinstance(retry.decorated, IsClear)


def test_loaded_tree_runs() -> None:
    root = load_tree(MISSION, REG)
    from mission.bt import SetBlackboard, Sequence
    main = Sequence([SetBlackboard(value="none", output_key="obstacle"), root])
    assert tick(main) == S


def test_single_tree_needs_no_main_and_main_tree_overrides(tmp_path: Path) -> None:
    assert isinstance(load_tree(doc(tree("<AlwaysSuccess/>")), REG), bt.AlwaysSuccess)
    root = load_tree(MISSION, REG, main_tree="Search")
    assert isinstance(root, bt.ReactiveFallback)


def test_load_from_a_path(tmp_path: Path) -> None:
    path = tmp_path / "m.xml"
    path.write_text(MISSION)
    assert isinstance(load_tree(path, REG), bt.Sequence)
    assert isinstance(load_tree(str(path), REG), bt.Sequence)


# --- every validation error -----------------------------------------------------------

@pytest.mark.parametrize("text, line, words", [
    ("<root BTCPP_format='4'>\n<BehaviorTree>\n<Sequence>\n</BehaviorTree></root>", 4, ["malformed XML"]),
    ("", 1, ["malformed XML"]),
    ('<tree BTCPP_format="4"/>', 1, ["<root"]),
    ('<root BTCPP_format="3">' + tree("<AlwaysSuccess/>") + "</root>", 1, ["version 4"]),
    (doc(tree('    <Mvoe distance="1"/>')), 4, ["unknown node 'Mvoe'", "did you mean 'Move'?"]),
    (doc(tree("    <ReactveSequence><AlwaysSuccess/></ReactveSequence>")), 4, ["did you mean 'ReactiveSequence'?"]),
    (doc(tree("    <Frobnicate/>")), 4, ["unknown node 'Frobnicate'", "cosearch tree nodes"]),
    (doc(tree("    <Move/>")), 4, ["Move", "'distance'", "required"]),
    (doc(tree('    <Move distance="1" distanse="2"/>')), 4, ["unknown port 'distanse'", "did you mean 'distance'"]),
    (doc(tree('    <Move distance="1" _skipIf="x :="/>')), 4, ["Move: _skipIf", "expected a value", "character 5"]),
    (doc(tree('    <Script code="a = = 1"/>')), 4, ["Script: port 'code'", "expected a value", "character 5"]),
    (doc(tree('    <SequenceStar><AlwaysSuccess/></SequenceStar>')), 4, ["SequenceStar", "SequenceWithMemory"]),
    (doc(tree('    <IfThenElse><AlwaysSuccess/></IfThenElse>')), 4, ["IfThenElse", "2 or 3 child nodes", "it has 1"]),
    (doc(tree('    <Switch2 variable="a"><AlwaysSuccess/></Switch2>')), 4, ["Switch2", "exactly 3", "it has 1"]),
    (doc(tree('    <LoopString queue="a;b"><AlwaysSuccess/></LoopString>')), 4, ["'value'", "required"]),
    (doc(tree('    <Move distance="1" _weird="x"/>')), 4, ["unknown attribute '_weird'"]),
    (doc(tree('\n    <RetryUntilSuccessful num_attempts="three">\n<AlwaysSuccess/></RetryUntilSuccessful>')), 5,
     ["'num_attempts'", "an integer", "'three'"]),
    (doc(tree('    <Timeout msec="-5"><AlwaysSuccess/></Timeout>')), 4, ["'msec'", "at least 0"]),
    (doc(tree('    <Move distance="{not a key}"/>')), 4, ["not a valid blackboard reference"]),
    (doc(tree('    <IsClear seen="plain"/>')), 4, ["'seen'", "output"]),
    (doc(tree('    <SubTree ID="Serch"/>') + tree("<AlwaysSuccess/>", "Search")), 4,
     ["unknown subtree 'Serch'", "did you mean 'Search'?"]),
    (doc(tree('    <SubTree ID="B"/>', "A") + "\n" + tree('\n    <SubTree ID="A"/>', "B"), 'BTCPP_format="4" '
         'main_tree_to_execute="A"'), 8, ["includes itself", "A -> B -> A"]),
    (doc(tree('    <SubTree ID="Main"/>')), 4, ["includes itself"]),
    (doc(tree("    <Sequence/>")), 4, ["Sequence", "at least one child"]),
    (doc(tree("    <Inverter><AlwaysSuccess/><AlwaysSuccess/></Inverter>")), 4, ["exactly one child", "it has 2"]),
    (doc(tree("    <Inverter/>")), 4, ["exactly one child", "it has 0"]),
    (doc(tree('    <Move distance="1"><AlwaysSuccess/></Move>')), 4, ["an Action", "must not have child"]),
    (doc(tree('    <SubTree ID="S"><AlwaysSuccess/></SubTree>') + tree("<AlwaysSuccess/>", "S")), 4,
     ["must not have child"]),
    (doc('  <BehaviorTree ID="Main"><AlwaysSuccess/><AlwaysSuccess/></BehaviorTree>'), 3, ["exactly one child"]),
    (doc('  <BehaviorTree ID="Main"/>'), 3, ["exactly one child", "it has 0"]),
    (doc(tree("<AlwaysSuccess/>", "A") + tree("<AlwaysSuccess/>", "B")), 2, ["main_tree_to_execute"]),
    (doc(tree("<AlwaysSuccess/>", "A"), 'BTCPP_format="4" main_tree_to_execute="a"'), 2,
     ["main tree 'a'", "did you mean 'A'?"]),
    (doc(tree("<AlwaysSuccess/>", "A") + tree("<AlwaysSuccess/>", "A")), 5, ["defined twice", "line 3"]),
    (doc(tree("<AlwaysSuccess/>", "Move")), 3, ["registered node"]),
    (doc('  <include path="other.xml"/>\n' + tree("<AlwaysSuccess/>")), 3, ["<include> is not supported"]),
    (doc(tree('    <Parallel success_count="3"><AlwaysSuccess/><AlwaysSuccess/></Parallel>')), 4,
     ["success_count 3", "it has 2"]),
    (doc(tree('    <ParallelAll max_failures="3"><AlwaysSuccess/><AlwaysSuccess/></ParallelAll>')), 4,
     ["max_failures 3", "it has 2"]),
    (doc(tree('    <Action ID="Sequence"><AlwaysSuccess/></Action>')), 4, ["Sequence is a Control"]),
    (doc(tree('    <Sequence ID="x"><AlwaysSuccess/></Sequence>')), 4, ["must not have an ID"]),
    (doc(tree("    <Action/>")), 4, ["needs an ID"]),
    (doc(tree("    <Sequence>hello<AlwaysSuccess/></Sequence>")), 4, ["unexpected text 'hello'"]),
    (doc(tree('    <SubTree ID="S" _autoremap="maybe"/>') + tree("<AlwaysSuccess/>", "S")), 4, ["_autoremap"]),
    (doc("  <Sequence/>"), 3, ["unexpected <Sequence>"]),
    (doc(tree("    <BehaviorTree/>")), 4, ["not allowed inside"]),
])
def test_validation_errors_name_the_file_and_line(tmp_path: Path, text: str, line: int, words: list[str]) -> None:
    message = error_for(tmp_path, text)
    assert f": line {line}: " in message, message
    assert all(word in message for word in words), message


def test_subtree_models_check_instances(tmp_path: Path) -> None:
    model = """  <TreeNodesModel>
    <SubTree ID="Search"><input_port name="target"/><input_port name="mode" default="fast"/></SubTree>
  </TreeNodesModel>"""
    sub = tree('    <Sequence><SetBlackboard value="{mode}" output_key="seen"/><AlwaysSuccess/></Sequence>', "Search")
    missing = doc(tree('    <SubTree ID="Search"/>') + sub + model, 'BTCPP_format="4" main_tree_to_execute="Main"')
    assert "port 'target'" in error_for(tmp_path, missing) and "remapped" in error_for(tmp_path, missing)
    typo = doc(tree('    <SubTree ID="Search" targt="{x}"/>') + sub + model,
               'BTCPP_format="4" main_tree_to_execute="Main"')
    assert "did you mean 'target'?" in error_for(tmp_path, typo)
    ok = doc(tree('    <SubTree ID="Search" target="{x}"/>') + sub + model,
             'BTCPP_format="4" main_tree_to_execute="Main"')
    root = load_tree(ok, REG)
    assert root.remapping == {"target": "{x}", "mode": "fast"}      # the model's default, as in BT.CPP
    tick(root)
    from py_trees.blackboard import Blackboard
    assert Blackboard.storage["/Search/seen"] == "fast"


def test_deep_nesting_is_rejected(tmp_path: Path) -> None:
    depth = MAX_DEPTH + 5
    body = "<Inverter>" * depth + "<AlwaysSuccess/>" + "</Inverter>" * depth
    assert "nested more than" in error_for(tmp_path, doc(tree(body)))


def test_deep_subtree_chains_are_rejected(tmp_path: Path) -> None:
    trees = [tree(f'<Inverter><Inverter><SubTree ID="T{i + 1}"/></Inverter></Inverter>', f"T{i}") for i in range(60)]
    trees.append(tree("<AlwaysSuccess/>", "T60"))
    message = error_for(tmp_path, doc("\n".join(trees), 'BTCPP_format="4" main_tree_to_execute="T0"'))
    assert "deep" in message


def test_huge_files_are_rejected_before_parsing(tmp_path: Path) -> None:
    padding = "<!-- " + "x" * (MAX_BYTES + 10) + " -->"
    message = error_for(tmp_path, doc(tree("<AlwaysSuccess/>") + padding))
    assert "limit" in message
    with pytest.raises(TreeError, match="limit"):
        load_tree(doc(tree("<AlwaysSuccess/>") + padding), REG)


def test_too_many_elements_are_rejected(tmp_path: Path) -> None:
    body = "<Sequence>" + "<AlwaysSuccess/>" * 25_000 + "</Sequence>"
    assert "more than" in error_for(tmp_path, doc(tree(body)))


def test_exponential_subtree_expansion_is_rejected_without_building(tmp_path: Path) -> None:
    trees = [tree("<Sequence>" + f'<SubTree ID="T{i + 1}"/>' * 10 + "</Sequence>", f"T{i}") for i in range(6)]
    trees.append(tree("<AlwaysSuccess/>", "T6"))
    start = time.perf_counter()
    message = error_for(tmp_path, doc("\n".join(trees), 'BTCPP_format="4" main_tree_to_execute="T0"'))
    assert f"more than the limit of {MAX_NODES}" in message
    assert time.perf_counter() - start < 2


# --- hostile XML ----------------------------------------------------------------------

BILLION_LAUGHS = """<?xml version="1.0"?>
<!DOCTYPE root [
  <!ENTITY lol "lol">
  <!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
  <!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">
  <!ENTITY lol4 "&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;">
  <!ENTITY lol5 "&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;">
  <!ENTITY lol6 "&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;">
  <!ENTITY lol7 "&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;">
  <!ENTITY lol8 "&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;">
  <!ENTITY lol9 "&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;">
]>
<root BTCPP_format="4"><BehaviorTree ID="Main"><SetBlackboard value="&lol9;" output_key="x"/></BehaviorTree></root>
"""


def test_billion_laughs_is_rejected_not_expanded(tmp_path: Path) -> None:
    start = time.perf_counter()
    message = error_for(tmp_path, BILLION_LAUGHS)
    assert "line 2" in message and "not allowed" in message
    assert time.perf_counter() - start < 1


@pytest.mark.parametrize("text", [
    '<?xml version="1.0"?>\n<!DOCTYPE root [<!ENTITY xxe SYSTEM "file:///etc/passwd">]>\n'
    '<root BTCPP_format="4"><BehaviorTree ID="M"><SetBlackboard value="&xxe;" output_key="x"/></BehaviorTree></root>',
    '<?xml version="1.0"?>\n<!DOCTYPE root SYSTEM "http://example.invalid/evil.dtd">\n<root BTCPP_format="4"/>',
    '<?xml version="1.0"?>\n<!DOCTYPE root [<!ENTITY % p SYSTEM "file:///etc/passwd"> %p;]>\n<root/>',
])
def test_external_entities_and_dtds_are_rejected(tmp_path: Path, text: str) -> None:
    assert "not allowed" in error_for(tmp_path, text)


def test_an_undeclared_entity_is_malformed_not_resolved(tmp_path: Path) -> None:
    text = doc(tree('<SetBlackboard value="&xxe;" output_key="x"/>'))
    assert "malformed XML (undefined entity" in error_for(tmp_path, text)


def test_an_unreadable_file_is_a_tree_error(tmp_path: Path) -> None:
    with pytest.raises(TreeError, match="cannot read"):
        load_tree(tmp_path / "missing.xml", REG)


# --- export ---------------------------------------------------------------------------

def test_export_writes_every_subtree_and_a_model_of_the_custom_nodes() -> None:
    out = export_tree(load_tree(MISSION, REG), REG)
    assert out.startswith('<?xml version="1.0" encoding="UTF-8"?>\n<root BTCPP_format="4" main_tree_to_execute="Main">')
    assert '<BehaviorTree ID="Search">' in out and '<SubTree ID="Search" obstacle="{obstacle}"/>' in out
    assert '<Action ID="Move">' in out and '<Condition ID="IsClear">' in out
    assert '<input_port name="distance" type="double">metres to move</input_port>' in out
    assert '<input_port name="count" type="int" default="1">how many times</input_port>' in out
    assert '<output_port name="seen" type="std::string" default="{last_seen}">' in out
    assert "<description>Test action with one port of each type.</description>" in out
    assert '<SubTree ID="Search">\n            <input_port name="obstacle"/>' in out
    assert 'ID="Sequence"' not in out and 'ID="RetryUntilSuccessful"' not in out  # Groot2 knows the built-ins


def test_load_export_load_is_the_identity() -> None:
    once = export_tree(load_tree(MISSION, REG), REG)
    assert export_tree(load_tree(once, REG), REG) == once


def test_export_of_a_python_built_tree() -> None:
    root = bt.Sequence([Move(distance=1.5, fast=True), bt.Timeout(IsClear(what="{obstacle}"), msec=200),
                        bt.SubTree("Leg", Move(distance=0.25), name="leg one", autoremap=True)], name="main")
    out = export_tree(root, REG, tree_id="Demo")
    assert '<Move distance="1.5" fast="true"/>' in out and '<Timeout msec="200">' in out
    assert '<SubTree ID="Leg" name="leg one" _autoremap="true"/>' in out
    again = load_tree(out, REG)
    assert again.name == "main" and again.children[0].port("fast") is True
    assert export_tree(again, REG) == out


def test_export_rejects_what_it_cannot_write() -> None:
    class Unregistered(Move):
        pass
    with pytest.raises(ValueError, match="not registered"):
        export_tree(bt.Sequence([Unregistered(distance=1)]), REG)
    clash = bt.Sequence([bt.SubTree("Leg", Move(distance=1)), bt.SubTree("Leg", Move(distance=2))])
    with pytest.raises(ValueError, match="different trees"):
        export_tree(clash, REG)
    same = bt.Sequence([bt.SubTree("Leg", Move(distance=1)), bt.SubTree("Leg", Move(distance=1))])
    assert export_tree(same, REG).count('<BehaviorTree ID="Leg">') == 1
    with pytest.raises(ValueError, match="contains itself"):
        export_tree(bt.SubTree("Leg", bt.SubTree("Leg", Move(distance=1))), REG)


def test_tree_nodes_model_lists_every_registered_leaf() -> None:
    palette = tree_nodes_model(REG)
    assert '<Action ID="Move">' in palette and '<Condition ID="IsClear">' in palette
    assert "Sequence" not in palette
    parse_document(palette.replace("</root>", tree("<AlwaysSuccess/>") + "</root>"), REG)


def test_dot_and_unicode_rendering_show_ports() -> None:
    root = load_tree(MISSION, REG)
    dot = to_dot(root, REG)
    assert dot.startswith("digraph") and 'label="Move\\ndistance=2.5\\nlabel=out"' in dot
    assert dot.count("->") == sum(1 for _ in root.iterate()) - 1
    text = render_tree(root, REG)
    assert text.splitlines()[0] == 'Sequence "mission"'
    assert "├── Move  distance=2.5 label=out" in text
    assert "│   └── ReactiveFallback" in text
    assert "[-] Sequence" in render_tree(root, REG, show_status=True)


# --- the round trip on random trees ---------------------------------------------------

XML_TEXT = st.text(st.characters(blacklist_categories=("Cs", "Cc"), whitelist_characters="\n\r\t"), max_size=12)
KEYS = st.sampled_from(["a", "b", "target", "_private", "@root"])
REFERENCE = KEYS.map(lambda k: "{" + k + "}")
NAMES = st.one_of(st.none(), XML_TEXT)
STRINGS = st.one_of(XML_TEXT.filter(lambda s: not is_reference(s)), REFERENCE)


def leaf_specs() -> st.SearchStrategy:
    move = st.fixed_dictionaries({"distance": st.one_of(st.floats(allow_nan=False, allow_infinity=False), REFERENCE)},
                                 optional={"label": STRINGS, "count": st.integers(0, 10**6), "fast": st.booleans()})
    is_clear = st.fixed_dictionaries({}, optional={"what": STRINGS, "seen": REFERENCE})
    set_bb = st.fixed_dictionaries({"value": STRINGS, "output_key": st.sampled_from(["a", "b", "_c"])})
    return st.one_of(
        st.tuples(st.just("Move"), NAMES, move),
        st.tuples(st.just("IsClear"), NAMES, is_clear),
        st.tuples(st.just("SetBlackboard"), NAMES, set_bb),
        st.tuples(st.sampled_from(["AlwaysSuccess", "AlwaysFailure"]), NAMES, st.just({})),
    )


DECORATOR_PORTS = {
    "Inverter": st.just({}), "ForceSuccess": st.just({}), "ForceFailure": st.just({}),
    "KeepRunningUntilFailure": st.just({}),
    "RetryUntilSuccessful": st.fixed_dictionaries({"num_attempts": st.integers(-1, 20)}),
    "Repeat": st.fixed_dictionaries({"num_cycles": st.integers(-1, 20)}),
    "Timeout": st.fixed_dictionaries({"msec": st.one_of(st.integers(0, 10**6), REFERENCE)}),
    "Delay": st.fixed_dictionaries({"delay_msec": st.integers(0, 10**6)}),
    "RunOnce": st.fixed_dictionaries({}, optional={"then_skip": st.booleans()}),
}


def extend(children: st.SearchStrategy) -> st.SearchStrategy:
    control = st.tuples(st.sampled_from(["Sequence", "ReactiveSequence", "SequenceWithMemory", "Fallback",
                                         "ReactiveFallback"]), NAMES, st.just({}),
                        st.lists(children, min_size=1, max_size=4))
    parallel = st.lists(children, min_size=1, max_size=4).flatmap(lambda kids: st.tuples(
        st.just("Parallel"), NAMES,
        st.fixed_dictionaries({}, optional={"success_count": st.integers(-len(kids) - 1, len(kids)),
                                            "failure_count": st.integers(-len(kids) - 1, len(kids))}),
        st.just(kids)))
    decorator = st.sampled_from(sorted(DECORATOR_PORTS)).flatmap(lambda d: st.tuples(
        st.just(d), NAMES, DECORATOR_PORTS[d], st.lists(children, min_size=1, max_size=1)))
    subtree = st.tuples(st.just("SubTree"), NAMES,
                        st.dictionaries(st.sampled_from(["a", "b", "target", "mode"]),
                                        st.one_of(REFERENCE, st.just("{=}"), XML_TEXT), max_size=3),
                        st.lists(children, min_size=1, max_size=1), st.booleans())
    return st.one_of(control, parallel, decorator, subtree)


TREES = st.recursive(leaf_specs(), extend, max_leaves=12)


def build(spec: tuple, counter: list[int]) -> Behaviour:
    node_id, name, ports = spec[0], spec[1], spec[2]
    if node_id == "SubTree":
        counter[0] += 1
        return bt.SubTree(f"T{counter[0]}", build(spec[3][0], counter), name=name, autoremap=spec[4],
                          remapping=ports)
    entry = REG.get(node_id)
    children = [build(child, counter) for child in spec[3]] if len(spec) > 3 else []
    return entry.build(name, children, dict(ports))


def signature(node: Behaviour) -> tuple:
    if isinstance(node, bt.SubTree):
        values = {k: format_value(v) for k, v in node.remapping.items()}
        return ("SubTree", node.tree_id, node.name, values, node.autoremap, signature(node.decorated))
    values = {k: format_value(v) for k, v in node.port_values().items()} if isinstance(node, PortsMixin) else {}
    return (REG.id_of(node), node.name, values, tuple(signature(c) for c in node.children))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(TREES)
def test_random_trees_survive_export_and_load(spec: tuple) -> None:
    root = build(spec, [0])
    first = export_tree(root, REG)
    loaded = load_tree(first, REG)
    assert signature(loaded) == signature(root)
    assert export_tree(loaded, REG) == first


def test_a_file_without_btcpp_format_loads_with_a_warning(tmp_path: Path) -> None:
    # BT.CPP prints a warning and reads it as v4; unknown <root>/<BehaviorTree> attributes are ignored
    path = tmp_path / "old.xml"
    path.write_text('<root main_tree_to_execute="Main" groot_version="1.0">\n'
                    '  <BehaviorTree ID="Main" _fullpath="" editor_x="3"><AlwaysSuccess/></BehaviorTree>\n</root>')
    with pytest.warns(UserWarning, match=r"old.xml: line 1: .*no BTCPP_format"):
        root = load_tree(path, REG)
    assert tick(root) == S
    outcome = run_cli("tree", "validate", path)
    assert outcome.code == 0, outcome
    assert outcome.err.count("\n") == 1 and outcome.err.startswith("cosearch: warning: "), outcome
    assert "no BTCPP_format" in outcome.err


def test_references_with_spaces_and_keys_with_dots_and_dashes() -> None:
    # BT.CPP strips the spaces around a " {k} " reference; keys may hold '.' and '-'
    root = load_tree(doc(tree('    <Sequence>\n      <SetBlackboard value="3" output_key="goal.x"/>\n'
                              '      <SetBlackboard value=" {goal.x} " output_key="my-key"/>\n'
                              '      <ScriptCondition code="@answer == 3" _onSuccess="done := true"/>\n'
                              '    </Sequence>')).replace("<Sequence>", '<Sequence>\n      '
                                                             '<SetBlackboard value="3" output_key="answer"/>', 1),
                     REG)
    assert tick(root) == S
    storage = py_trees.blackboard.Blackboard.storage
    assert storage["/goal%2Ex"] == "3" and storage["/my-key"] == "3" and storage["/done"] is True
    assert 'value="{goal.x}"' in export_tree(root, REG)
