"""MCAP logging and replay speed (issue 5), on one seeded `forward_search` mission in the
`paper` world with nominal noise.

Targets (one core): recording every topic (the camera's H.264 access units, zstd chunks)
<= 3 ms per tick; the whole simulated mission with logging >= 5x real time, i.e. <= 200 ms
of wall time per simulated second; replay >= 600 ticks/s (issue 18; issue 5 asked 300),
i.e. <= 1.67 ms per tick.

Per-tick costs are medians over 30-tick windows of the mean, so the chunk flushes count; a
median of single ticks would hide them."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from mission.recording import mission_recorder
from mission.replay import check
from mission.missions import sim_mission
from mission.worlds import resolve_world
from robots.sim.simulator import Scene

TREE, WORLD, SEED = "forward_search", "paper", 1
WINDOW = 30


def _windows(samples: list[float]) -> float:
    means = [float(np.mean(samples[i:i + WINDOW])) for i in range(0, len(samples) - WINDOW + 1, WINDOW)]
    return float(np.median(means)) * 1e3


def record_timed(mission, path: Path, clock=time.perf_counter) -> tuple[object, list[float], float]:
    """Run `mission` recorded to `path`: (its result, the recorder's time per tick, the
    whole run's time), all on `clock`."""
    recorder = mission_recorder(mission, path)
    per_tick: list[float] = []

    def timed(tick) -> None:
        t0 = clock()
        recorder(tick)
        per_tick.append(clock() - t0)

    mission.runner.observers.append(timed)
    t0 = clock()
    try:
        result = mission.run()
        recorder.write_result(result.to_dict())
    finally:
        recorder.close()
    return result, per_tick, clock() - t0


def run() -> list[dict]:
    cv2.setNumThreads(1)
    scene = Scene.build(resolve_world(WORLD))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        result, per_tick, wall = record_timed(sim_mission(TREE, scene, seed=SEED, noise="nominal"), path)
        t0 = time.process_time()    # CPU time: on the shared machine wall time measures the neighbours
        report = check(path)
        replay = time.process_time() - t0
        assert report.identical, report.summary()
    ticks = len(per_tick)
    return [
        {"name": "logs: record one tick (all topics, H.264, zstd)", "median_ms": _windows(per_tick),
         "target_ms": 3.0, "frames": ticks},
        {"name": f"logs: mission with logging, per simulated s ({result.mission_time_s / wall:.1f}x real time)",
         "median_ms": wall / result.mission_time_s * 1e3, "target_ms": 200.0, "frames": ticks},
        {"name": f"logs: replay one tick ({report.ticks / replay:.0f} ticks/s)",
         "median_ms": replay / report.ticks * 1e3, "target_ms": 1.0, "frames": report.ticks},   # issue 32: >= 1000 ticks/s
    ]


if __name__ == "__main__":
    for row in run():
        print(row)
