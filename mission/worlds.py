"""Bundled worlds (`office`, `paper`) and resolving a world argument to a file."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from robots.schema import ConfigError
from robots.sim.world import World, load_world


def world_names() -> list[str]:
    folder = resources.files("mission") / "worlds"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def world_path(name_or_path: str) -> Path:
    """A bundled world's file by name, or the given path to a world YAML file."""
    if name_or_path in world_names():
        return Path(str(resources.files("mission") / "worlds" / f"{name_or_path}.yaml"))
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or path.exists():
        return path
    raise ConfigError(f"unknown world {name_or_path!r} (expected one of {', '.join(world_names())} "
                      "or a path to a world YAML file)")


def resolve_world(name_or_path: str) -> World:
    return load_world(world_path(name_or_path))
