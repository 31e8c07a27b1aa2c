"""Files shipped inside the `mission` package (worlds, trees, configs), found by name."""

from __future__ import annotations

import difflib
from importlib import resources
from pathlib import Path

from robots.schema import ConfigError


def bundled_names(folder: str, suffix: str) -> list[str]:
    """Names (without `suffix`) of the files in mission/<folder>/."""
    return sorted(p.name[:-len(suffix)] for p in (resources.files("mission") / folder).iterdir()
                  if p.name.endswith(suffix))


def bundled_path(name_or_path: str, folder: str, suffix: str, what: str, accepted: tuple[str, ...]) -> Path:
    """A bundled file by name, or `name_or_path` itself when it looks like a path."""
    if name_or_path in bundled_names(folder, suffix):
        return Path(str(resources.files("mission") / folder / f"{name_or_path}{suffix}"))
    path = Path(name_or_path)
    if path.suffix in accepted or path.exists():
        return path
    names = bundled_names(folder, suffix)
    close = difflib.get_close_matches(name_or_path, names, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise ConfigError(f"unknown {what} {name_or_path!r}{hint} (expected one of "
                      f"{', '.join(names)} or a path to a {what} file)")
