"""Whole missions and sweeps (issue 6): the real-time factor of one `forward_return_land`
mission in the `paper` world with and without full logging, and sweep throughput.

Targets (one core): >= 15x real time without logging (<= 66.7 ms of wall time per
simulated second) and >= 5x with full logging (<= 200 ms). Throughput: trials per minute
of a `forward-return` sweep with logging off on every core of this machine (no target;
it is what a user plans a Monte Carlo study with), on the process pool and on a Dask
LocalCluster of as many workers, whose rows must be identical.

Issue 32's targets here: full logging adds <= 10 % to a mission's CPU time (paired runs
of the same seed; its share of the wall time is reported beside it), and the process-pool sweep flies a trial in <= 1.2 s of wall time on
both cores (1000 trials in 20 minutes). Also issue 32's pipelining lever: the same
missions with the camera's frames made in step instead of ahead on their own thread
(robots.sim.frame_ahead), wall and CPU time paired by seed, and the sweep both ways."""

from __future__ import annotations

import contextlib
import os
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from mission.recording import record_mission
from mission import missions
from mission.missions import sim_mission
from mission.sweep import SweepSpec, run_sweep
from mission.worlds import resolve_world
from robots.sim.simulator import Scene

TREE, WORLD = "forward_return_land", "paper"
SEEDS = (0, 1, 2)
SWEEP_TRIALS = 8
# Issue 32: a tick at most 1.5x the codec of its own frames (bench_tick's row is the CPU of a
# tick made in step; this one is the wall time a user waits, frames made ahead).
TARGET_TICK_PER_CODEC = 1.5


def _per_simulated_second(scene: Scene, seed: int, log: Path | None, frames_ahead: bool = True,
                          codec_s: list[float] | None = None) -> tuple[float, int, float, float]:
    """(wall ms per simulated s, ticks, CPU ms per simulated s, wall s); codec_s, when given,
    collects the CPU time of each encode and decode (on whichever thread runs it)."""
    mission = sim_mission(TREE, scene, seed=seed, noise="nominal", frames_ahead=frames_ahead)
    if codec_s is not None:
        drone = mission.sim.drone
        for owner, method in ((drone.camera.encoder, "encode_access_unit"), (drone.camera.decoder, "decode_access_unit")):
            setattr(owner, method, _thread_timed(getattr(owner, method), codec_s))
    t0, c0 = time.perf_counter(), time.process_time()
    result = record_mission(mission, log) if log is not None else mission.run()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return wall / result.mission_time_s * 1e3, result.ticks, cpu / result.mission_time_s * 1e3, wall


def _thread_timed(inner, into: list[float]):
    def timed(*args, **kwargs):
        t0 = time.thread_time()
        try:
            return inner(*args, **kwargs)
        finally:
            into.append(time.thread_time() - t0)
    return timed


def run() -> list[dict]:
    cv2.setNumThreads(1)
    scene = Scene.build(resolve_world(WORLD))
    plain, logged, in_step, ticks = [], [], [], 0
    plain_cpu, logged_cpu, in_step_cpu, tick_per_codec = [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in SEEDS:     # alternate, so machine noise hits all alike
            ms, n, cpu, _ = _per_simulated_second(scene, seed, None)
            plain.append(ms)
            plain_cpu.append(cpu)
            ticks += n
            codec_s: list[float] = []
            ms, _, cpu, wall = _per_simulated_second(scene, seed, Path(tmp) / f"{seed}.mcap", codec_s=codec_s)
            logged.append(ms)
            logged_cpu.append(cpu)
            # The wall time of the mission's ticks against the encode + decode of their frames.
            tick_per_codec.append(wall / sum(codec_s))
            (Path(tmp) / f"{seed}.mcap").unlink()
            ms, _, cpu, _ = _per_simulated_second(scene, seed, None, frames_ahead=False)
            in_step.append(ms)
            in_step_cpu.append(cpu)
        jobs = os.cpu_count() or 1
        spec = SweepSpec("forward-return", trials=SWEEP_TRIALS, seed=0, keep_logs="none")
        sweep_wall = {}
        for executor in ("process", "dask", "in step"):    # the same rows; the same speed is the claim
            t0 = time.perf_counter()
            if executor == "in step":
                with frames_in_step():
                    run_sweep(spec, Path(tmp) / "in-step", jobs=jobs, executor="process")
            else:
                run_sweep(spec, Path(tmp) / executor, jobs=jobs, executor=executor)
            sweep_wall[executor] = time.perf_counter() - t0
        same = (Path(tmp) / "process" / "trials.csv").read_text() == (Path(tmp) / "dask" / "trials.csv").read_text()
    plain_ms, logged_ms = float(np.median(plain)), float(np.median(logged))
    per_trial = {k: wall / SWEEP_TRIALS for k, wall in sweep_wall.items()}
    return [
        {"name": f"missions: forward-return, no logging, per simulated s ({1e3 / plain_ms:.1f}x real time)",
         "median_ms": plain_ms, "target_ms": 1e3 / 15, "frames": ticks},
        {"name": f"missions: forward-return, full logging, per simulated s ({1e3 / logged_ms:.1f}x real time)",
         "median_ms": logged_ms, "target_ms": 200.0, "frames": ticks},
        {"name": "missions: what full logging adds to a mission's CPU time (median of paired runs)",
         "median_ms": float(np.median([(lg - pl) / pl * 100 for pl, lg in zip(plain_cpu, logged_cpu)])),
         "target_ms": 10.0, "frames": len(plain), "unit": "%"},
        {"name": "missions: what full logging adds to a mission's wall time (median of paired runs)",
         "median_ms": float(np.median([(lg - pl) / pl * 100 for pl, lg in zip(plain, logged)])),
         "target_ms": None, "frames": len(plain), "unit": "%"},
        {"name": "missions: full-logging tick, wall time / the encode + decode of its own frames (median, this run)",
         "median_ms": float(np.median(tick_per_codec)), "target_ms": TARGET_TICK_PER_CODEC, "frames": len(plain),
         "unit": "x"},
        {"name": "missions: the same, frames made in step, not ahead on a thread (wall, per simulated s)",
         "median_ms": float(np.median(in_step)), "target_ms": None, "frames": ticks},
        {"name": "missions: frames ahead / in step, wall time (median of paired runs)",
         "median_ms": float(np.median([a / b for a, b in zip(plain, in_step)])), "target_ms": None,
         "frames": len(plain), "unit": "x"},
        {"name": "missions: frames ahead / in step, CPU time (median of paired runs)",
         "median_ms": float(np.median([a / b for a, b in zip(plain_cpu, in_step_cpu)])), "target_ms": None,
         "frames": len(plain), "unit": "x"},
        *({"name": f"sweep: forward-return, logging off, {jobs} jobs, {k} ({60 / t:.1f} trials/min"
                   + ("" if k != "dask" else f", rows {'identical' if same else 'DIFFER'}") + ")",
           "median_ms": t * 1e3, "target_ms": 1200.0 if k == "process" else None, "frames": SWEEP_TRIALS}
          for k, t in per_trial.items()),
    ]


@contextlib.contextmanager
def frames_in_step():
    """sim_mission's frames made in step in this process and the sweep workers it forks."""
    saved = missions.sim_mission.__kwdefaults__["frames_ahead"]
    missions.sim_mission.__kwdefaults__["frames_ahead"] = False
    try:
        yield
    finally:
        missions.sim_mission.__kwdefaults__["frames_ahead"] = saved


if __name__ == "__main__":
    for row in run():
        print(row)
