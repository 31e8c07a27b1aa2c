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

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol
from robots.errors import CosearchError

__all__ = ["ScriptError", "Variables", "Environment", "Script", "parse_script", "describe", "truthy", "MAX_SCRIPT_CHARS"]

MAX_SCRIPT_CHARS = 10_000   # a script in an attribute is a line or two; this bounds parse time
MAX_NESTING = 100           # parentheses/operators nested deeper than this are refused (recursion)
# Values a script may make: BT.CPP's script integers are int64, and a string past this is a
# runaway `s = s .. s`, not a message (forty doublings reached 6 GB).
MAX_INT = 2**63 - 1
MAX_STRING_CHARS = 1_000_000
_EPSILON = 1.1920928955078125e-07   # float's epsilon, which BT.CPP's IsSame() uses for doubles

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


class ScriptError(CosearchError):
    """A script that does not parse or fails while running; `position` counts from 1."""

    def __init__(self, message: str, position: int | None = None) -> None:
        super().__init__(message)
        self.reason = message
        self.position = position


class Variables(Protocol):
    """The blackboard as a script sees it (a node's scope; `@k` is the root's `k`)."""

    def exists(self, name: str) -> bool: ...
    def get(self, name: str) -> Any: ...
    def set(self, name: str, value: Any) -> None: ...


@dataclass
class Environment:
    """What a script runs against: blackboard entries and the registered enums."""

    variables: Variables
    enums: Mapping[str, int]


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


# --- the syntax tree ------------------------------------------------------------------


def truthy(value: Any) -> bool:
    """A value as a condition (BT.CPP's cast<bool>): a number is true unless 0, a string
    is 'true'/'false' or a number; anything else is an error."""
    if isinstance(value, (bool, int, float)):
        return bool(value)
    if isinstance(value, str):
        if value in ("true", "false"):
            return value == "true"
        try:
            return float(value) != 0.0
        except ValueError:
            raise ScriptError(f"the result {value!r} is not a boolean") from None
    raise ScriptError(f"the result has no boolean value ({type(value).__name__})")


def _is_number(value: Any) -> bool:
    return isinstance(value, (bool, int, float))


def _as_number(value: Any, env: Environment) -> float | int:
    """BT.CPP's StringToDouble: true/false, an enum name or a number in a string."""
    if _is_number(value):
        return value
    if value in ("true", "false"):
        return int(value == "true")
    if value in env.enums:
        return env.enums[value]
    try:
        return float(value)
    except ValueError:
        raise ScriptError(f"the string {value!r} is not a number") from None


def _text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    # a float as C++'s std::to_string writes it ("2.500000"), which BT.CPP's cast<string> uses
    return value if isinstance(value, str) else f"{value:f}" if isinstance(value, float) else str(value)


@dataclass(frozen=True)
class _Literal:
    value: Any
    position: int

    def evaluate(self, env: Environment) -> Any:
        return self.value


@dataclass(frozen=True)
class _Name:
    name: str
    position: int

    def evaluate(self, env: Environment) -> Any:
        if self.name in env.enums:
            return env.enums[self.name]
        if not env.variables.exists(self.name):
            raise ScriptError(f"blackboard entry {self.name!r} is not set", self.position)
        return env.variables.get(self.name)


@dataclass(frozen=True)
class _Unary:
    op: str
    operand: Any
    position: int

    def evaluate(self, env: Environment) -> Any:
        value = self.operand.evaluate(env)
        if not _is_number(value):
            raise ScriptError(f"operator {self.op!r} needs a number, got {_text(value)!r}", self.position)
        if self.op == "-":
            return _bounded(-value, self.position)
        if self.op == "!":
            return not value
        if not float(value).is_integer():
            raise ScriptError(f"operator '~' needs an integer, got {value!r}", self.position)
        return _bounded(~int(value), self.position)


def _bounded(value: Any, position: int) -> Any:
    """`value`, or a ScriptError when it leaves what a script may hold (MAX_INT, MAX_STRING_CHARS)."""
    if isinstance(value, int) and not isinstance(value, bool) and not -MAX_INT - 1 <= value <= MAX_INT:
        raise ScriptError("integer overflow: the result leaves the 64-bit range of script integers", position)
    if isinstance(value, str) and len(value) > MAX_STRING_CHARS:
        raise ScriptError(f"the string grows past {MAX_STRING_CHARS:,} characters", position)
    return value


def _arithmetic(op: str, left: Any, right: Any) -> Any:
    if op == "+":
        return left + right
    if op == "-":
        return left - right
    if op == "*":
        return left * right
    if right == 0:   # IEEE division, as BT.CPP's doubles
        return math.nan if left == 0 else math.copysign(math.inf, left) * math.copysign(1.0, right)
    return left / right


@dataclass(frozen=True)
class _Binary:
    op: str
    left: Any
    right: Any
    position: int

    def evaluate(self, env: Environment) -> Any:
        return _bounded(self._evaluate(env), self.position)

    def _evaluate(self, env: Environment) -> Any:
        left = self.left.evaluate(env)
        right = self.right.evaluate(env)
        op = self.op
        if _is_number(left) and _is_number(right):
            if op in ("+", "-", "*", "/"):
                if isinstance(left, bool) or isinstance(right, bool):
                    left, right = int(left), int(right)
                return _arithmetic(op, left, right)
            if op in ("&", "|", "^"):
                if not (float(left).is_integer() and float(right).is_integer()):
                    raise ScriptError(f"operator {op!r} needs integers, got {left!r} and {right!r}", self.position)
                a, b = int(left), int(right)
                return a & b if op == "&" else a | b if op == "|" else a ^ b
            if op in ("&&", "||"):
                return (bool(left) and bool(right)) if op == "&&" else (bool(left) or bool(right))
            raise ScriptError(f"operator {op!r} needs a string on one side, got {left!r} and {right!r}", self.position)
        if op == "+" and isinstance(left, str) and isinstance(right, str):
            return left + right
        if op == ".." and isinstance(left, (str, int, float)) and isinstance(right, (str, int, float)):
            return _text(left) + _text(right)
        raise ScriptError(f"operator {op!r} cannot combine {_text(left)!r} and {_text(right)!r}", self.position)


def _compare(op: str, left: Any, right: Any) -> bool:
    if isinstance(left, float) or isinstance(right, float):
        same = abs(left - right) <= _EPSILON
    else:
        same = left == right
    if op == "==":
        return same
    if op == "!=":
        return not same
    return {"<": left < right, ">": left > right, "<=": left <= right, ">=": left >= right}[op]


@dataclass(frozen=True)
class _Comparison:
    ops: tuple[str, ...]
    operands: tuple[Any, ...]
    positions: tuple[int, ...]

    def evaluate(self, env: Environment) -> Any:
        left = self.operands[0].evaluate(env)
        for op, operand, position in zip(self.ops, self.operands[1:], self.positions):
            right = operand.evaluate(env)
            a, b = left, right
            if isinstance(a, str) != isinstance(b, str):
                if not (_is_number(a) or isinstance(a, str)) or not (_is_number(b) or isinstance(b, str)):
                    raise ScriptError(f"cannot compare {a!r} with {b!r}", position)
                try:
                    a, b = _as_number(a, env), _as_number(b, env)
                except ScriptError as exc:
                    raise ScriptError(f"cannot compare {_text(left)!r} with {_text(right)!r}: {exc.reason}",
                                      position) from None
            elif not (isinstance(a, str) or _is_number(a)):
                raise ScriptError(f"cannot compare {a!r} with {b!r}", position)
            if not _compare(op, a, b):
                return False
            left = right
        return True


@dataclass(frozen=True)
class _Ternary:
    condition: Any
    then: Any
    otherwise: Any
    position: int

    def evaluate(self, env: Environment) -> Any:
        value = self.condition.evaluate(env)
        chosen = (len(value) > 0) if isinstance(value, str) else truthy(value)
        return (self.then if chosen else self.otherwise).evaluate(env)


def _converted(value: Any, like: Any, key: str, env: Environment, position: int) -> Any:
    """`value` as the type of the entry's current value `like` (BT.CPP's copyInto)."""
    if isinstance(like, str):
        if isinstance(value, str):
            return value
        raise ScriptError(f"entry {key!r} holds a string and cannot take the number {value!r}", position)
    if isinstance(value, str):
        try:
            value = _as_number(value, env)
        except ScriptError as exc:
            raise ScriptError(f"entry {key!r} holds a number and {exc.reason}", position) from None
    if isinstance(like, bool):
        if value in (0, 1):
            return bool(value)
        raise ScriptError(f"entry {key!r} holds a bool and cannot take {value!r}", position)
    if isinstance(like, int):
        if float(value).is_integer():
            return _bounded(int(value), position)
        raise ScriptError(f"entry {key!r} holds an integer and cannot take {value!r} without losing precision",
                          position)
    if isinstance(like, float):
        return float(value)
    return value


@dataclass(frozen=True)
class _Assignment:
    op: str
    target: _Name
    value: Any
    position: int

    def evaluate(self, env: Environment) -> Any:
        key = self.target.name
        exists = env.variables.exists(key)
        if not exists and self.op != ":=":
            raise ScriptError(f"blackboard entry {key!r} does not exist yet; use ':=' to create it", self.position)
        value = self.value.evaluate(env)
        if not exists:
            env.variables.set(key, value)
            return value
        current = env.variables.get(key)
        if self.op in (":=", "="):
            result = value if current is None else _converted(value, current, key, env, self.position)
        elif isinstance(value, str):
            if self.op != "+=" or not isinstance(current, str):
                raise ScriptError(f"operator {self.op!r} cannot apply {value!r} to entry {key!r}", self.position)
            result = _bounded(current + value, self.position)
        elif not _is_number(current):
            raise ScriptError(f"operator {self.op!r} needs a number in entry {key!r}, it holds {current!r}",
                              self.position)
        else:
            result = _converted(_bounded(_arithmetic(self.op[0], current, value), self.position), current, key, env,
                                self.position)
        env.variables.set(key, result)
        return result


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
            return _Unary(token.text, self.expression(_PREFIX_BINDING), token.position)
        if token.kind == "op" and token.text == "(":
            inner = self.expression(0)
            self.expect(")", "expected ')'")
            return inner
        if token.kind == "bool":
            return _Literal(token.text == "true", token.position)
        if token.kind == "integer":
            digits = token.text.lstrip("-+")
            # Checked before int(): a 5000-digit literal is past Python's own conversion limit.
            if len(digits) > 20:
                raise ScriptError("the integer literal leaves the 64-bit range of script integers", token.position)
            return _Literal(_bounded(int(token.text, 16 if token.text[1:2] in ("x", "X") else 10), token.position),
                            token.position)
        if token.kind == "real":
            return _Literal(float(token.text), token.position)
        if token.kind == "string":
            return _Literal(token.text[1:-1], token.position)
        if token.kind == "name":
            return _Name(token.text, token.position)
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
                if not isinstance(left, _Name):
                    raise ScriptError(f"the left side of {token.text!r} must be a blackboard entry", token.position)
                left = _Assignment(token.text, left, self.expression(0), token.position)
                break
            if token.text == "?":
                self.advance()
                then = self.expression(0)
                self.expect(":", "expected ':' in the ternary expression")
                left = _Ternary(left, then, self.expression(_BINDING["?"]), token.position)
                break
            if token.text in _COMPARE:
                ops, operands, positions = [], [left], []
                while self.peek().kind == "op" and self.peek().text in _COMPARE:
                    op = self.advance()
                    ops.append(op.text)
                    positions.append(op.position)
                    operands.append(self.expression(_BINDING["=="] + 1))
                left = _Comparison(tuple(ops), tuple(operands), tuple(positions))
                continue
            self.advance()
            left = _Binary(token.text, left, self.expression(binding + 1), token.position)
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
            if isinstance(node, _Assignment):
                written.add(node.target.name)
                if node.op != ":=":
                    read.add(node.target.name)
                visit(node.value)
            elif isinstance(node, _Name):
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

