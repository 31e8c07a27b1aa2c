"""Run many seeded simulator missions on both cores (each worker builds a world once)."""

from __future__ import annotations

import dataclasses
import multiprocessing
from functools import lru_cache

from mission.config import load_config
from mission.missions import sim_mission
from mission.worlds import resolve_world
from robots.sim.simulator import Scene

N_SEEDS = 20


@lru_cache(maxsize=8)
def _scene(world: str, move_target: tuple[float, float] | None, remove_target: bool) -> Scene:
    w = resolve_world(world)
    markers = w.markers
    if remove_target:
        markers = tuple(m for m in markers if m.name != "target")
    if move_target is not None:
        markers = tuple(dataclasses.replace(m, x=move_target[0], y=move_target[1]) if m.name == "target" else m
                        for m in markers)
    return Scene.build(dataclasses.replace(w, markers=markers))


def _one(job: tuple) -> dict:
    tree, world, seed, config, move_target, remove_target = job
    mission = sim_mission(tree, _scene(world, move_target, remove_target), seed=seed,
                          config=load_config(config) if config else None)
    result = mission.run()
    return {"seed": seed, **result.to_dict()}


def run_seeds(tree: str, world: str, seeds=range(N_SEEDS), config: str | None = None,
              move_target: tuple[float, float] | None = None, remove_target: bool = False) -> list[dict]:
    jobs = [(tree, world, seed, config, move_target, remove_target) for seed in seeds]
    with multiprocessing.get_context("fork").Pool(2) as pool:
        return pool.map(_one, jobs)


def summary(rows: list[dict]) -> str:
    return "; ".join(f"seed {r['seed']}: {r['status']} ({r['reason']}, err "
                     f"{r['landing_error_m'] if r['landing_error_m'] is None else round(r['landing_error_m'], 3)})"
                     for r in rows)
