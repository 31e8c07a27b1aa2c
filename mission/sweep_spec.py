"""What a sweep is: its spec (task, trials, seed, controller, noise, world, config,
faults, leaves), the tasks it knows, its per-trial seeds and its CSV columns."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mission import object_sweep
from robots.errors import CosearchError

PAPER_CONFIG = Path(__file__).with_name("configs") / "paper.yaml"

# task -> (tree, default world, config: None = bundled default, "paper" = configs/paper.yaml)
TASKS: dict[str, tuple[str, str, str | None]] = {
    "centre": ("centre_on_marker", "paper_centre", None),
    "forward": ("forward_search", "paper", None),
    "forward-return": ("forward_return_land", "paper", None),
    "paper-centre": ("paper_centre_on_marker", "paper_centre", "paper"),
    "paper-forward": ("paper_forward_search", "paper", "paper"),
    "paper-forward-return": ("paper_forward_return_land", "paper", "paper"),
    "cobot": ("cobot_search", "office", None),
    "object-search": ("object_search", "building", None),
}
PAPER_TASKS = ("centre", "forward", "forward-return")
# --paper: per experiment, the paper's method in cosearch and cosearch's own, with its controller.
PAPER_ROWS = (("paper-{}", "paper"), ("{}", "improved"))
CONTROLLERS = ("paper", "improved")
KEEP_LOGS = ("failed", "all", "none")
EXECUTORS = ("process", "dask")

# Every task's trials.csv columns; the object search adds object_sweep.FIELDS (csv_fields).
CSV_FIELDS = ("trial", "seed", "success", "status", "reason", "target_seen_s", "paper_time_s", "paper_clock_s",
              "mission_time_s", "landing_error_m", "landed_on_cobot", "path_length_m", "ticks", "log")


def csv_fields(task: str, searches_objects: bool = False) -> tuple[str, ...]:
    """trials.csv's columns for a sweep of `task`: the common ones, and for the object
    search (or a tree flown over random targets) its own after them."""
    return (*CSV_FIELDS, *object_sweep.FIELDS) if task == object_sweep.TASK or searches_objects else CSV_FIELDS


class SweepError(CosearchError):
    """A bad sweep request (unknown task, missing file); the message is one sentence."""


@dataclass(frozen=True)
class SweepSpec:
    task: str                          # a TASKS key or a tree XML path
    trials: int = 20
    seed: int = 0
    controller: str = "paper"
    noise: str = "nominal"
    world: str | None = None           # default: the task's world (office for a tree file)
    config: str | None = None          # default: the task's config
    keep_logs: str = "failed"
    faults: tuple[str, ...] = ()       # robots.sim.faults specs, all injected in every trial
    leaves: tuple[str, ...] = ()       # Python files of user leaves the tree needs (mission.leaves)
    random_target: bool = False        # object-search: the target on a random area's free floor per trial
    random_building: bool = False      # object-search: a random building per trial (mission.random_search)

    @property
    def tree(self) -> str:
        return TASKS[self.task][0] if self.task in TASKS else self.task

    @property
    def searches_objects(self) -> bool:
        """An object search: the task, or a tree file of one flown over random targets
        (its rows and success rule are the object search's)."""
        return self.task == object_sweep.TASK or self.random_target or self.random_building

    @property
    def world_name(self) -> str:
        if self.random_building:
            return "random-building"
        return self.world or (TASKS[self.task][1] if self.task in TASKS else "office")

    @property
    def config_path(self) -> str | None:
        if self.config is not None:
            return self.config
        kind = TASKS[self.task][2] if self.task in TASKS else None
        return str(PAPER_CONFIG) if kind == "paper" else None


def trial_seeds(seed: int, n: int) -> list[int]:
    """The per-trial seeds of a sweep with seed `seed` (prefix-stable in `n`)."""
    if n <= 0:
        return []
    return [int(s) for s in np.random.SeedSequence(seed).generate_state(n, dtype=np.uint32)]
