"""Reading YAML configuration into typed values with one clear error per mistake.

Every check names the file and the dotted field and says what was expected, so the CLI
can print the message as it is and exit 2."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml


class ConfigError(ValueError):
    """A configuration file is wrong; the message is one sentence for the user."""


class Fields:
    """Typed access to one YAML mapping, with errors that name `source` and `path`."""

    def __init__(self, data: Any, source: str, path: str = "") -> None:
        self.source = source
        self.path = path
        if not isinstance(data, Mapping):
            raise self.error(f"expected a mapping, got {_kind(data)}")
        self.data = data
        self._seen: set[str] = set()

    def where(self, key: str | int | None = None) -> str:
        if key is None:
            return self.path or "<top level>"
        if isinstance(key, int):
            return f"{self.path}[{key}]"
        return f"{self.path}.{key}" if self.path else key

    def error(self, message: str, key: str | int | None = None) -> ConfigError:
        return ConfigError(f"{self.source}: {self.where(key)}: {message}")

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = ...) -> Any:
        self._seen.add(key)
        if key not in self.data:
            if default is ...:
                raise self.error("is required but missing", key)
            return default
        return self.data[key]

    def sub(self, key: str, default: Any = ...) -> "Fields":
        value = self.raw(key, default)
        return Fields(value, self.source, self.where(key))

    def number(self, key: str, default: Any = ..., *, lo: float | None = None,
               hi: float | None = None, positive: bool = False) -> float:
        value = self.raw(key, default)
        return check_number(value, self.source, self.where(key), lo=lo, hi=hi, positive=positive)

    def integer(self, key: str, default: Any = ..., *, lo: int | None = None,
                hi: int | None = None) -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(f"expected an integer, got {_kind(value)}", key)
        if lo is not None and value < lo or hi is not None and value > hi:
            raise self.error(f"expected an integer in [{lo}, {hi}], got {value}", key)
        return int(value)

    def string(self, key: str, default: Any = ..., *, choices: Sequence[str] | None = None) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self.error(f"expected a string, got {_kind(value)}", key)
        if choices is not None and value not in choices:
            raise self.error(f"expected one of {', '.join(choices)}, got {value!r}", key)
        return value

    def numbers(self, key: str, length: int, default: Any = ..., *,
                lo: float | None = None, hi: float | None = None) -> tuple[float, ...]:
        value = self.raw(key, default)
        where = self.where(key)
        if not isinstance(value, (list, tuple)) or len(value) != length:
            raise ConfigError(f"{self.source}: {where}: expected a list of {length} numbers, "
                              f"got {_kind(value)}")
        return tuple(check_number(v, self.source, f"{where}[{i}]", lo=lo, hi=hi)
                     for i, v in enumerate(value))

    def range(self, key: str, default: Any = ..., *, lo: float | None = None) -> tuple[float, float]:
        """A [min, max] pair (or one number, meaning min = max)."""
        value = self.raw(key, default)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = [value, value]
        pair = Fields({"v": value}, self.source, self.path).numbers("v", 2, lo=lo)
        if pair[0] > pair[1]:
            raise self.error(f"expected [min, max] with min <= max, got {list(pair)}", key)
        return pair[0], pair[1]

    def items(self, key: str, default: Any = ...) -> list[Any]:
        value = self.raw(key, default)
        if not isinstance(value, list):
            raise self.error(f"expected a list, got {_kind(value)}", key)
        return value

    def reject_unknown(self) -> None:
        """Unknown fields are almost always typos; say so instead of ignoring them."""
        unknown = [k for k in self.data if k not in self._seen]
        if unknown:
            raise self.error(f"unknown field {unknown[0]!r} (expected one of: "
                             f"{', '.join(sorted(self._seen))})")


def check_number(value: Any, source: str, where: str, *, lo: float | None = None,
                 hi: float | None = None, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{source}: {where}: expected a number, got {_kind(value)}")
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"{source}: {where}: expected a finite number, got {value}")
    if positive and value <= 0:
        raise ConfigError(f"{source}: {where}: expected a positive number, got {value:g}")
    if lo is not None and value < lo or hi is not None and value > hi:
        raise ConfigError(f"{source}: {where}: expected a number in [{lo:g}, {hi:g}], got {value:g}"
                          if lo is not None and hi is not None else
                          f"{source}: {where}: expected a number >= {lo:g}, got {value:g}"
                          if lo is not None else
                          f"{source}: {where}: expected a number <= {hi:g}, got {value:g}")
    return value


def load_yaml(path: str | Path) -> Any:
    """Safe-load one YAML file; missing files and syntax errors become ConfigError."""
    path = Path(path)
    try:
        text = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a directory, expected a YAML file") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot be read ({exc.strerror})") from None
    try:
        return yaml.safe_load(text.decode("utf-8"))
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: is not UTF-8 text, expected a YAML file") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "invalid YAML"
        raise ConfigError(f"{path}: is not valid YAML{at}: {problem}") from None
    except RecursionError:
        raise ConfigError(f"{path}: YAML nesting is too deep") from None


def _kind(value: Any) -> str:
    if value is None:
        return "nothing"
    if isinstance(value, bool):
        return f"a boolean ({value})"
    if isinstance(value, (int, float)):
        return f"the number {value!r}"
    if isinstance(value, str):
        shown = value if len(value) <= 40 else value[:37] + "..."
        return f"the string {shown!r}"
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)}"
    return type(value).__name__
