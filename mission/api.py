"""The Python API of cosearch: one import for composing, checking and flying missions.

    from mission.api import (MissionLeaf, Port, Status, load_leaves, load_tree, node_registry,
                             export_tree, run_mission, replay_log, run_sweep, validate_tree)

Every function here is what a `cosearch` sub-command does, without the printing:
`validate_tree` is `cosearch tree validate`, `run_mission` is `cosearch run` in the
simulator, `replay_log` is `cosearch replay`, `run_sweep` is `cosearch sweep`. Bad input
raises an exception whose message is the CLI's one sentence (TreeError, ConfigError,
LeafModuleError, SweepError, LogError: all ValueError subclasses)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from py_trees.behaviour import Behaviour
from py_trees.common import Status

from behaviours.base import Port, PortError
from behaviours.mission_leaf import MissionLeaf
from control import VelocityCommand
from logs.reader import LogError
from logs.replay import ReplayReport
from mission.leaves import LeafModule, LeafModuleError, load_leaf_modules
from mission.missions import SimMission, mission_registry, sim_mission, tree_path
from mission.registry import NodeRegistry
from mission.mission_result import MissionResult
from mission.sweep import SweepError, SweepResult, SweepSpec
from mission.xml import TreeError
from robots.schema import ConfigError
from mission.xml import load_tree as load
from mission.xml import check_flight_states, count_nodes
from mission.xml import export_tree as export
from mission.config import load_config
from mission.recording import record_mission
from mission.leaves import leaf_log_metadata
from mission.replay import check
from mission.leaves import check_log_leaves
from mission.sweep import run_sweep as sweep


def node_registry(leaves: Sequence[str | Path] = ()) -> NodeRegistry:
    """The BT.CPP built-ins and the mission leaves, plus every Leaf class of each `leaves`
    file; add your own classes with `registry.register(MyLeaf)`."""
    registry = mission_registry()
    load_leaf_modules(leaves, registry)
    return registry


def load_leaves(path: str | Path, registry: NodeRegistry) -> LeafModule:
    """Register every Leaf class that the Python file `path` defines (what `--leaves` does)."""
    return load_leaf_modules([path], registry)[0]


def load_tree(tree: str | Path, registry: NodeRegistry | None = None, main_tree: str | None = None
              ) -> Behaviour:
    """A bundled tree by name (`cobot_search`) or a BT.CPP v4 XML file, built and checked:
    every port value (literal, SubTree remapping, `{key}` with its default) is type- and
    range-checked and every blackboard key read must be written first (TreeError if not)."""
    return load(tree_path(str(tree)), registry or mission_registry(), main_tree)


def validate_tree(tree: str | Path, registry: NodeRegistry | None = None, main_tree: str | None = None) -> int:
    """Check a tree as `cosearch tree validate` does; returns its node count, raises
    TreeError (one sentence with file:line) otherwise, a leaf certainly in the wrong flight
    state included (mission.xml.flight)."""
    root = load_tree(tree, registry, main_tree)
    check_flight_states(root)
    return count_nodes(root)


def export_tree(root: Behaviour, registry: NodeRegistry | None = None) -> str:
    """`root` as BT.CPP v4 XML with a TreeNodesModel of its non-built-in nodes (Groot2)."""
    return export(root, registry or mission_registry())


def mission(tree: str | Path | Behaviour = "cobot_search", world: str | Path = "office", *, seed: int = 0,
            noise: str = "nominal", controller: str | None = None, config: str | Path | None = None,
            registry: NodeRegistry | None = None) -> SimMission:
    """A seeded simulated mission ready to `run()`: a tree (name, XML file or built root),
    a world (bundled name or YAML), the mission config YAML (default: bundled)."""
    return sim_mission(tree, str(world), seed=seed, noise=noise, controller=controller,
                       config=load_config(config), registry=registry)


def run_mission(tree: str | Path | Behaviour = "cobot_search", world: str | Path = "office", *, seed: int = 0,
                noise: str = "nominal", controller: str | None = None, config: str | Path | None = None,
                registry: NodeRegistry | None = None, log: str | Path | None = None) -> MissionResult:
    """Fly a mission in the simulator and return its result (`result.status`,
    `result.landed_on_cobot`, ...); with `log`, record it as a replayable MCAP file (the
    file must not exist)."""
    flight = mission(tree, world, seed=seed, noise=noise, controller=controller, config=config, registry=registry)
    if log is None:
        return flight.run()

    if Path(log).exists():
        raise ConfigError(f"{log}: already exists; give another path or remove it")
    return record_mission(flight, log, tree=str(tree) if not isinstance(tree, Behaviour) else tree.name,
                          world=str(world), seed=str(seed), noise=noise,
                          **leaf_log_metadata(flight.root, flight.registry))


def replay_log(log: str | Path, tree: str | Path | None = None, registry: NodeRegistry | None = None
               ) -> ReplayReport:
    """Re-run a log's tree (or `tree`) on its observations; `report.identical` is True when
    every command and node status matched. The registry must hold the log's own leaves
    (LeafModuleError names a missing module)."""
    registry = registry or mission_registry()
    notes = check_log_leaves(log, registry)
    report = check(log, tree_path(str(tree)) if tree is not None else None, registry=registry)
    report.notes[:0] = notes
    return report


def run_sweep(task: str, out: str | Path, *, trials: int = 20, seed: int = 0, controller: str = "paper",
              noise: str = "nominal", world: str | None = None, jobs: int | None = None,
              leaves: Sequence[str | Path] = ()) -> SweepResult:
    """N seeded trials of a task (centre, forward, forward-return, cobot or a tree .xml)
    into `out` (trials.csv, summary.json, summary.png); `result.summary` holds the statistics."""
    spec = SweepSpec(task, trials=trials, seed=seed, controller=controller, noise=noise, world=world,
                     leaves=tuple(str(Path(p).resolve()) for p in leaves))
    return sweep(spec, Path(out), jobs=jobs)


__all__ = ["ConfigError", "LeafModuleError", "LogError", "MissionLeaf", "MissionResult", "NodeRegistry", "Port",
           "PortError", "ReplayReport", "SimMission", "Status", "SweepError", "SweepResult", "TreeError",
           "VelocityCommand", "export_tree", "load_leaves", "load_tree", "mission", "node_registry", "replay_log",
           "run_mission", "run_sweep", "validate_tree"]
