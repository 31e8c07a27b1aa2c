"""Where one mission tick's time goes (issue 18): a seeded `forward_return_land` mission in
the `paper` world, nominal noise, recorded with full logging, on one core; every stage of
every tick timed, reported as median and p95 per tick beside the tick's total.

Stages are exclusive (a stage nested in another, such as the detection inside the tree's
tick, counts only in itself): render (the floor and deck warps at the sensor's
resolution), camera (noise, the scaling to the stream and navdata: the rest of
`drone.read`), codec (the H.264 encode and decode of the frame inside it), detection (Vision, computed once per frame), odometry, tree (py_trees and
the leaves, less detection), physics (the simulation's sub-steps), log (the MCAP
recorder), other (the runner's own work: supervisor, blackboard, ground truth).

Times are CPU time of this process (`time.process_time`): everything measured runs on one
thread (OpenCV and the H.264 encoder and decoder are held to one), and the machine is
shared, so wall time would measure the neighbours.

Target (issue 18): the whole tick with full logging <= 2.2 ms, i.e. >= 15x real time at
30 Hz. Run alone with ``python -m bench.bench_tick``."""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from mission.recording import mission_recorder
from mission.missions import sim_mission
from mission.worlds import resolve_world
from robots.sim.simulator import Scene

TREE, WORLD, SEED = "forward_return_land", "paper", 0
STAGES = ("render", "camera", "codec", "detection", "odometry", "tree", "physics", "log", "other")
TARGET_TICK_MS = 1e3 / 30 / 15
# Issue 32: the whole tick at most 1.5x the H.264 encode + decode of its own frames, this run.
TARGET_TICK_PER_CODEC = 1.5


class StageClock:
    """Exclusive CPU time per named stage and tick, by wrapping bound methods of the
    objects under test (the instances only; the classes are never touched)."""

    def __init__(self) -> None:
        self.ticks: list[dict[str, float]] = []
        self._current: dict[str, float] = {}
        self._stack: list[float] = []       # child time accumulated by each open stage

    def wrap(self, owner: object, method: str, stage: str) -> None:
        setattr(owner, method, self.timed(getattr(owner, method), stage))

    def timed(self, inner: Callable, stage: str) -> Callable:
        def timed(*args, **kwargs):
            self._stack.append(0.0)
            t0 = time.process_time()
            try:
                return inner(*args, **kwargs)
            finally:
                elapsed = time.process_time() - t0
                children = self._stack.pop()
                self._current[stage] = self._current.get(stage, 0.0) + elapsed - children
                if self._stack:
                    self._stack[-1] += elapsed
        return timed

    def wrap_tick(self, owner: object, method: str) -> None:
        """The tick itself: its time not claimed by a stage is `other`."""
        self.wrap(owner, method, "other")
        timed = getattr(owner, method)

        def tick(*args, **kwargs):
            self._current = {}
            t0 = time.process_time()
            timed(*args, **kwargs)
            self._current["total"] = time.process_time() - t0
            self.ticks.append(self._current)
        setattr(owner, method, tick)

    def per_stage_ms(self, stage: str) -> np.ndarray:
        return np.array([t.get(stage, 0.0) for t in self.ticks]) * 1e3


def run() -> list[dict]:
    cv2.setNumThreads(1)
    scene = Scene.build(resolve_world(WORLD))
    clock = StageClock()
    with tempfile.TemporaryDirectory() as tmp:
        # Frames made in step: the stages are timed on one thread (the camera thread is
        # bench_missions' row).
        mission = sim_mission(TREE, scene, seed=SEED, noise="nominal", frames_ahead=False)
        recorder = mission_recorder(mission, Path(tmp) / "tick.mcap")
        runner, sim = mission.runner, mission.sim
        runner.observers.append(clock.timed(recorder, "log"))
        clock.wrap(sim.renderer, "render", "render")
        clock.wrap(sim.drone, "read", "camera")
        clock.wrap(sim.drone.camera.encoder, "encode_access_unit", "codec")
        clock.wrap(sim.drone.camera.decoder, "decode_access_unit", "codec")
        clock.wrap(mission.context.vision, "_compute", "detection")
        if runner.odometry is not None:
            clock.wrap(runner.odometry, "update", "odometry")
        clock.wrap(runner.root, "tick_once", "tree")
        clock.wrap(runner.backend, "advance", "physics")
        clock.wrap_tick(runner, "_tick")
        try:
            result = mission.run()
            recorder.write_result(result.to_dict())
        finally:
            recorder.close()
    total = clock.per_stage_ms("total")
    rows = [{"name": f"tick: whole tick, full logging ({1e3 / 30 / np.median(total):.1f}x real time)",
             "median_ms": float(np.median(total)), "p95_ms": float(np.percentile(total, 95)),
             "target_ms": TARGET_TICK_MS, "frames": len(total)}]
    for stage in STAGES:
        ms = clock.per_stage_ms(stage)
        rows.append({"name": f"tick:   {stage}", "median_ms": float(np.median(ms)),
                     "p95_ms": float(np.percentile(ms, 95)), "mean_ms": float(np.mean(ms)),
                     "target_ms": None, "frames": len(ms)})
    codec = clock.per_stage_ms("codec")
    rows.append({"name": "tick: whole tick / the codec of its own frames (median ratio, this run)",
                 "median_ms": float(np.median(total) / np.median(codec)), "target_ms": TARGET_TICK_PER_CODEC,
                 "frames": len(total), "unit": "x"})
    return rows


if __name__ == "__main__":
    for row in run():
        print(row)
