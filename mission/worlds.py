"""The bundled worlds (mission/worlds/*.yaml, listed by `world_names()`) and resolving a
world argument (a bundled name or a YAML file) to a World."""

from __future__ import annotations

from pathlib import Path

from mission.bundled import bundled_names, bundled_path
from robots.sim.world import World
from robots.sim.world_file import load_world


def world_names() -> list[str]:
    return bundled_names("worlds", ".yaml")


def world_path(name_or_path: str) -> Path:
    """A bundled world's file by name, or the given path to a world YAML file."""
    return bundled_path(name_or_path, "worlds", ".yaml", "world", (".yaml", ".yml"))


def resolve_world(name_or_path: str) -> World:
    return load_world(world_path(name_or_path))
