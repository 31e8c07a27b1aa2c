"""BehaviorTree.CPP v4's scripting language, its syntax tree: the values a script works
with (BT.CPP's types and conversions) and each kind of expression, evaluated against an
Environment. mission.bt.script reads the text into these nodes (its module docstring
gives the grammar and the types)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

from robots.errors import CosearchError

# Values a script may make: BT.CPP's script integers are int64, and a string past this is a
# runaway `s = s .. s`, not a message (forty doublings reached 6 GB).
MAX_INT = 2**63 - 1
MAX_STRING_CHARS = 1_000_000
_EPSILON = 1.1920928955078125e-07   # float's epsilon, which BT.CPP's IsSame() uses for doubles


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
class Literal:
    """A number, string or bool written in the script."""

    value: Any
    position: int

    def evaluate(self, env: Environment) -> Any:
        return self.value


@dataclass(frozen=True)
class Name:
    """An enum (registered by the mission) or else a blackboard entry, read."""

    name: str
    position: int

    def evaluate(self, env: Environment) -> Any:
        if self.name in env.enums:
            return env.enums[self.name]
        if not env.variables.exists(self.name):
            raise ScriptError(f"blackboard entry {self.name!r} is not set", self.position)
        return env.variables.get(self.name)


@dataclass(frozen=True)
class Unary:
    """-x, ~x (integers) or !x."""

    op: str
    operand: Any
    position: int

    def evaluate(self, env: Environment) -> Any:
        value = self.operand.evaluate(env)
        if not _is_number(value):
            raise ScriptError(f"operator {self.op!r} needs a number, got {_text(value)!r}", self.position)
        if self.op == "-":
            return bounded(-value, self.position)
        if self.op == "!":
            return not value
        if not float(value).is_integer():
            raise ScriptError(f"operator '~' needs an integer, got {value!r}", self.position)
        return bounded(~int(value), self.position)


def bounded(value: Any, position: int) -> Any:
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
class Binary:
    """Arithmetic, string joining (..), bitwise and logic (&&, || short-circuit)."""

    op: str
    left: Any
    right: Any
    position: int

    def evaluate(self, env: Environment) -> Any:
        return bounded(self._evaluate(env), self.position)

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
class Comparison:
    """A chain a < b <= c, each pair compared as BT.CPP compares (numbers within epsilon)."""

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
class Ternary:
    """cond ? a : b."""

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
            return bounded(int(value), position)
        raise ScriptError(f"entry {key!r} holds an integer and cannot take {value!r} without losing precision",
                          position)
    if isinstance(like, float):
        return float(value)
    return value


@dataclass(frozen=True)
class Assignment:
    """name := / = / += -= *= /= expr: := creates the entry, the others convert to its type."""

    op: str
    target: Name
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
            result = bounded(current + value, self.position)
        elif not _is_number(current):
            raise ScriptError(f"operator {self.op!r} needs a number in entry {key!r}, it holds {current!r}",
                              self.position)
        else:
            result = _converted(bounded(_arithmetic(self.op[0], current, value), self.position), current, key, env,
                                self.position)
        env.variables.set(key, result)
        return result
