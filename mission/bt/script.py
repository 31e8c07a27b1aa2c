"""BehaviorTree.CPP v4's scripting language: its own tokenizer, Pratt parser and evaluator.

Used by Script, ScriptCondition, Precondition and the `_skipIf` ... `_post` attributes.
Nothing is ever handed to Python's `eval`/`exec`: a script can only read and write
blackboard entries and registered enums. The grammar (BT.CPP 4.10, src/script_parser.cpp
and src/script_tokenizer.cpp), loosest binding first:

    script      := statement (";"* statement)* ";"*        (statements need no separator)
    statement   := expr
    expr        := name (":=" | "=" | "+=" | "-=" | "*=" | "/=") expr     assignment
                 | expr "?" expr ":" expr                                ternary
                 | expr "||" expr | expr "&&" expr
                 | expr (("==" | "!=" | "<" | ">" | "<=" | ">=") expr)+  chained comparison
                 | expr ("|" | "^") expr | expr "&" expr
                 | expr ("+" | "-" | "..") expr | expr ("*" | "/") expr
                 | ("-" | "~" | "!") expr | "(" expr ")" | atom
    atom        := integer (decimal or 0x hex) | real (1.5, 2e3) | 'single-quoted string'
                 | true | false | name
    name        := [A-Za-z_@][A-Za-z0-9_]*          (@name is the root blackboard's entry)

Types as BT.CPP's: a name is first an enum (registered by the mission), then a
blackboard entry; `:=` creates an entry, `=` and the compound forms need an existing one
and convert to its type (a string assigned to a number entry is read as a number or an
enum). `..` joins strings (and numbers into strings, floats written as "2.500000"), `+` adds numbers or joins two
strings; comparing a string with a number reads the string as a number (or enum);
numbers compare equal within float epsilon. Differences, for Python's types: an integer
operation (+ - * & | ^ ~) of two integers stays an integer, `/` always gives a float,
and logic and comparisons give true/false (BT.CPP: 1.0/0.0, the same when read as a
number or a bool). Every error is a `ScriptError` with the position (from 1) it refers to.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from typing import Any

from mission.bt.script_tree import (
    MAX_INT, MAX_STRING_CHARS, Assignment, Binary, Comparison, Environment, Literal, Name, ScriptError, Ternary,
    Unary, Variables, bounded, truthy,
)

__all__ = ["ScriptError", "Variables", "Environment", "Script", "parse_script", "describe", "truthy", "MAX_SCRIPT_CHARS",
           "MAX_INT", "MAX_STRING_CHARS"]

MAX_SCRIPT_CHARS = 10_000   # a script in an attribute is a line or two; this bounds parse time
MAX_NESTING = 100           # parentheses/operators nested deeper than this are refused (recursion)

_TOKEN = re.compile(r"""
    (?P<space>[ \t\r\n]+)
  | (?P<string>'[^']*')
  | (?P<hex>0[xX][0-9A-Fa-f]+(?![0-9A-Za-z_.]))
  | (?P<real>[0-9]+(?:\.[0-9]+(?:[eE][+-]?[0-9]+)?|[eE][+-]?[0-9]+)(?![A-Za-z_@]|\.[^.]))
  | (?P<integer>[0-9]+(?![A-Za-z_@0-9]|\.[^.]|\.\Z))
  | (?P<name>[A-Za-z_@][A-Za-z0-9_]*)
  | (?P<op>:=|\+=|-=|\*=|/=|==|!=|<=|>=|&&|\|\||\.\.|[-+*/&|^~!<>=?:();])
""", re.VERBOSE)
_BAD_NUMBER = re.compile(r"[0-9][0-9A-Za-z_.]*")

_ASSIGN = (":=", "=", "+=", "-=", "*=", "/=")
_COMPARE = ("==", "!=", "<", ">", "<=", ">=")
_BINDING = {**{op: 2 for op in _ASSIGN}, "?": 4, "||": 6, "&&": 8, **{op: 10 for op in _COMPARE},
            "|": 12, "^": 12, "&": 14, "+": 16, "-": 16, "..": 16, "*": 18, "/": 18}
_PREFIX_BINDING = 20


# --- tokens ---------------------------------------------------------------------------


@dataclass(frozen=True)
class _Token:
    kind: str        # string, integer, real, name, bool, op, end
    text: str
    position: int    # from 1


def _tokenize(source: str) -> list[_Token]:
    tokens: list[_Token] = []
    index = 0
    while index < len(source):
        match = _TOKEN.match(source, index)
        if match is None:
            if source[index] == "'":
                raise ScriptError("the string that starts here is not closed with '", index + 1)
            bad = _BAD_NUMBER.match(source, index)
            text = bad.group() if bad else source[index]
            raise ScriptError(f"invalid token {text!r}", index + 1)
        kind = match.lastgroup or ""
        text = match.group()
        if kind == "hex":
            kind = "integer"
        if kind == "name" and text in ("true", "false"):
            kind = "bool"
        if kind != "space":
            tokens.append(_Token(kind, text, index + 1))
        index = match.end()
    tokens.append(_Token("end", "", len(source) + 1))
    return tokens


# --- the parser -----------------------------------------------------------------------


class _Parser:
    """A Pratt parser with BT.CPP's binding powers."""

    def __init__(self, tokens: list[_Token]) -> None:
        self.tokens = tokens
        self.index = 0
        self.depth = 0

    def peek(self) -> _Token:
        return self.tokens[self.index]

    def advance(self) -> _Token:
        token = self.tokens[self.index]
        if token.kind != "end":
            self.index += 1
        return token

    def statements(self) -> list[Any]:
        result = []
        while self.peek().kind != "end":
            if self.peek().text == ";":
                self.advance()
                continue
            result.append(self.expression(0))
        return result

    def prefix(self) -> Any:
        token = self.advance()
        if token.kind == "op" and token.text in ("-", "~", "!"):
            return Unary(token.text, self.expression(_PREFIX_BINDING), token.position)
        if token.kind == "op" and token.text == "(":
            inner = self.expression(0)
            self.expect(")", "expected ')'")
            return inner
        if token.kind == "bool":
            return Literal(token.text == "true", token.position)
        if token.kind == "integer":
            digits = token.text.lstrip("-+")
            # Checked before int(): a 5000-digit literal is past Python's own conversion limit.
            if len(digits) > 20:
                raise ScriptError("the integer literal leaves the 64-bit range of script integers", token.position)
            return Literal(bounded(int(token.text, 16 if token.text[1:2] in ("x", "X") else 10), token.position),
                            token.position)
        if token.kind == "real":
            return Literal(float(token.text), token.position)
        if token.kind == "string":
            return Literal(token.text[1:-1], token.position)
        if token.kind == "name":
            return Name(token.text, token.position)
        got = "the end of the script" if token.kind == "end" else repr(token.text)
        raise ScriptError(f"expected a value, got {got}", token.position)

    def expect(self, text: str, message: str) -> None:
        token = self.peek()
        if token.text != text or token.kind != "op":
            got = "the end of the script" if token.kind == "end" else repr(token.text)
            raise ScriptError(f"{message}, got {got}", token.position)
        self.advance()

    def expression(self, minimum: int) -> Any:
        self.depth += 1
        if self.depth > MAX_NESTING:
            raise ScriptError(f"the script nests more than {MAX_NESTING} levels deep", self.peek().position)
        left = self.prefix()
        while True:
            token = self.peek()
            binding = _BINDING.get(token.text, -1) if token.kind == "op" else -1
            if binding < minimum or binding < 0:
                break
            if token.text in _ASSIGN:
                self.advance()
                if not isinstance(left, Name):
                    raise ScriptError(f"the left side of {token.text!r} must be a blackboard entry", token.position)
                left = Assignment(token.text, left, self.expression(0), token.position)
                break
            if token.text == "?":
                self.advance()
                then = self.expression(0)
                self.expect(":", "expected ':' in the ternary expression")
                left = Ternary(left, then, self.expression(_BINDING["?"]), token.position)
                break
            if token.text in _COMPARE:
                ops, operands, positions = [], [left], []
                while self.peek().kind == "op" and self.peek().text in _COMPARE:
                    op = self.advance()
                    ops.append(op.text)
                    positions.append(op.position)
                    operands.append(self.expression(_BINDING["=="] + 1))
                left = Comparison(tuple(ops), tuple(operands), tuple(positions))
                continue
            self.advance()
            left = Binary(token.text, left, self.expression(binding + 1), token.position)
        self.depth -= 1
        return left


@dataclass(frozen=True)
class Script:
    """A parsed script: run it against an environment; its value is the last statement's."""

    source: str
    statements: tuple[Any, ...]

    def run(self, env: Environment) -> Any:
        value: Any = None
        for statement in self.statements:
            value = statement.evaluate(env)
        return value

    def keys(self) -> tuple[frozenset[str], frozenset[str]]:
        """(the entries the script assigns, the names it reads), for the checks before
        flight (mission.xml.values); enum names count as read names."""
        written: set[str] = set()
        read: set[str] = set()

        def visit(node: Any) -> None:
            if isinstance(node, Assignment):
                written.add(node.target.name)
                if node.op != ":=":
                    read.add(node.target.name)
                visit(node.value)
            elif isinstance(node, Name):
                read.add(node.name)
            elif dataclasses.is_dataclass(node):
                for f in dataclasses.fields(node):
                    visit(getattr(node, f.name))
            elif isinstance(node, (tuple, list)):
                for item in node:
                    visit(item)

        visit(self.statements)
        return frozenset(written), frozenset(read)


def parse_script(source: str) -> Script:
    """Parse `source`; ScriptError (with the position) for anything outside the language."""
    if not isinstance(source, str):
        raise ScriptError(f"a script is text, got {type(source).__name__}")
    if len(source) > MAX_SCRIPT_CHARS:
        raise ScriptError(f"the script is longer than {MAX_SCRIPT_CHARS} characters", MAX_SCRIPT_CHARS + 1)
    statements = _Parser(_tokenize(source)).statements()
    if not statements:
        raise ScriptError("the script is empty", 1)
    return Script(source, tuple(statements))


def describe(error: ScriptError, source: str) -> str:
    """'<reason> at character N of <script>' for messages naming a node."""
    shown = source if len(source) <= 60 else source[:57] + "..."
    where = f" at character {error.position}" if error.position is not None else ""
    return f"{error.reason}{where} of script {shown!r}"

