"""Broken behaviour-tree XML: whatever the file, `cosearch tree validate` (and `cosearch run`)
answer with one sentence naming the file and line and exit 2, or accept it; never a
traceback or a hang. The loader (mission.xml) raises TreeError and nothing else.

Inputs: the bundled trees damaged byte by byte (cut short, bits flipped, bytes inserted,
non-UTF-8), mutated element by element (unknown nodes and ports, wrong types, NaN, huge
numbers, deep nesting), random documents, and the classic XML attacks."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mission.missions import mission_registry
from behaviours.base import PortError
from mission.xml import MAX_BYTES, MAX_DEPTH, TreeError, load_tree
from tests.badinput import TREES, assert_no_crash, assert_one_sentence, damaged_bytes, fuzz_settings, run_cli

REGISTRY = mission_registry()
NODES = sorted(REGISTRY.names())
BAD_VALUES = ["nan", "NaN", "inf", "-inf", "1e308", "-1e308", "1e999", "99999999999999999999999999", "-1", "",
              " ", "abc", "{", "{bad key}", "{}", "0x10", "1,5", "true", "\u2603", "\x01"]


def _validate(tmp_path: Path, data: bytes, name: str = "tree.xml"):
    path = tmp_path / name
    path.write_bytes(data)
    return path, run_cli("tree", "validate", path)


def _loader_answer(data: bytes, tmp_path: Path) -> str | None:
    """The loader itself: a tree, or TreeError; anything else escapes and fails the test."""
    path = tmp_path / "direct.xml"
    path.write_bytes(data)
    try:
        load_tree(path, REGISTRY)
    except TreeError as exc:
        message = str(exc)
        assert "\n" not in message and message.startswith(f"{path}: line "), message
        return message
    return None


# Byte-level damage of the bundled trees ----------------------------------------------------
@fuzz_settings(60)
@given(data=st.data(), tree=st.sampled_from(TREES))
def test_a_damaged_bundled_tree_is_one_sentence_or_still_valid(tmp_path, data, tree):
    damaged = data.draw(damaged_bytes(tree.read_bytes()))
    path, outcome = _validate(tmp_path, damaged)
    if outcome.code == 0:
        assert outcome.out.startswith(f"{path}: OK"), outcome
    else:
        assert_one_sentence(outcome, f"{path}: line ")
    assert (_loader_answer(damaged, tmp_path) is None) == (outcome.code == 0)


@pytest.mark.parametrize("tree", TREES, ids=lambda p: p.stem)
def test_every_truncation_of_a_tree_is_reported_with_its_line(tmp_path, tree):
    text = tree.read_bytes()
    # Every cut inside the document (a cut after </root> leaves it whole) says where.
    end = text.rindex(b"</root>")
    for cut in range(0, end, max(1, end // 97)):
        path, outcome = _validate(tmp_path, text[:cut])
        assert_one_sentence(outcome, f"{path}: line ")


# Element-level mutations ---------------------------------------------------------------------
def _elements(root: ET.Element) -> list[ET.Element]:
    return [e for e in root.iter() if e.tag not in ("root", "TreeNodesModel") and e.tag not in
            ("input_port", "output_port", "inout_port", "description")]


@st.composite
def mutated_tree(draw) -> tuple[bytes, str | None]:
    """(XML, a text the error must name, or None when the mutation may leave it valid)."""
    root = ET.fromstring(draw(st.sampled_from(TREES)).read_bytes())   # our own files: trusted
    elements = _elements(root)
    target = draw(st.sampled_from(elements))
    kind = draw(st.sampled_from(["unknown_node", "unknown_port", "bad_value", "drop_attr", "drop_children",
                                 "duplicate_child", "nest", "text", "script_attr"]))
    must_name = None
    if kind == "unknown_node" and target.tag != "BehaviorTree":
        name = draw(st.sampled_from(["Sequense", "FlyLegs", "Fly Leg", "os.system", "__import__", "Subtree",
                                     "TakeOff2", "include", "x" * 300]))
        if name == "Fly Leg":
            target.tag = "FlyLeg x"   # not even a name: malformed XML after serialising
        else:
            target.tag = name
            must_name = name[:40] if name != "include" else "include"
    elif kind == "unknown_port" and target.tag not in ("root", "BehaviorTree", "SubTree") and not any(
            target in list(model.iter()) for model in root.iter("TreeNodesModel")):
        # (unknown attributes of <root> and <BehaviorTree> are ignored, as BT.CPP ignores them,
        # and so are those of the informative TreeNodesModel)
        port = draw(st.sampled_from(["altitde", "distanse", "speed", "__class__", "exec", "marker2"]))
        value = draw(st.sampled_from(BAD_VALUES + ["1.0"]))
        target.set(port, value)
        # A control character XML 1.0 forbids makes the file malformed: then the sentence names
        # the line, not the port (found by make fuzz at scale 10).
        malformed = any(ord(c) < 32 and c not in "\t\n\r" for c in value)
        must_name = None if malformed else port
    elif kind == "bad_value" and target.attrib:
        key = draw(st.sampled_from(sorted(target.attrib)))
        target.set(key, draw(st.sampled_from(BAD_VALUES)))
    elif kind == "drop_attr" and target.attrib:
        del target.attrib[draw(st.sampled_from(sorted(target.attrib)))]
    elif kind == "drop_children" and len(target):
        del target[:]
    elif kind == "duplicate_child" and len(target):
        target.append(ET.fromstring(ET.tostring(target[0])))
    elif kind == "nest":
        inner = target
        for _ in range(draw(st.integers(1, 100))):
            wrapper = ET.Element(draw(st.sampled_from(["Inverter", "ForceSuccess", "Sequence"])))
            wrapper.append(inner)
            inner = wrapper
        parent = next((p for p in root.iter() if target in list(p)), None)
        if parent is not None:
            parent[list(parent).index(target)] = inner
    elif kind == "text":
        target.text = draw(st.sampled_from(["hello", "1.0", "&amp;", "\u00e9"]))
    elif kind == "script_attr" and target.tag not in ("BehaviorTree",):
        target.set(draw(st.sampled_from(["_skipIf", "_successIf", "_while", "_post"])), "import os")
        must_name = None
    return ET.tostring(root, encoding="utf-8"), must_name


@fuzz_settings(60)
@given(case=mutated_tree())
def test_a_mutated_tree_is_one_sentence_naming_what_is_wrong(tmp_path, case):
    data, must_name = case
    path, outcome = _validate(tmp_path, data)
    if must_name is not None:
        assert_one_sentence(outcome, f"{path}: line ", must_name)
    elif outcome.code != 0:
        assert_one_sentence(outcome, f"{path}: line ")


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1e999", "abc", "", "1,0", "{bad key}"])
@pytest.mark.parametrize("port", ["altitude"])
def test_a_number_port_that_is_not_a_finite_number_is_refused(tmp_path, port, value):
    data = f'<root BTCPP_format="4"><BehaviorTree><TakeOff {port}="{value}"/></BehaviorTree></root>'.encode()
    path, outcome = _validate(tmp_path, data)
    assert_one_sentence(outcome, f"{path}: line 1", "TakeOff", port)


@pytest.mark.parametrize("node,port", [("Repeat", "num_cycles"), ("RetryUntilSuccessful", "num_attempts"),
                                       ("Timeout", "msec"), ("Delay", "delay_msec")])
@pytest.mark.parametrize("value", ["nan", "1e9", "1.5", "-x", ""])
def test_an_integer_port_that_is_not_an_integer_is_refused(tmp_path, node, port, value):
    data = (f'<root BTCPP_format="4"><BehaviorTree><{node} {port}="{value}"><AlwaysSuccess/></{node}>'
            f'</BehaviorTree></root>').encode()
    path, outcome = _validate(tmp_path, data)
    assert_one_sentence(outcome, f"{path}: line 1", node, port)


# Random documents ---------------------------------------------------------------------------
_attr_names = st.sampled_from(["name", "ID", "marker", "altitude", "distance", "direction", "duration",
                               "num_attempts", "msec", "pattern", "side", "_autoremap", "x"])
_attr_values = st.one_of(st.sampled_from(BAD_VALUES + ["1.0", "3", "target", "forward", "MainTree"]),
                         st.text(st.characters(blacklist_categories=("Cs", "Cc")), max_size=8))


@st.composite
def random_element(draw, depth: int = 0) -> ET.Element:
    tag = draw(st.sampled_from(NODES + ["SubTree", "BehaviorTree", "root", "Unknown", "Action", "Control"]))
    element = ET.Element(tag, draw(st.dictionaries(_attr_names, _attr_values, max_size=3)))
    if depth < 4:
        for child in draw(st.lists(random_element(depth + 1), max_size=3)):
            element.append(child)
    return element


@fuzz_settings(50)
@given(body=st.lists(random_element(), min_size=0, max_size=3),
       root_attrs=st.dictionaries(st.sampled_from(["BTCPP_format", "main_tree_to_execute", "version"]),
                                  st.sampled_from(["4", "3", "MainTree", "", "x"]), max_size=2))
def test_a_random_document_never_crashes_the_loader(tmp_path, body, root_attrs):
    root = ET.Element("root", root_attrs)
    for i, element in enumerate(body):
        tree = ET.SubElement(root, "BehaviorTree", {"ID": f"T{i}"} if len(body) > 1 else {})
        tree.append(element)
    data = ET.tostring(root, encoding="utf-8")
    path, outcome = _validate(tmp_path, data)
    if outcome.code != 0:
        assert_one_sentence(outcome, f"{path}: line ")


@fuzz_settings(40)
@given(data=st.binary(max_size=300))
def test_random_bytes_are_one_sentence(tmp_path, data):
    path, outcome = _validate(tmp_path, data)
    assert_one_sentence(outcome, f"{path}: line ")


# The classic attacks and the odd files ------------------------------------------------------
BILLION_LAUGHS = b"""<?xml version="1.0"?>
<!DOCTYPE lolz [
 <!ENTITY lol "lol">
 <!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
 <!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">
 <!ENTITY lol4 "&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;">
 <!ENTITY lol9 "&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;">
]>
<root BTCPP_format="4"><BehaviorTree><Sequence name="&lol9;"><AlwaysSuccess/></Sequence></BehaviorTree></root>
"""
QUADRATIC_BLOWUP = (b'<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "' + b"x" * 50_000 + b'">]>'
                    b'<root BTCPP_format="4"><BehaviorTree><AlwaysSuccess name="' + b"&a;" * 2_000 + b'"/>'
                    b'</BehaviorTree></root>')


def _external(secret: Path) -> bytes:
    return (f'<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file://{secret}">]>'
            f'<root BTCPP_format="4"><BehaviorTree><AlwaysSuccess name="&x;"/></BehaviorTree></root>').encode()


ATTACKS = {
    "billion_laughs": BILLION_LAUGHS,
    "quadratic_blowup": QUADRATIC_BLOWUP,
    "external_dtd": b'<?xml version="1.0"?><!DOCTYPE root SYSTEM "http://127.0.0.1:9/evil.dtd">'
                    b'<root BTCPP_format="4"><BehaviorTree><AlwaysSuccess/></BehaviorTree></root>',
    "parameter_entity": b'<?xml version="1.0"?><!DOCTYPE r [<!ENTITY % p SYSTEM "http://127.0.0.1:9/x"> %p;]>'
                        b'<root BTCPP_format="4"/>',
    "internal_dtd_only": b'<?xml version="1.0"?><!DOCTYPE root [<!ELEMENT root ANY>]>'
                         b'<root BTCPP_format="4"><BehaviorTree><AlwaysSuccess/></BehaviorTree></root>',
}


@pytest.mark.parametrize("name", sorted(ATTACKS))
def test_dtds_and_entities_are_refused_in_one_sentence(tmp_path, name):
    path, outcome = _validate(tmp_path, ATTACKS[name])
    assert_one_sentence(outcome, f"{path}: line ", "DTDs and entity declarations are not allowed")


def test_an_external_entity_is_never_read(tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("the secret")
    path, outcome = _validate(tmp_path, _external(secret))
    assert_one_sentence(outcome, f"{path}: line ", "not allowed")
    assert "the secret" not in outcome.out + outcome.err


def test_xinclude_is_not_followed(tmp_path):
    (tmp_path / "other.xml").write_text('<BehaviorTree ID="X"><AlwaysSuccess/></BehaviorTree>')
    data = (b'<root BTCPP_format="4" xmlns:xi="http://www.w3.org/2001/XInclude"><xi:include href="other.xml"/>'
            b'<BehaviorTree><AlwaysSuccess/></BehaviorTree></root>')
    path, outcome = _validate(tmp_path, data)
    assert_one_sentence(outcome, f"{path}: line 1", "XInclude}include")


@pytest.mark.parametrize("attribute", ["_skipIf", "_successIf", "_failureIf", "_while", "_onSuccess", "_post"])
def test_scripts_outside_the_language_are_refused_not_evaluated(tmp_path, attribute):
    # Python's attribute access is not BT.CPP scripting: refused on load, with the position
    data = (f'<root BTCPP_format="4"><BehaviorTree><AlwaysSuccess {attribute}="__import__(&apos;os&apos;).system(&apos;'
            f'touch pwned&apos;)"/></BehaviorTree></root>').encode()
    path, outcome = _validate(tmp_path, data)
    assert_one_sentence(outcome, f"{path}: line 1", attribute, "invalid token '.'", "character 17")
    assert not (tmp_path / "pwned").exists()


def test_a_script_naming_python_builtins_only_reads_the_blackboard(tmp_path):
    # `__import__ ('os')` is two statements of the language: a name and a string
    data = (b'<root BTCPP_format="4"><BehaviorTree><Script code="x := __import__(&apos;os&apos;)"/>'
            b'</BehaviorTree></root>')
    path = tmp_path / "builtins.xml"
    path.write_bytes(data)
    root = load_tree(path, REGISTRY)
    with pytest.raises(PortError, match="blackboard entry '__import__' is not set at character 6"):
        root.tick_once()


def test_include_is_refused(tmp_path):
    (tmp_path / "x.xml").write_text('<root BTCPP_format="4"><BehaviorTree><AlwaysSuccess/></BehaviorTree></root>')
    data = b'<root BTCPP_format="4"><include path="x.xml"/><BehaviorTree><AlwaysSuccess/></BehaviorTree></root>'
    path, outcome = _validate(tmp_path, data)
    assert_one_sentence(outcome, f"{path}: line 1", "<include> is not supported")


ODD_FILES = {
    "empty": (b"", "no element found"),
    "whitespace": (b"   \n\n  ", "no element found"),
    "nul_bytes": (b"\x00" * 64, "malformed XML"),
    "png": (b"\x89PNG\r\n\x1a\n" + bytes(range(256)), "malformed XML"),
    "latin1": ('<root BTCPP_format="4"><BehaviorTree><Sequence name="caf\u00e9"/></BehaviorTree></root>'
               .encode("latin-1"), "malformed XML"),
    "utf8_declared_latin1_bytes": (b'<?xml version="1.0" encoding="UTF-8"?><root name="\xe9"/>', "malformed XML"),
    "deep_nesting": (b'<root BTCPP_format="4"><BehaviorTree>' + b"<Inverter>" * 5000 + b"<AlwaysSuccess/>"
                     + b"</Inverter>" * 5000 + b"</BehaviorTree></root>", f"nested more than {MAX_DEPTH} deep"),
    "many_elements": (b'<root BTCPP_format="4"><BehaviorTree><Sequence>' + b"<AlwaysSuccess/>" * 30_000
                      + b"</Sequence></BehaviorTree></root>", "more than 20000 elements"),
    "yaml_instead": (b"markers:\n  target: {colour: pink}\n", "malformed XML"),
    "version_3": (b'<root BTCPP_format="3"><BehaviorTree><AlwaysSuccess/></BehaviorTree></root>', "version 4"),
    "no_tree": (b'<root BTCPP_format="4"/>', "defines no <BehaviorTree>"),
    "subtree_cycle": (b'<root BTCPP_format="4" main_tree_to_execute="A"><BehaviorTree ID="A"><SubTree ID="B"/>'
                      b'</BehaviorTree><BehaviorTree ID="B"><SubTree ID="A"/></BehaviorTree></root>',
                      "includes itself"),
    "unclosed": (b'<root BTCPP_format="4"><BehaviorTree><Sequence>', "malformed XML"),
}


@pytest.mark.parametrize("name", sorted(ODD_FILES))
def test_odd_files_are_one_sentence(tmp_path, name):
    data, mention = ODD_FILES[name]
    path, outcome = _validate(tmp_path, data)
    assert_one_sentence(outcome, f"{path}: line ", mention)


def test_subtree_expansion_bomb_is_refused_before_building(tmp_path):
    # 2^40 nodes if expanded: the size is computed, not built.
    trees = "".join(f'<BehaviorTree ID="T{i}"><Sequence><SubTree ID="T{i + 1}"/><SubTree ID="T{i + 1}"/></Sequence>'
                    f"</BehaviorTree>" for i in range(40))
    data = (f'<root BTCPP_format="4" main_tree_to_execute="T0">{trees}'
            f'<BehaviorTree ID="T40"><AlwaysSuccess/></BehaviorTree></root>').encode()
    path, outcome = _validate(tmp_path, data)
    assert_one_sentence(outcome, f"{path}: line ", "more than the limit of 10000")


def test_an_oversized_file_is_refused_without_parsing(tmp_path):
    data = b'<root BTCPP_format="4"><!--' + b"x" * (MAX_BYTES + 10) + b"--></root>"
    path, outcome = _validate(tmp_path, data)
    assert_one_sentence(outcome, f"{path}: line 1", "byte limit")


def test_missing_file_and_directory(tmp_path):
    outcome = run_cli("tree", "validate", tmp_path / "nope.xml")
    assert_one_sentence(outcome, tmp_path / "nope.xml", "cannot read")
    outcome = run_cli("tree", "validate", tmp_path)
    assert_one_sentence(outcome, tmp_path, "cannot read")


def test_run_with_a_broken_tree_exits_2_before_flying(tmp_path):
    path = tmp_path / "broken.xml"
    path.write_bytes(TREES[0].read_bytes()[:300])
    outcome = run_cli("run", path, "--world", "centre", "--no-log", "--out", tmp_path / "run")
    assert_one_sentence(outcome, f"{path}: line ")
    assert not (tmp_path / "run" / "result.json").exists()


def test_show_and_export_answer_like_validate(tmp_path):
    path = tmp_path / "t.xml"
    path.write_bytes(b'<root BTCPP_format="4"><BehaviorTree><FlyLegs/></BehaviorTree></root>')
    for args in (("show", path), ("export", path, "--xml"), ("export", path, "--dot")):
        assert_one_sentence(run_cli("tree", *args), f"{path}: line 1", "FlyLegs")
    assert_no_crash(run_cli("tree", "validate", path, "--main-tree", "Nope"))


@pytest.mark.parametrize("node,port,value,bound", [
    ("TakeOff", "altitude", "1e308", "in [0.2, 10]"),
    ("FlyLeg", "distance", "5000", "in [0, 1000]"),
    ("Hover", "duration", "1e9", "in [0, 3600]"),
    ("CentreOnMarker", "descend_to", "-0.1", "in [0, 10]"),
])
def test_absurd_port_values_are_refused_with_the_bound(tmp_path, node, port, value, bound):
    extra = ' marker="target"' if node == "CentreOnMarker" else ""
    xml = (f'<root BTCPP_format="4"><BehaviorTree ID="M"><{node} {port}="{value}"{extra}/>'
           f'</BehaviorTree></root>').encode()
    path, outcome = _validate(tmp_path, xml)
    assert_one_sentence(outcome, f"{path}: line 1: {node}: port '{port}' expects a number {bound}, got '{value}'")


def test_an_unknown_encoding_in_the_declaration_is_one_sentence(tmp_path):
    """Found by `make fuzz`: expat looks the declared encoding up and raised LookupError."""
    from tests.badinput import assert_one_sentence, run_cli

    path = tmp_path / "enc.xml"
    path.write_bytes(b'<?xml version="1.0" encoding="TTF-8"?>\n<root BTCPP_format="4"><BehaviorTree ID="M">'
                     b'<AlwaysSuccess/></BehaviorTree></root>\n')
    assert_one_sentence(run_cli("tree", "validate", path), path, "line 1", "encoding")


@pytest.mark.parametrize("comment, line", [
    (b"<!-- retry twice -- then give up -->", 3),          # a dash pair in the prose
    (b"<!-- an arrow --->", 3),                            # one dash too many before the close
    (b"<!-- first line\n     then -- this -->", 4),        # the line of the '--', not of '<!--'
    ("<!-- caf\u00e9 \u2192 -- x -->".encode(), 3),        # expat's column counts characters, not bytes
])
def test_a_double_dash_in_a_comment_is_named(tmp_path, comment, line):
    data = (b'<root BTCPP_format="4">\n  <BehaviorTree ID="Main">\n    ' + comment
            + b"\n    <AlwaysSuccess/>\n  </BehaviorTree>\n</root>\n")
    path, outcome = _validate(tmp_path, data)
    assert_one_sentence(outcome, f"{path}: line {line}:", "'--' is not allowed inside an XML comment")


def test_a_double_dash_outside_a_comment_is_no_comment_error(tmp_path):
    # Text and attribute values may hold '--'; the invalid token here is the stray '<'.
    data = b'<root BTCPP_format="4" note="a -- b"><!-- fine -->\n<BehaviorTree>-- <</BehaviorTree></root>'
    path, outcome = _validate(tmp_path, data)
    assert_one_sentence(outcome, f"{path}: line 2:", "malformed XML")
    assert "comment" not in outcome.err
