"""Shared fixtures: bundled worlds are built once per test session (a floor takes a
fraction of a second to paint)."""

from __future__ import annotations

import pytest

from mission.worlds import resolve_world
from robots.profiles import load_profile
from robots.sim.simulator import Scene


@pytest.fixture(scope="session")
def ardrone():
    return load_profile("ardrone2")


@pytest.fixture(scope="session")
def paper_scene():
    return Scene.build(resolve_world("paper"))


@pytest.fixture(scope="session")
def office_scene():
    return Scene.build(resolve_world("office"))
