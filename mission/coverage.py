"""The runner's coverage accounting: every level-flight frame's footprint goes on the
area grids, placed by the drone's own estimate (map anchor + odometry: what the search
may act on) and, in simulation, by the truth (the camera's real pose and attitude: what
the evaluation trusts). At the end, one row per area for result.json and the reason an
area was left short of the target."""

from __future__ import annotations

from dataclasses import dataclass

from behaviours.context import MissionContext
from perception.coverage import SeenGrid
from robots.interfaces import FlightState, Observation

# Below this the camera sees too little floor to count (the climb off the deck, landing).
MIN_SEEN_ALTITUDE_M = 0.4


@dataclass(frozen=True)
class AreaCoverage:
    """One area's coverage at the end of a mission (result.json's `coverage`)."""

    area: str
    seen_pct: float                 # on the drone's own estimate
    truth_pct: float | None         # from the true footprints (simulation)
    free_m2: float
    flights: int                    # visits that took off
    searched: bool                  # seen_pct reached the target
    short_because: str | None       # why not: target found | battery | time limit | not visited | no flight | drift

    def to_dict(self) -> dict:
        return {"area": self.area, "seen_pct": round(self.seen_pct, 2),
                "truth_pct": None if self.truth_pct is None else round(self.truth_pct, 2),
                "free_m2": round(self.free_m2, 3), "flights": self.flights, "searched": self.searched,
                "short_because": self.short_because}


class CoverageWatch:
    """Marks the floor seen each tick (MissionContext.coverage for the estimate, its own
    grids for the truth) and reports per area."""

    def __init__(self, context: MissionContext) -> None:
        self.context = context
        context.start_coverage()
        self.truth: dict[str, SeenGrid] = {name: SeenGrid.over(a.polygon, a.keep_outs)
                                           for name, a in context.map_areas.items()}
        self._truth_seen = False

    def tick(self, obs: Observation, footprint_truth) -> None:
        """One tick: `footprint_truth` is the (4, 2) true floor quad in simulation, or None."""
        if not self.context.coverage:
            return
        nav = obs.navdata
        if nav.state != FlightState.FLYING or nav.altitude_m < MIN_SEEN_ALTITUDE_M:
            return
        self.context.mark_seen(nav.altitude_m)
        if footprint_truth is not None:
            self._truth_seen = True
            for grid in self.truth.values():
                grid.mark(footprint_truth)

    def report(self, time_low: bool, simulated: bool) -> list[AreaCoverage]:
        context = self.context
        target = context.coverage_target_pct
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
            rows.append(AreaCoverage(name, seen, truth, grid.free_cells * grid.cell_m ** 2, flights,
                                     seen >= target, why))
        return rows
