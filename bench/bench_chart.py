"""What a StateChart node costs a tick on top of what its states run: the same activity
(BT.CPP's Sleep, RUNNING for the whole run) ticked alone and as a one-state chart's
activity, on the mission clock, CPU time per tick. Target: <= 0.05 ms a tick (issue 27)."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from behaviours.base import reset_blackboard
from mission.missions import mission_registry
from mission.statechart_node import StateChart

TICKS = 3000
TARGET_MS = 0.05
CHART = '''<scxml xmlns="http://www.w3.org/2005/07/scxml" version="1.0" initial="wait">
  <state id="wait">
    <invoke type="cosearch" id="wait" src="node:Sleep"><param name="msec" expr="100000000"/></invoke>
    <transition event="done.invoke.wait" target="end"/>
    <transition event="battery.low" target="end"/>
    <transition event="marker.target.seen" target="end"/>
  </state>
  <final id="end"/>
</scxml>
'''


class _Context:
    def __init__(self) -> None:
        self.charts: dict = {}


def _per_tick_ms(node, now: list[int]) -> np.ndarray:
    times = np.empty(TICKS)
    for i in range(TICKS):
        t0 = time.process_time()
        node.tick_once()
        times[i] = time.process_time() - t0
        now[0] += 33_333_333
    return times * 1e3


def run() -> list[dict]:
    registry = mission_registry()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "wait.scxml"
        path.write_text(CHART)
        reset_blackboard()
        now = [0]
        alone = registry.get("Sleep").build("wait", [], {"msec": 100000000})
        alone.setup(now_ns=lambda: now[0])
        bare = _per_tick_ms(alone, now)
        reset_blackboard()
        chart = StateChart(name="wait", src=str(path))
        chart.load(registry)
        chart.setup(context=_Context(), now_ns=lambda: now[0])
        charted = _per_tick_ms(chart, now)
    # Medians of the two runs, and their difference: the node's own cost a tick.
    extra = float(np.median(charted) - np.median(bare))
    return [{"name": "chart: StateChart node on top of its activity", "median_ms": extra, "p95_ms": None,
             "target_ms": TARGET_MS, "frames": TICKS},
            {"name": "chart:   the activity alone (Sleep)", "median_ms": float(np.median(bare)),
             "p95_ms": float(np.percentile(bare, 95)), "frames": TICKS}]
