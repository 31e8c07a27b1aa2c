"""The one kit for checking a value before it is used: a number (finite, optionally
positive or within bounds), a whole number, one of some words.

Each check returns the value typed or raises ValueProblem. Its message is one phrase,
"expected <what>, got <value>". The caller puts in front of it where the value came from.
Callers that say "expects" (a node's port, a fault's parameter) build their sentence from
`.expected` and `.got`:

- a YAML file and field (robots.schema.Fields);
- a tree node's port (behaviours.base.check_value);
- a fault's parameter (robots.sim.faults);
- a command-line option (mission.cli.common);
- a pattern parameter or a dataclass field (control).

This module lives in control, the lowest layer, so that every layer above can use it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from typing import Any

__all__ = ["ValueProblem", "describe", "shown", "number", "whole", "one_of", "checked_field", "check_fields"]

_WHOLE_TEXT = re.compile(r"[-+]?[0-9]+")


class ValueProblem(ValueError):
    """A value is not what was expected. `expected` names what was (e.g. "a positive
    number"), `got` shows what came instead. The message is "expected ..., got ..."."""

    def __init__(self, expected: str, got: str) -> None:
        super().__init__(f"expected {expected}, got {got}")
        self.expected = expected
        self.got = got


def shown(number_: float | int) -> str:
    """A number as a message shows it: 0.5, 2, 1e-05. Python's shortest repr is used
    when %g would round the number."""
    if isinstance(number_, bool) or not isinstance(number_, (int, float)):
        return repr(number_)
    short = f"{number_:g}"
    return short if not math.isfinite(number_) or float(short) == number_ else repr(float(number_))


def describe(value: Any) -> str:
    """What a wrong value was, in words: "the string 'five'", "a list of 2", "nothing"."""
    if value is None:
        return "nothing"
    if isinstance(value, bool):
        return f"a boolean ({value})"
    if isinstance(value, (int, float)):
        return f"the number {shown(value)}"
    if isinstance(value, str):
        text = value if len(value) <= 40 else value[:37] + "..."
        return f"the string {text!r}"
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)}"
    return type(value).__name__


def _bounds(kind: str, lo: float | None, hi: float | None, positive: bool) -> str:
    if lo is not None and hi is not None:
        return f"{kind} in [{shown(lo)}, {shown(hi)}]"
    if lo is not None:
        return f"{kind} of at least {shown(lo)}"
    if hi is not None:
        return f"{'a positive ' + kind[2:] if positive else kind} of at most {shown(hi)}"
    return f"a positive {kind[2:]}" if positive else kind


def number(value: Any, *, lo: float | None = None, hi: float | None = None, positive: bool = False,
           text: bool = False) -> float:
    """`value` as a finite float. `positive`: > 0. `lo`, `hi`: inclusive bounds. `text`:
    numeric strings are read too ("2.5", " 3 "), as XML attributes and options carry them.
    A boolean is never a number."""
    if text and isinstance(value, str):
        try:
            result = float(value.strip())
        except ValueError:
            raise ValueProblem("a number", describe(value)) from None
    elif isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueProblem("a number", describe(value))
    else:
        result = float(value)
    if not math.isfinite(result):
        raise ValueProblem("a finite number", shown(result))
    if (positive and result <= 0) or (lo is not None and result < lo) or (hi is not None and result > hi):
        raise ValueProblem(_bounds("a number", lo, hi, positive), shown(result))
    return result


def whole(value: Any, *, lo: int | None = None, hi: int | None = None, text: bool = False,
          fractionless: bool = False) -> int:
    """`value` as an int. `lo`, `hi`: inclusive bounds. `text`: decimal digit strings are
    read too ("12", "-3"). `fractionless`: a number with no fraction counts too (4.0, "4.0":
    pattern and fault parameters); without it a float is refused, as BT.CPP reads an int
    port and YAML an integer field."""
    expected = _bounds("a whole number", lo, hi, False)
    if fractionless and not isinstance(value, bool) and isinstance(value, (int, float, str)):
        try:
            result_f = number(value, text=text)
        except ValueProblem:
            raise ValueProblem(expected, describe(value)) from None
        if result_f != int(result_f):
            raise ValueProblem(expected, shown(result_f))
        result = int(result_f)
    elif text and isinstance(value, str):
        if not _WHOLE_TEXT.fullmatch(value.strip()):
            raise ValueProblem(expected, describe(value))
        result = int(value.strip())
    elif isinstance(value, bool) or not isinstance(value, int):
        raise ValueProblem(expected, describe(value))
    else:
        result = value
    if (lo is not None and result < lo) or (hi is not None and result > hi):
        raise ValueProblem(expected, str(result))
    return result


def one_of(value: Any, choices: Iterable[str], *, fold: bool = False) -> str:
    """`value` if it is one of `choices`. `fold`: compared without case and surrounding
    spaces; the choice is returned as spelt in `choices`."""
    options = list(choices)
    if isinstance(value, str):
        key = value.strip().lower() if fold else value
        for option in options:
            if key == (option.lower() if fold else option):
                return option
    listed = ", ".join(repr(o) for o in options)
    raise ValueProblem(f"one of {listed}", describe(value))


def checked_field(owner: Any, name: str, **rules: Any) -> float:
    """A numeric field of a dataclass checked by `number`'s rules and returned as a float;
    ValueError "Owner.field: expected ..., got ..."."""
    try:
        return number(getattr(owner, name), **rules)
    except ValueProblem as problem:
        raise ValueError(f"{type(owner).__name__}.{name}: {problem}") from None


def check_fields(owner: Any, names: Iterable[str], *, optional: bool = False, **rules: Any) -> None:
    """checked_field for several fields with one rule; `optional`: None passes."""
    for name in names:
        if not (optional and getattr(owner, name) is None):
            checked_field(owner, name, **rules)
