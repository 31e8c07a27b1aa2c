"""One trial of a sweep, as a worker flies it: the world, config and registry (cached per
worker), the mission, its row of trials.csv (a failed trial flown again, recorded, when
logs are kept for failures), the worker's set-up and memory, and the executors (a local
process pool, or a Dask cluster) that run trials."""

from __future__ import annotations

import gc
import logging
import os
import platform
import signal
import sys
import threading
from collections.abc import Iterator
from concurrent.futures import Executor, ProcessPoolExecutor
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path

import cv2

from mission import object_sweep
from mission.paper_clock import paper_clock, paper_time
from mission.sweep_spec import SweepError, SweepSpec
from mission.worlds import resolve_world
from robots.sim.simulator import Scene
from mission.config import load_config
from mission.leaves import load_leaf_modules
from mission.missions import mission_registry
from robots.sim.faults import FaultError, parse_fault
from mission.random_search import place_target, random_building
from mission.missions import sim_mission
from mission.recording import record_mission
from mission.leaves import leaf_log_metadata


@lru_cache(maxsize=4)
def cached_scene(world: str):
    return Scene.build(resolve_world(world))


@lru_cache(maxsize=4)
def cached_config(path: str | None):
    return load_config(path)


@lru_cache(maxsize=4)
def cached_registry(leaves: tuple[str, ...]):
    registry = mission_registry()
    load_leaf_modules(leaves, registry)
    return registry


def parse_faults(specs: tuple[str, ...]) -> list:
    try:
        return [parse_fault(s) for s in specs]
    except FaultError as exc:
        raise SweepError(f"--fault: {exc}") from None


def trial_world(spec: SweepSpec, seed: int):
    """A trial's own world: a random building and/or the target put at random (seeded)."""
    world = random_building(seed) if spec.random_building else resolve_world(spec.world_name)
    return place_target(world, seed) if spec.random_target or spec.random_building else world


def _mission(spec: SweepSpec, seed: int):
    config = cached_config(spec.config_path)
    if spec.searches_objects:
        # At least the bundled building's need; a coverage plan that needs more gets it (sim_mission).
        config = config.with_overrides(mission_time_s=max(config.mission_time_s, object_sweep.TIME_LIMIT_S))
    scene = Scene.build(trial_world(spec, seed)) if spec.random_target or spec.random_building else \
        cached_scene(spec.world_name)
    return sim_mission(spec.tree, scene, seed=seed, noise=spec.noise,
                       controller=spec.controller, config=config, faults=parse_faults(spec.faults),
                       registry=cached_registry(spec.leaves))


def run_trial(spec: SweepSpec, index: int, seed: int, log_dir: str | None) -> dict:
    """Fly one trial; returns its trials.csv row (plus `wall_time_s`, not written to the CSV)."""
    mission = _mission(spec, seed)
    landings = object_sweep.LandingWatch(mission.sim)
    mission.runner.observers.append(landings)
    log = None
    if spec.keep_logs == "all" and log_dir:
        log = Path(log_dir) / f"seed-{seed}.mcap"
        result = record_mission(mission, log, **_metadata(spec, seed, mission))
    else:
        result = mission.run()
    extra = {}
    success = result.status == "succeeded"
    if spec.searches_objects:
        extra = object_sweep.trial_fields(result, landings, len(mission.world.areas))
        success = object_sweep.trial_success(result, extra)
    if not success and spec.keep_logs == "failed" and log_dir:
        # Deterministic: the same seed flies the same mission again, this time recorded.
        log = Path(log_dir) / f"seed-{seed}.mcap"
        again = _mission(spec, seed)
        record_mission(again, log, **_metadata(spec, seed, again))
    return {
        "trial": index, "seed": seed, "success": success, "status": result.status,
        "reason": result.reason, "target_seen_s": result.target_seen_s,
        "paper_time_s": paper_time(spec.task, result),
        "paper_clock_s": paper_clock(spec.task, result, seed),
        "mission_time_s": result.mission_time_s, "landing_error_m": result.landing_error_m,
        "landed_on_cobot": result.landed_on_cobot, "path_length_m": result.path_length_m,
        "ticks": result.ticks, "log": str(log) if log else "", "wall_time_s": result.wall_time_s, **extra,
    }


def _metadata(spec: SweepSpec, seed: int, mission) -> dict:
    return {**leaf_log_metadata(mission.root, mission.registry),
            "tree": spec.tree, "world": spec.world_name, "seed": str(seed), "noise": spec.noise,
            "controller": spec.controller, "sweep_task": spec.task, "sweep_seed": str(spec.seed),
            "sweep_faults": list(spec.faults)}


def _one_opencv_thread() -> None:
    """The sweep's workers are its parallelism: a trial is one core's work. OpenCV's own
    thread pool on top of them costs CPU and saves no wall time (measured: 3.7 against
    5.0 ms of CPU a forward-return tick). A process forked from one whose pool has run
    must not resize it (the child would wait on threads it does not have), so the process
    pool's parent sets it before it forks, and a worker only sets it if it is not set."""
    if cv2.getNumThreads() != 1:
        cv2.setNumThreads(1)


def _worker_init() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # the parent handles Ctrl-C
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # and SIGTERM: a worker it terminates just ends


def run_job(args: tuple) -> dict:
    _one_opencv_thread()   # Dask's workers (the process pool's were forked with it)
    # py_trees' blackboard is process-wide: a Dask worker with several threads must fly
    # its trials one at a time (start workers with --nthreads 1 to use every core).
    with _ONE_MISSION_PER_PROCESS:
        row = run_trial(*args)
        # A mission is a web of cycles (tree nodes and their parents, leaves and the
        # context) holding frames; left to the generational collector they pile up in the
        # oldest generation (measured: 135 -> 164 MB over 10 trials in one process, flat
        # at 135 MB with this collection).
        gc.collect()
    # Which worker flew it and its memory after it (not in the CSV): a worker flies many
    # trials, so this shows whether its memory stays flat over a long sweep.
    row["worker"] = f"{platform.node()}:{os.getpid()}"
    row["worker_rss_mb"] = _rss_mb()
    return row


def _rss_mb() -> float:
    """Resident memory now (Linux /proc), else the peak so far (getrusage)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        import resource
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        return peak / 2**20 if sys.platform == "darwin" else peak / 2**10    # bytes on macOS, KiB elsewhere


def worker_memory(rows: list[dict]) -> dict:
    """Per worker, its resident memory after its first trial and after its last (trials in
    the order they finished): equal figures mean memory stayed flat over the sweep."""
    first: dict[str, float] = {}
    last: dict[str, float] = {}
    trials: dict[str, int] = {}
    for r in rows:
        w = r.get("worker")
        if w is None:
            continue
        first.setdefault(w, r["worker_rss_mb"])
        last[w] = r["worker_rss_mb"]
        trials[w] = trials.get(w, 0) + 1
    return {"workers": len(first), "trials_per_worker": sorted(trials.values()),
            "rss_mb_after_first_trial": [round(first[w], 1) for w in first],
            "rss_mb_at_end": [round(last[w], 1) for w in first],
            "growth_mb_max": round(max((last[w] - first[w] for w in first), default=0.0), 1)}


_ONE_MISSION_PER_PROCESS = threading.Lock()


@contextmanager
def trial_executor(kind: str, jobs: int, scheduler: str | None = None) -> Iterator[Executor]:
    """A concurrent.futures Executor for trials: a local process pool, or a Dask cluster
    through `Client.get_executor()` (the `distributed` extra)."""
    if kind == "process":
        import multiprocessing
        ctx = multiprocessing.get_context("fork" if sys.platform.startswith("linux") else "spawn")
        threads = cv2.getNumThreads()
        _one_opencv_thread()     # the workers fork from here, when trials are submitted
        pool = ProcessPoolExecutor(jobs, mp_context=ctx, initializer=_worker_init)
        try:
            yield pool
        except BaseException:
            for p in list(getattr(pool, "_processes", {}).values()):   # our workers only
                p.terminate()
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        else:
            pool.shutdown()
        finally:
            cv2.setNumThreads(threads)     # run_sweep's caller gets its own setting back
        return
    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError:
        raise SweepError("--executor dask needs the distributed extra: pip install 'cosearch[distributed]'") from None
    cluster = None
    if scheduler is None:
        # The nanny's MALLOC_TRIM_THRESHOLD_ slows numpy-heavy trials about 1.7x; None unsets it.
        with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}):
            cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR)
    try:
        try:
            client = Client(cluster if cluster is not None else scheduler, timeout=15)
        except (OSError, TimeoutError, ValueError) as exc:
            raise SweepError(f"--scheduler {scheduler}: cannot connect to a Dask scheduler there ({exc})") from None
        try:
            pool = client.get_executor()
            try:
                yield pool
            except BaseException:
                pool.shutdown(wait=False)
                raise
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()
