"""The runner's coverage accounting: every level-flight frame's footprint goes on the
area grids, placed by the drone's own estimate (map anchor + odometry: what the search
may act on) and, in simulation, by the truth (the camera's real pose and attitude: what
the evaluation trusts). At the end, one row per area for result.json and the reason an
area was left short of the target."""

from __future__ import annotations

import math
from dataclasses import dataclass

from behaviours.context import MissionContext
from perception.coverage import SeenGrid
from robots.interfaces import FlightState, Observation

# Below this the camera sees too little floor to count (the climb off the deck, landing).
MIN_SEEN_ALTITUDE_M = 0.4
# The path flown is measured between points this far apart (a tenth of the row spacing).
PATH_STEP_M = 0.05


@dataclass(frozen=True)
class AreaCoverage:
    """One area's coverage at the end of a mission (result.json's `coverage`)."""

    area: str
    seen_pct: float                 # on the drone's own estimate
    truth_pct: float | None         # from the true footprints (simulation)
    free_m2: float
    flights: int                    # visits that took off
    flown_m: float | None           # the drone's true path in the air over the area's visits (simulation)
    bound_m: float                  # free area / sweep width: the shortest path any coverage could fly
    searched: bool                  # seen_pct reached the target
    short_because: str | None       # why not: target found | battery | time limit | not visited | no flight | drift

    def to_dict(self) -> dict:
        return {"area": self.area, "seen_pct": round(self.seen_pct, 2),
                "truth_pct": None if self.truth_pct is None else round(self.truth_pct, 2),
                "free_m2": round(self.free_m2, 3), "flights": self.flights,
                "flown_m": None if self.flown_m is None else round(self.flown_m, 2), "bound_m": round(self.bound_m, 2),
                "searched": self.searched,
                "short_because": self.short_because}


class CoverageWatch:
    """Marks the floor seen each tick (MissionContext.coverage for the estimate, its own
    grids for the truth) and reports per area."""

    def __init__(self, context: MissionContext) -> None:
        self.context = context
        context.start_coverage()
        self.truth: dict[str, SeenGrid] = {name: SeenGrid.over(a.polygon, a.keep_outs)
                                           for name, a in context.map_areas.items()}
        self.flown: dict[str, float] = {}
        self._last_xy: tuple[float, float] | None = None

    def tick(self, obs: Observation, footprint_truth, truth_xy: tuple[float, float] | None = None) -> None:
        """One tick: `footprint_truth` is the (4, 2) true floor quad in simulation, or None;
        `truth_xy` the drone's true position (for the path flown per area)."""
        if not self.context.coverage:
            return
        nav = obs.navdata
        visit = self.context.visit
        airborne = nav.state != FlightState.LANDED
        if truth_xy is not None and visit is not None and airborne:
            # The path between points PATH_STEP_M apart: a sum over every tick would count
            # the hover's centimetre jitter thirty times a second as distance flown.
            if self._last_xy is None:
                self._last_xy = truth_xy
            elif math.dist(truth_xy, self._last_xy) >= PATH_STEP_M:
                self.flown[visit.area] = self.flown.get(visit.area, 0.0) + math.dist(truth_xy, self._last_xy)
                self._last_xy = truth_xy
        else:
            self._last_xy = None
        if nav.state != FlightState.FLYING or nav.altitude_m < MIN_SEEN_ALTITUDE_M:
            return
        self.context.mark_seen(nav.altitude_m)
        if footprint_truth is not None:
            for grid in self.truth.values():
                grid.mark(footprint_truth)

    def report(self, time_low: bool, simulated: bool) -> list[AreaCoverage]:
        context = self.context
        target = context.coverage_target_pct
        sweep = context.footprint(context.search_altitude_m).width_m
        rows = []
        found = any(v.outcome == "found" for v in context.area_visits)
        for name, grid in context.coverage.items():
            seen = 100.0 * grid.fraction()
            visits = [v for v in context.area_visits if v.area == name]
            flights = sum(1 for v in visits if v.took_off_ns is not None)
            truth = 100.0 * self.truth[name].fraction() if simulated else None
            why = None
            if seen < target:
                cut = [v.cut_short_by for v in visits if v.cut_short_by]
                if any(v.outcome == "found" for v in visits):
                    why = "target found"
                elif not visits:
                    why = "not visited" + (" (target found)" if found else " (time limit)" if time_low else "")
                elif cut:
                    why = cut[-1]
                elif flights == 0:
                    why = "no flight"
                else:
                    why = "drift"          # flown, and the estimate still shows gaps
            free_m2 = grid.free_cells * grid.cell_m ** 2
            rows.append(AreaCoverage(name, seen, truth, free_m2, flights,
                                     self.flown.get(name, 0.0) if simulated else None, free_m2 / sweep,
                                     seen >= target, why))
        return rows
