"""BT.CPP's scripting language (mission.bt.script): grammar, types, errors and refusals.

Expected values follow BT.CPP 4.10's tests/gtest_parser.cpp and operators.hpp; where a
value is a double in BT.CPP (arithmetic, comparisons) it compares equal here."""

from __future__ import annotations

import math
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.bt.script import MAX_NESTING, MAX_SCRIPT_CHARS, Environment, ScriptError, parse_script, truthy

ENUMS = {"RED": 1, "BLUE": 3, "LEFT": 90}


class Board(dict):
    """A blackboard for scripts: a dict with the three methods the language uses."""

    def exists(self, name: str) -> bool:
        return name in self

    def set(self, name: str, value: Any) -> None:
        self[name] = value


def run(source: str, board: Board | None = None) -> Any:
    return parse_script(source).run(Environment(board if board is not None else Board(), ENUMS))


@pytest.mark.parametrize("source, value", [
    ("1 + 2 * 3", 7), ("(1 + 2) * 3", 9), ("10 - 4 - 3", 3), ("7 / 2", 3.5), ("-3 * -2", 6), ("2 * -3", -6),
    ("0x1F", 31), ("0xff & 0x0F", 15), ("5 | 2", 7), ("6 ^ 3", 5), ("~0", -1), ("1.5e2", 150.0),
    ("'ab' .. 'cd'", "abcd"), ("'n' .. 3", "n3"), ("'x' .. 2.5", "x2.500000"), ("'a' + 'b'", "ab"),
    ("1 < 2", True), ("2 <= 2", True), ("3 > 4", False), ("1 < 2 < 3", True), ("3 > 2 > 2", False),
    ("1 == 1.0", True), ("0.1 + 0.2 == 0.3", True), ("'abc' == 'abc'", True), ("'abc' != 'abd'", True),
    ("'2' == 2", True), ("'RED' == 1", True), ("RED == 1", True), ("BLUE", 3),
    ("true && false", False), ("true || false", True), ("!true", False), ("!0", True),
    ("1 > 0 ? 'yes' : 'no'", "yes"), ("0 ? 'yes' : 'no'", "no"), ("'' ? 1 : 2", 2),
    ("true ? 1 : false ? 2 : 3", 1), ("1 + 1 == 2 && 3 > 2", True),
    ("1; 2; 3", 3), ("1;; 2;", 2), ("1 2", 2),
])
def test_expressions_evaluate_as_in_bt_cpp(source: str, value: Any) -> None:
    result = run(source)
    assert result == value and type(result) is type(value), (source, result)


def test_division_by_zero_is_ieee_as_bt_cpp_doubles() -> None:
    assert run("1 / 0") == math.inf and run("-1 / 0") == -math.inf and math.isnan(run("0 / 0"))


def test_assignment_creates_with_colon_equal_and_keeps_the_entry_type() -> None:
    board = Board()
    assert run("n := 1; n += 2; n *= 4", board) == 12 and board["n"] == 12 and type(board["n"]) is int
    run("x := 1.5; x -= 0.5; x /= 4", board)
    assert board["x"] == 0.25
    run("s := 'leg'; s += '-2'", board)
    assert board["s"] == "leg-2"
    run("n = '7'", board)                     # a string into a number entry is read as a number
    assert board["n"] == 7
    run("n = 'BLUE'", board)                  # ... or as an enum
    assert board["n"] == 3
    run("@root := 5", board)                  # @ is the root blackboard (the scope resolves it)
    assert board["@root"] == 5


@pytest.mark.parametrize("source, words, position", [
    ("y = 1", ["'y' does not exist yet", "':='"], 3),
    ("n := 1; n = 'abc'", ["'abc' is not a number"], 11),
    ("n := 1; n += 0.5", ["holds an integer", "without losing precision"], 11),
    ("s := 'a'; s -= 'b'", ["operator '-='", "'b'"], 13),
    ("s := 'a'; s = 3", ["holds a string", "number 3"], 13),
    ("missing + 1", ["blackboard entry 'missing' is not set"], 1),
    ("'a' - 1", ["operator '-'", "cannot combine"], 5),
    ("1 .. 2", ["needs a string on one side"], 3),
    ("'a' < 1", ["cannot compare", "not a number"], 5),
    ("-'a'", ["operator '-' needs a number"], 1),
    ("1.5 | 1", ["needs integers"], 5),
])
def test_run_time_errors_name_the_position(source: str, words: list[str], position: int) -> None:
    with pytest.raises(ScriptError) as info:
        run(source)
    for word in words:
        assert word in str(info.value), (source, str(info.value))
    assert info.value.position == position, (source, info.value.position)


@pytest.mark.parametrize("source, words, position", [
    ("", ["empty"], 1), ("   ;  ", ["empty"], 1),
    ("x := ", ["expected a value", "end of the script"], 6),
    ("x := 1 +* 2", ["expected a value", "'*'"], 9),
    ("(1 + 2", ["expected ')'"], 7),
    ("1 ? 2", ["expected ':'"], 6),
    ("'open", ["not closed"], 1),
    ("3foo", ["invalid token '3foo'"], 1),
    ("65.x", ["invalid token '65.x'"], 1),
    ("0xZZ", ["invalid token"], 1),
    ("a.b := 1", ["invalid token '.'"], 2),
    ("x := 1 # comment", ["invalid token '#'"], 8),
    ("x := \"double\"", ["invalid token '\"'"], 6),
    ("1 := 2", ["left side of ':='", "blackboard entry"], 3),
    ("x := [1, 2]", ["invalid token '['"], 6),
])
def test_parse_errors_name_the_position(source: str, words: list[str], position: int) -> None:
    with pytest.raises(ScriptError) as info:
        parse_script(source)
    for word in words:
        assert word in str(info.value), (source, str(info.value))
    assert info.value.position == position


@pytest.mark.parametrize("source", [
    "__import__('os').system('true')", "open('/etc/passwd').read()", "eval('1')", "exec('x=1')",
    "(lambda: 1)()", "[x for x in 'ab']", "{'a': 1}", "x.__class__", "`id`", "os.system('id')",
    "import os", "f'{1}'",
])
def test_python_is_not_the_language(source: str) -> None:
    # Nothing outside the grammar runs: each is refused when parsed, or (a bare name
    # followed by a parenthesised string is two statements of the language) when it reads
    # an entry that does not exist. Nothing is ever imported, opened or evaluated.
    board = Board()
    with pytest.raises(ScriptError):
        run(source, board)
    assert board == {}


def test_limits_on_length_and_nesting() -> None:
    with pytest.raises(ScriptError, match="longer than"):
        parse_script("1" * (MAX_SCRIPT_CHARS + 1))
    with pytest.raises(ScriptError, match="nests more than"):
        parse_script("(" * (MAX_NESTING + 1) + "1" + ")" * (MAX_NESTING + 1))
    with pytest.raises(ScriptError, match="nests more than"):
        parse_script("-" * (MAX_NESTING + 1) + "1")
    assert parse_script("(" * 20 + "1" + ")" * 20).run(Environment(Board(), {})) == 1


def test_truthiness_as_bt_cpp_cast_to_bool() -> None:
    assert truthy(1) and truthy(0.5) and not truthy(0) and truthy("true") and not truthy("false")
    assert truthy("2") and not truthy("0")
    with pytest.raises(ScriptError, match="not a boolean"):
        truthy("maybe")


@settings(max_examples=200, deadline=None)
@given(st.text(alphabet="ab01 +-*/()<>=!&|^~?:;.'@_x", max_size=40))
def test_any_text_parses_or_raises_script_error(source: str) -> None:
    # Fuzz: the parser never raises anything but ScriptError (no RecursionError, IndexError...)
    try:
        script = parse_script(source)
    except ScriptError as exc:
        assert exc.position is None or 1 <= exc.position <= len(source) + 1
        return
    board = Board({"a": 1, "b": "text", "x": 2.5})
    try:
        script.run(Environment(board, ENUMS))
    except ScriptError:
        pass
