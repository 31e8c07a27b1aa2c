"""The paper's clocks: the interval of a flight each of the paper's timings measures.

Paper metric (`paper_time_s` column, exact seconds; `paper_clock_s`, whole seconds as the
paper's log stamped them), the time comparable to the paper's section 6 table. Each task
exists twice: `paper-X` is the paper's protocol (its bundled `paper_*` tree, configs/
paper.yaml), `X` is cosearch's own method (its tree, the default config). The clocks:
- centre, paper-centre: from the first tick of centring (the marker in view after
  take-off) to centred, the first centring on the target ("time taken to reach the
  center of marker", 6.1);
- forward, paper-forward: from the start of the forward leg (TakeOff succeeded) to
  centred over the target (within 50 px, 6.2);
- forward-return, paper-forward-return: from the start of the forward leg to the Land
  command over home (the firmware's blind descent that follows is in mission_time_s).
  The times are the milestones the leaves keep (behaviours.context.Milestones, in
  MissionResult), not the wording of any log line;
- cobot or a tree file: not defined (empty).
The paper's log stamps whole seconds ("due to the precision of timestamp being 1ms [sic:
1 s], it is possible that 0.9ms is considered as 0ms", 6.1), so paper_clock_s =
floor(phase + stop) - floor(phase + start), with phase in [0, 1) drawn from the trial's
seed (where in its second the paper's clock stood is unknown).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["paper_interval", "paper_time", "paper_clock"]


def paper_interval(task: str, result) -> tuple[float, float] | None:
    """(start, stop) mission seconds of the paper's clock for this task (module docstring),
    from the milestones the leaves keep (MissionResult.took_off_s, centrings,
    land_commanded_s)."""
    if result.status != "succeeded":
        return None
    experiment = task.removeprefix("paper-")
    target = result.centrings.get("target", [])
    if experiment == "centre":
        return tuple(target[0]) if target else None
    if result.took_off_s is None:
        return None
    if experiment == "forward" and target:
        return result.took_off_s, target[0][1]
    if experiment == "forward-return" and result.land_commanded_s is not None and result.landed:
        return result.took_off_s, result.land_commanded_s
    return None


def paper_time(task: str, result) -> float | None:
    """The time comparable to the paper's number for this task, exact seconds."""
    interval = paper_interval(task, result)
    return None if interval is None else interval[1] - interval[0]


def paper_clock(task: str, result, seed: int) -> int | None:
    """The same time as the paper's whole-second log stamps would show it."""
    interval = paper_interval(task, result)
    if interval is None:
        return None
    phase = float(np.random.default_rng([seed, 0x1c1c]).random())
    return math.floor(phase + interval[1]) - math.floor(phase + interval[0])
