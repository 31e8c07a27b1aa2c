"""The object search's plan before flight and its coverage after: every area's coverage
plan from the platform's camera (the rows, their length against the lower bound, the
flights one battery allows), the mission time they need (the default time limit of a
search that plans coverage), `cosearch plan`'s picture, and the run folder's coverage
map (the floor seen and unseen, on the plan of the building)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from behaviours.context import MapArea
from behaviours.coverage import battery_flights, best_plan, flight_seconds, route_order
from control.coverage import CoveragePlan, Footprint
from perception.coverage import SeenGrid
from robots.profiles import PlatformProfile
from robots.sim.world import World
from mission.plots import plan_figure, save_figure
from robots.sim.floorplan import build_floor

# The CoBot's route between two stops along the corridors is longer than the straight
# line; fitted to the bundled building (corridor length / straight distance, 1.0-1.25).
ROUTE_FACTOR = 1.3
# Margin on the planned mission time (a pad search, a retried centring, a drift re-flight).
TIME_MARGIN = 1.5


@dataclass(frozen=True)
class AreaPlan:
    """One area's plan: where the CoBot stops, the rows, the flights a battery allows."""
    area: str
    stop: str
    plan: CoveragePlan
    flights: int
    flight_s: float                 # all its flights' planned seconds

    def to_dict(self) -> dict:
        p = self.plan
        return {"area": self.area, "stop": self.stop, "rows": len(p.rows), "free_m2": round(p.free_area_m2, 3),
                "sweep_width_m": round(p.sweep_width_m, 3), "search_m": round(p.search_length_m, 2),
                "flight_m": round(p.length_m, 2), "lower_bound_m": round(p.lower_bound_m, 2),
                "ratio": round(p.search_length_m / p.lower_bound_m, 3), "flights": self.flights,
                "flight_s": round(self.flight_s, 1)}


def footprint_of(profile: PlatformProfile, altitude_m: float, object_size_m: float) -> Footprint:
    cam = profile.camera
    return Footprint.of_camera(cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy, altitude_m, object_size_m)


def area_plans(areas: dict[str, MapArea], profile: PlatformProfile, speed_mps: float, *, altitude_m: float = 1.0,
               overlap: float = 0.1, object_size_m: float = 0.2, reserve_pct: float = 20.0) -> list[AreaPlan]:
    """Every area's plan as PlanCoverage would make it before the first flight."""
    footprint = footprint_of(profile, altitude_m, object_size_m)
    out = []
    for area in areas.values():
        stop, plan = best_plan(area, footprint, overlap)
        flights = battery_flights(plan, plan.rows, profile.battery.flight_time_s, reserve_pct, speed_mps)
        seconds = sum(flight_seconds(plan.stop, f, speed_mps) for f in flights)
        out.append(AreaPlan(area.name, stop, plan, len(flights), seconds))
    return out


def planned_search_s(world: World, plans: list[AreaPlan], areas: dict[str, MapArea],
                     profile: PlatformProfile, reserve_pct: float) -> float:
    """Mission seconds the search of every area needs: the CoBot's drives (straight
    distance x ROUTE_FACTOR at its speed), every flight, a charge whenever the flights use
    up a battery; times TIME_MARGIN."""
    start = world.places[world.cobot.start]
    order = route_order(list(areas.values()), (start.x, start.y))
    by_name = {p.area: p for p in plans}
    here, drive_m, flight_s = (start.x, start.y), 0.0, 0.0
    for area in order:
        stop = by_name[area.name].plan.stop
        drive_m += math.dist(here, stop)
        here = stop
        flight_s += by_name[area.name].flight_s
    battery = profile.battery
    charges = 0
    if battery.flight_time_s:
        usable_pct = 95.0 - reserve_pct
        charges = int(100.0 * flight_s / battery.flight_time_s // max(usable_pct, 1.0))
    charge_s = charges * (usable_pct / battery.charge_rate_pct_per_s if battery.charge_rate_pct_per_s else 0.0)
    drive_s = ROUTE_FACTOR * drive_m / world.cobot.speed_mps * (1 + charges)
    return TIME_MARGIN * (drive_s + flight_s + charge_s)


def plan_picture(world: World, plans: list[AreaPlan], out: Path, floor=None) -> Path:
    """The plan drawn on the building: each area's rows, the stop, the figures."""
    fig, ax = plan_figure(world, floor if floor is not None else _floor(world), f"{world.name}: coverage plan")
    for p in plans:
        path = np.asarray(p.plan.path)
        ax.plot(path[:, 0], path[:, 1], color="#e8590c", lw=1.3, zorder=5)
        for row in p.plan.rows:
            strip = np.asarray(row.strip + (row.strip[0],))
            ax.fill(strip[:, 0], strip[:, 1], color="#ffa94d", alpha=0.18, lw=0, zorder=4)
        corners = np.asarray([xy for row in p.plan.rows for xy in row.strip]) if p.plan.rows else \
            np.asarray([p.plan.stop])
        ax.annotate(f"{len(p.plan.rows)} rows, {p.plan.search_length_m:.1f} m\n"
                    f"{p.plan.search_length_m / p.plan.lower_bound_m:.2f}x bound, {p.flight_s:.0f} s",
                    (corners[:, 0].min(), corners[:, 1].max()), xytext=(3, -34), textcoords="offset points",
                    fontsize=7, color="#a33a00", zorder=7,
                    bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.75))
    return save_figure(fig, out)


def coverage_picture(world: World, estimate: dict[str, SeenGrid], truth: dict[str, SeenGrid] | None,
                     out: Path, path_xy: np.ndarray | None = None, found: tuple[float, float] | None = None,
                     floor=None) -> Path:
    """The floor seen (green) and unseen (red) in every area, from the truth where there is
    one (simulation) else the drone's estimate; the drone's path on top."""
    grids = truth if truth else estimate
    fig, ax = plan_figure(world, floor if floor is not None else _floor(world),
                          f"{world.name}: floor seen" + (" (true footprints)" if truth else " (drone's estimate)"))
    for name, grid in grids.items():
        rgba = np.zeros(grid.free.shape + (4,))
        seen = grid.free & grid.seen
        unseen = grid.free & ~grid.seen
        rgba[seen] = (0.17, 0.62, 0.29, 0.45)
        rgba[unseen] = (0.85, 0.15, 0.15, 0.6)
        h, w = grid.free.shape
        x0, y0 = grid.origin
        ax.imshow(rgba, extent=(x0, x0 + w * grid.cell_m, y0, y0 + h * grid.cell_m), origin="lower",
                  interpolation="nearest", zorder=4)
        pct = 100.0 * grid.fraction()
        est = 100.0 * estimate[name].fraction() if name in estimate else pct
        ax.annotate(f"{pct:.1f} % seen" + (f" (estimate {est:.1f} %)" if truth else ""),
                    (x0, y0), xytext=(2, 3), textcoords="offset points", fontsize=7, color="#0b3d1a", zorder=7,
                    bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.7))
    if path_xy is not None and len(path_xy):
        ax.plot(path_xy[:, 0], path_xy[:, 1], color="#1c7ed6", lw=0.8, alpha=0.8, zorder=5)
    if found is not None:
        ax.plot(*found, "x", color="black", ms=10, mew=2, zorder=8)
    return save_figure(fig, out)


def _floor(world: World):
    return build_floor(world)
