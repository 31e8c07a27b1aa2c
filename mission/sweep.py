"""Monte Carlo sweeps: N seeded missions of one task, in parallel, summarised.

What each task reports (metric names, units, summary.png, the paper's table):
mission.sweep_report.

`run_sweep(SweepSpec(...), out)` runs the trials on a process pool (or a Dask cluster), appends each finished
trial's row to `OUT/trials.csv` as it completes (so Ctrl-C keeps them), then rewrites the
file in trial order and writes `summary.json` and `summary.png`.

Seeds: trial i of a sweep with seed S flies with seed `trial_seeds(S, N)[i]`, the i-th word
of `numpy.random.SeedSequence(S).generate_state(N)` (uint32). The list is prefix-stable:
the first 20 seeds of a 100-trial sweep are the seeds of the 20-trial sweep with the same S.

Paper metric (`paper_time_s`, `paper_clock_s`): mission.paper_clock says which interval each
task times, from the milestones the leaves keep.
"""

from __future__ import annotations

import csv
import dataclasses
import gc
import json
import logging
import math
import os
import platform
import signal
import subprocess
import sys
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from mission import object_sweep
from mission.paper_clock import paper_clock, paper_time
from mission.sweep_report import paper_table, save_plot, task_metrics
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


@dataclass
class SweepResult:
    spec: SweepSpec
    out: Path
    rows: list[dict]
    summary: dict
    interrupted: bool = False
    versions: dict = field(default_factory=dict)
    stopped_by: str | None = None        # SIGINT (Ctrl-C) or SIGTERM, when interrupted


def trial_seeds(seed: int, n: int) -> list[int]:
    """The per-trial seeds of a sweep with seed `seed` (prefix-stable in `n`)."""
    if n <= 0:
        return []
    return [int(s) for s in np.random.SeedSequence(seed).generate_state(n, dtype=np.uint32)]


def validate(spec: SweepSpec) -> None:
    """Raise SweepError (one sentence) for a request that cannot run."""
    from mission.missions import tree_path
    from mission.worlds import resolve_world
    from mission.xml import load_tree

    if spec.trials < 1:
        raise SweepError(f"--trials: expected at least 1, got {spec.trials}")
    if spec.controller not in CONTROLLERS:
        raise SweepError(f"--controller: expected paper or improved, got {spec.controller!r}")
    if spec.keep_logs not in KEEP_LOGS:
        raise SweepError(f"--keep-logs: expected failed, all or none, got {spec.keep_logs!r}")
    if spec.task not in TASKS and not spec.task.endswith((".xml", ".scxml")):
        raise SweepError(f"--task {spec.task!r}: expected {', '.join(TASKS)}, a tree .xml or a chart .scxml file")
    if spec.task not in TASKS and not Path(spec.task).is_file():
        raise SweepError(f"--task {spec.task}: no such tree file")
    if spec.config is not None and not Path(spec.config).is_file():
        raise SweepError(f"--config {spec.config}: no such file")
    if (spec.random_target or spec.random_building) and spec.task in TASKS and spec.task != object_sweep.TASK:
        raise SweepError(f"--random-target and --random-building are for --task {object_sweep.TASK} or a tree "
                         f"file that searches areas, not {spec.task!r}")
    if spec.random_building and spec.world is not None:
        raise SweepError("--random-building draws a building per trial; drop --world")
    try:
        load_tree(tree_path(spec.tree), _registry(spec.leaves))
        world = _trial_world(spec, 0) if spec.random_building or spec.random_target else resolve_world(spec.world_name)
        _config(spec.config_path)
        from robots.sim.faults import check_markers
        check_markers(_faults(spec.faults), [m.name for m in world.markers], world.name)
    except Exception as exc:  # TreeError, ConfigError, ...: keep it to one line
        raise SweepError(str(exc).splitlines()[0] if str(exc) else type(exc).__name__) from None


# ---------------------------------------------------------------- one trial (in a worker)

@lru_cache(maxsize=4)
def _scene(world: str):
    from mission.worlds import resolve_world
    from robots.sim.simulator import Scene
    return Scene.build(resolve_world(world))


@lru_cache(maxsize=4)
def _config(path: str | None):
    from mission.config import load_config
    return load_config(path)


@lru_cache(maxsize=4)
def _registry(leaves: tuple[str, ...]):
    from mission.leaves import load_leaf_modules
    from mission.missions import mission_registry

    registry = mission_registry()
    load_leaf_modules(leaves, registry)
    return registry


def _faults(specs: tuple[str, ...]) -> list:
    from robots.sim.faults import FaultError, parse_fault
    try:
        return [parse_fault(s) for s in specs]
    except FaultError as exc:
        raise SweepError(f"--fault: {exc}") from None


def _trial_world(spec: SweepSpec, seed: int):
    """A trial's own world: a random building and/or the target put at random (seeded)."""
    from mission.random_search import place_target, random_building
    from mission.worlds import resolve_world

    world = random_building(seed) if spec.random_building else resolve_world(spec.world_name)
    return place_target(world, seed) if spec.random_target or spec.random_building else world


def _mission(spec: SweepSpec, seed: int):
    from mission.missions import sim_mission
    from robots.sim.simulator import Scene
    config = _config(spec.config_path)
    if spec.searches_objects:
        # At least the bundled building's need; a coverage plan that needs more gets it (sim_mission).
        config = config.with_overrides(mission_time_s=max(config.mission_time_s, object_sweep.TIME_LIMIT_S))
    scene = Scene.build(_trial_world(spec, seed)) if spec.random_target or spec.random_building else \
        _scene(spec.world_name)
    return sim_mission(spec.tree, scene, seed=seed, noise=spec.noise,
                       controller=spec.controller, config=config, faults=_faults(spec.faults),
                       registry=_registry(spec.leaves))


def run_trial(spec: SweepSpec, index: int, seed: int, log_dir: str | None) -> dict:
    """Fly one trial; returns its trials.csv row (plus `wall_time_s`, not written to the CSV)."""
    from mission.recording import record_mission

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
    from mission.leaves import leaf_log_metadata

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


def _job(args: tuple) -> dict:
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


# ---------------------------------------------------------------- statistics and files

def stats(values: list[float]) -> dict:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"n": 0, "mean": None, "sd": None, "median": None, "p95": None, "min": None, "max": None}
    return {"n": int(v.size), "mean": float(v.mean()), "sd": float(v.std(ddof=1)) if v.size > 1 else 0.0,
            "median": float(np.median(v)), "p95": float(np.percentile(v, 95)),
            "min": float(v.min()), "max": float(v.max())}


def summarise(spec: SweepSpec, rows: list[dict]) -> dict:
    """Success rate over the finished trials; times and errors over the successful ones."""
    ok = [r for r in rows if r["success"]]
    extra = {"object_search": object_sweep.summarise(rows, stats)} if spec.searches_objects else {}
    return {
        **extra,
        "task": spec.task, "tree": spec.tree, "world": spec.world_name, "controller": spec.controller,
        "noise": spec.noise, "config": spec.config_path or "<bundled default>", "sweep_seed": spec.seed,
        "faults": list(spec.faults),
        "metrics": [{"key": m.key, "name": m.name, "unit": m.unit} for m in task_metrics(spec.task)],
        "trials_requested": spec.trials, "trials_done": len(rows), "successes": len(ok),
        "success_rate": len(ok) / len(rows) if rows else None,
        "seeds": [r["seed"] for r in rows],
        "mission_time_s": stats([r["mission_time_s"] for r in ok]),
        "paper_time_s": stats([r["paper_time_s"] for r in ok]),
        "paper_clock_s": stats([r["paper_clock_s"] for r in ok]),
        "target_seen_s": stats([r["target_seen_s"] for r in ok]),
        "landing_error_m": stats([r["landing_error_m"] for r in ok]),
        "path_length_m": stats([r["path_length_m"] for r in ok]),
        "statuses": {s: sum(1 for r in rows if r["status"] == s) for s in sorted({r["status"] for r in rows})},
    }


def _csv_value(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(round(v, 6))
    return str(v)


def write_rows(path: Path, rows: list[dict], fields: tuple[str, ...] = CSV_FIELDS, append: bool = False) -> None:
    """Write `rows` as CSV with the columns `fields` (csv_fields(task)); with `append`, add
    them to the file, whose header is written only if it is new (so an appending caller
    must pass the fields the file was started with)."""
    new = not append or not path.exists()
    with path.open("a" if append else "w", newline="") as f:
        w = csv.writer(f)
        if new:
            w.writerow(fields)
        for r in rows:
            w.writerow([_csv_value(r.get(k)) for k in fields])
        f.flush()


def read_rows(path: Path) -> list[dict]:
    with Path(path).open(newline="") as f:
        return list(csv.DictReader(f))


def versions() -> dict:
    from importlib import metadata

    def ver(name: str) -> str:
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return "?"

    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=Path(__file__).parent, timeout=5).stdout.strip() or "?"
        dirty = subprocess.run(["git", "--no-optional-locks", "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True,
                               cwd=Path(__file__).parent, timeout=5).stdout.strip()
        commit += "+dirty" if dirty else ""
    except (OSError, subprocess.SubprocessError):
        commit = "?"
    return {"cosearch": ver("cosearch"), "git": commit, "python": platform.python_version(),
            "numpy": np.__version__, "opencv": ver("opencv-python") if ver("opencv-python") != "?" else
            ver("opencv-python-headless"), "py_trees": ver("py_trees")}


# ---------------------------------------------------------------- the sweep

SWEEP_STATE = "sweep.json"       # the spec a folder's trials belong to
TRIAL_ROWS = "trials.jsonl"      # every finished trial, one JSON object a line, append-only


def spec_identity(spec: SweepSpec) -> dict:
    """What makes two sweeps the same sweep (so one may continue the other): everything in
    the spec but the trial count (a larger one extends it) and which logs are kept."""
    fields = dataclasses.asdict(spec)
    for key in ("trials", "keep_logs"):
        fields.pop(key)
    fields["faults"], fields["leaves"] = list(spec.faults), list(spec.leaves)
    return fields


def _finished_rows(out: Path, spec: SweepSpec, fresh: bool) -> list[dict]:
    """The rows already in `out` for this spec (empty for a new folder, or with `fresh`,
    which clears the old results); SweepError for a folder of another sweep."""
    state, jsonl = out / SWEEP_STATE, out / TRIAL_ROWS
    if fresh:
        for name in (SWEEP_STATE, TRIAL_ROWS, "trials.csv", "summary.json", "summary.png"):
            (out / name).unlink(missing_ok=True)
        if (out / "logs").is_dir():
            for log in [*(out / "logs").glob("seed-*.mcap"), *(out / "logs").glob("seed-*.btlog")]:
                log.unlink()
        return []
    if not state.exists():
        if (out / "trials.csv").exists():
            raise SweepError(f"{out}: holds a sweep's trials.csv but no {SWEEP_STATE}, so it cannot be resumed; "
                             "give --fresh to start over there, or another --out")
        return []
    try:
        recorded = json.loads(state.read_text(encoding="utf-8"))["spec"]
    except (OSError, ValueError, KeyError, TypeError):
        raise SweepError(f"{state}: not a sweep state this version wrote; give --fresh to start over") from None
    mine = spec_identity(spec)
    if recorded != mine:
        changed = ", ".join(f"{k} {recorded.get(k)!r} there, {mine.get(k)!r} here"
                            for k in sorted(set(recorded) | set(mine)) if recorded.get(k) != mine.get(k))
        raise SweepError(f"{out}: holds a sweep of another spec ({changed}); give --fresh to start over there, "
                         "or another --out")
    rows = []
    if jsonl.exists():
        for line in jsonl.read_text(encoding="utf-8").splitlines():
            try:
                rows.append(json.loads(line))
            except ValueError:       # the last line of a killed sweep may be cut: that trial runs again
                break
    return rows


def _write_atomically(path: Path, rows: list[dict], fields: tuple[str, ...]) -> None:
    """trials.csv replaced whole (written beside, then renamed): a kill never leaves it short."""
    partial = path.with_name(path.name + ".partial")
    write_rows(partial, rows, fields)
    os.replace(partial, path)


def run_sweep(spec: SweepSpec, out: Path, *, jobs: int | None = None,
              on_trial: Callable[[dict, int, int], None] | None = None,
              executor: str = "process", scheduler: str | None = None, fresh: bool = False,
              say: Callable[[str], None] | None = None) -> SweepResult:
    """Run the sweep into `out`; `on_trial(row, done, total)` after every trial.
    `executor` "process" (a local process pool of `jobs`) or "dask" (the Dask cluster at
    `scheduler`, or a LocalCluster of `jobs` workers): the same seeds give the same rows.
    A folder that already holds trials of the same spec is continued (its finished trials
    are kept, never re-run or rewritten; a larger `trials` extends it), and `say` gets one
    line saying so; a folder of another spec is a SweepError unless `fresh`, which starts
    over. On KeyboardInterrupt or SIGTERM the finished rows are kept and summarised
    (`interrupted=True`) and the workers are stopped."""
    validate(spec)
    if executor not in EXECUTORS:
        raise SweepError(f"--executor: expected {' or '.join(EXECUTORS)}, got {executor!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    previous = _finished_rows(out, spec, fresh)
    (out / SWEEP_STATE).write_text(json.dumps({"spec": spec_identity(spec)}, indent=2) + "\n", encoding="utf-8")
    log_dir = out / "logs" if spec.keep_logs != "none" else None
    if log_dir is not None:
        log_dir.mkdir(exist_ok=True)
    seeds = trial_seeds(spec.seed, spec.trials)
    csv_path = out / "trials.csv"
    rows: list[dict] = [r for r in previous if 0 <= r.get("trial", -1) < spec.trials]
    finished = {r["trial"] for r in rows}
    if rows and say is not None:
        say(f"resuming the sweep in {out}: {len(finished)} of {spec.trials} trials already done")
    # The columns follow the spec's task, which a resumed folder shares (spec_identity), so
    # the rewrite from trials.jsonl, the appends and the final rewrite agree.
    fields = csv_fields(spec.task, spec.searches_objects)
    _write_atomically(csv_path, sorted(rows, key=lambda r: r["trial"]), fields)  # then appended as trials finish
    jobs = max(1, min(jobs or os.cpu_count() or 1, max(1, spec.trials - len(finished))))
    interrupted = False
    # Absolute: a worker of a Dask cluster has its own working directory.
    work = [(spec, i, s, str(log_dir.resolve()) if log_dir else None) for i, s in enumerate(seeds)
            if i not in finished]
    if log_dir is not None:
        for _spec, _i, s, _d in work:            # what an interrupted trial left is not a result
            (log_dir / f"seed-{s}.mcap").unlink(missing_ok=True)
            (log_dir / f"seed-{s}.btlog").unlink(missing_ok=True)
    jsonl = (out / TRIAL_ROWS).open("a", encoding="utf-8")

    def done(row: dict) -> None:
        rows.append(row)
        jsonl.write(json.dumps(row) + "\n")
        jsonl.flush()
        write_rows(csv_path, [row], fields, append=True)
        if on_trial:
            on_trial(row, len(rows), spec.trials)

    if executor == "process":
        # Paint the world and read the config before the pool forks: every worker starts
        # with them instead of building its own (about a second each).
        if not (spec.random_target or spec.random_building):
            _scene(spec.world_name)
        _config(spec.config_path)
    previous_term = _terminate_as_interrupt()
    stopped_by = None
    try:
        if jobs == 1 and executor == "process":
            for w in work:
                done(_job(w))
        else:
            with trial_executor(executor, jobs, scheduler) as pool:
                pending = {pool.submit(_job, w) for w in work}
                while pending:
                    completed, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for f in completed:
                        done(f.result())
    except KeyboardInterrupt as exc:
        interrupted = True
        stopped_by = "SIGTERM" if exc.args == ("SIGTERM",) else "SIGINT"
    finally:
        jsonl.close()
        if previous_term is not None:
            signal.signal(signal.SIGTERM, previous_term)
    memory = worker_memory(rows)             # in finishing order, before the sort
    rows.sort(key=lambda r: r["trial"])
    _write_atomically(csv_path, rows, fields)
    summary = summarise(spec, rows)
    summary["worker_memory"] = memory
    summary["interrupted"] = interrupted
    summary["jobs"] = jobs
    summary["versions"] = versions()
    summary["wall_time_s"] = stats([r["wall_time_s"] for r in rows])
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    save_plot(summary, rows, out / "summary.png")
    if log_dir is not None and not any(log_dir.iterdir()):
        log_dir.rmdir()
    return SweepResult(spec, out, rows, summary, interrupted, summary["versions"], stopped_by)


def _terminate_as_interrupt() -> Any:
    """In the main thread, SIGTERM becomes a KeyboardInterrupt for the sweep's length (so a
    service manager's stop keeps the finished rows and stops the workers, as Ctrl-C does);
    returns the handler it replaced, or None."""
    if threading.current_thread() is not threading.main_thread():
        return None

    def interrupt(_signum: int, _frame: Any) -> None:
        raise KeyboardInterrupt("SIGTERM")

    return signal.signal(signal.SIGTERM, interrupt)


def run_paper(trials: int, seed: int, out: Path, *, jobs: int | None = None, noise: str = "nominal",
              keep_logs: str = "failed", on_trial: Callable[[str, dict, int, int], None] | None = None,
              executor: str = "process", scheduler: str | None = None,
              fresh: bool = False) -> tuple[list[SweepResult], bool]:
    """The paper's three experiments, each flown twice: the paper's protocol (its `paper_*`
    tree, configs/paper.yaml, the paper's controller) and cosearch's own method (its tree,
    the default config, the improved controller)."""
    results = []
    for experiment in PAPER_TASKS:
        for pattern, controller in PAPER_ROWS:
            task = pattern.format(experiment)
            spec = SweepSpec(task, trials=trials, seed=seed, controller=controller, noise=noise,
                             keep_logs=keep_logs)
            label = f"{task}/{controller}"
            cb = (lambda row, d, n, label=label: on_trial(label, row, d, n)) if on_trial else None
            result = run_sweep(spec, Path(out) / f"{task}-{controller}", jobs=jobs, on_trial=cb, fresh=fresh,
                               executor=executor, scheduler=scheduler)
            results.append(result)
            if result.interrupted:
                return results, True
    table = paper_table(results)
    (Path(out) / "paper_table.md").write_text(table + "\n")
    (Path(out) / "summary.json").write_text(json.dumps(
        {"trials": trials, "sweep_seed": seed, "seeds": trial_seeds(seed, trials), "noise": noise,
         "versions": versions(),
         "sweeps": [{k: r.summary[k] for k in ("task", "controller", "config", "success_rate", "trials_done",
                                                "paper_time_s", "paper_clock_s", "mission_time_s",
                                                "landing_error_m")}
                    for r in results]}, indent=2) + "\n")
    return results, False


__all__ = ["SweepSpec", "SweepResult", "SweepError", "TASKS", "PAPER_TASKS", "PAPER_ROWS", "trial_seeds",
           "run_sweep", "run_paper", "summarise", "stats", "read_rows", "run_trial", "validate", "csv_fields"]
