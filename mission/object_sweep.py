"""What `cosearch sweep --task object-search` measures beyond a plain sweep: for every
trial the area the target was found in against the area it lies in, the map error, the
areas visited and the landings; the task's success rule; and its summary.

Success: with the target in a search area, the mission succeeded, located it in that
area, and every flight ended on the CoBot. With the target in no area, the mission ended
not found after searching every area once, every flight ending on the CoBot. An area
searched twice is allowed only after a charge (counted in `repeats_after_charge`)."""

from __future__ import annotations

from dataclasses import dataclass, field

TASK = "object-search"
TIME_LIMIT_S = 1200.0      # the bundled building's five rooms, a charge, the drives (the plan asks ~1010 s)
FIELDS = ("found_in", "true_area", "map_error_m", "time_to_find_s", "areas_visited", "area_visits",
          "charges", "landings", "landings_on_cobot", "areas_total", "target_x", "target_y",
          "areas_short", "searched_truth_min_pct", "searched_path_ratio_max")


@dataclass
class LandingWatch:
    """A runner observer counting the simulator's landings (one per flight) and where
    they ended."""

    sim: object
    surfaces: list[str] = field(default_factory=list)
    _flying: bool = False

    def __call__(self, tick) -> None:
        landing = self.sim.landing
        if landing is None:
            self._flying = True
        elif self._flying:
            self._flying = False
            self.surfaces.append(landing.surface)


def trial_fields(result, watch: LandingWatch, areas_total: int) -> dict:
    """The object-search columns of one trial's row."""
    visits = result.areas
    names = [v["area"] for v in visits]
    return {"found_in": result.found_in, "true_area": result.target_true_area,
            "map_error_m": result.target_map_error_m, "time_to_find_s": result.target_located_s,
            "areas_visited": len(set(names)), "area_visits": len(names),
            "charges": sum(1 for v in visits if v["charge_s"] > 0), "landings": len(watch.surfaces),
            "landings_on_cobot": sum(1 for s in watch.surfaces if s == "cobot"), "areas_total": areas_total,
            "target_x": result.target_true_m[0] if result.target_true_m else None,
            "target_y": result.target_true_m[1] if result.target_true_m else None,
            # The coverage report: areas left short of the target and why, and the lowest true
            # coverage of an area the drone's estimate called searched (is the estimate honest?).
            "areas_short": ";".join(f"{c['area']}:{c['short_because']}" for c in result.coverage
                                    if not c["searched"] and c["short_because"] != "not visited (target found)"),
            "searched_truth_min_pct": min((c["truth_pct"] for c in result.coverage
                                           if c["searched"] and c["truth_pct"] is not None), default=None),
            # The whole path flown over an area searched to the end (out, rows, home, the pad
            # search) against its lower bound, the worst area of the trial.
            "searched_path_ratio_max": max((c["flown_m"] / c["bound_m"] for c in result.coverage
                                            if c["searched"] and c["flown_m"] and c["bound_m"] > 0), default=None)}


def repeats_without_charge(visits: list[dict]) -> int:
    """Areas searched again although no charge came between the two visits."""
    count = 0
    for i, visit in enumerate(visits):
        earlier = [j for j in range(i) if visits[j]["area"] == visit["area"]]
        if earlier and not any(visits[j]["charge_s"] > 0 or visits[j]["outcome"] == "interrupted"
                               for j in range(earlier[-1], i + 1)):
            count += 1
    return count


def trial_success(result, row: dict) -> bool:
    all_on_cobot = row["landings"] > 0 and row["landings_on_cobot"] == row["landings"]
    if repeats_without_charge(result.areas):
        return False
    if row["true_area"] is not None:
        return result.status == "succeeded" and row["found_in"] == row["true_area"] and all_on_cobot
    # Not found is an answer only once every area's floor was seen (else `incomplete`).
    return (result.status == "not_found" and all_on_cobot and row["areas_visited"] == row["areas_total"])


def summarise(rows: list[dict], stats) -> dict:
    """The task's own summary over the finished trials (`stats` is mission.sweep.stats)."""
    found = [r for r in rows if r["found_in"] is not None]
    right = [r for r in found if r["found_in"] == r["true_area"]]
    return {"found_in_right_area": len(right), "found_in_wrong_area": len(found) - len(right),
            "not_found": sum(1 for r in rows if r["found_in"] is None),
            "areas_visited": stats([r["areas_visited"] for r in rows]),
            "area_visits": stats([r["area_visits"] for r in rows]),
            "time_to_find_s": stats([r["time_to_find_s"] for r in right]),
            "map_error_m": stats([r["map_error_m"] for r in right]),
            "charges": sum(r["charges"] for r in rows),
            "misses_explained": sum(1 for r in rows if r["true_area"] is not None and r["found_in"] != r["true_area"]
                                    and r.get("areas_short")),
            "searched_truth_min_pct": stats([r["searched_truth_min_pct"] for r in rows
                                             if r.get("searched_truth_min_pct") is not None]),
            "searched_path_ratio_max": stats([r["searched_path_ratio_max"] for r in rows
                                              if r.get("searched_path_ratio_max") is not None]),
            "flights_landed_on_cobot": f"{sum(r['landings_on_cobot'] for r in rows)}/{sum(r['landings'] for r in rows)}"}


def summary_lines(s: dict, trials: int) -> list[str]:
    e, t, a = s["map_error_m"], s["time_to_find_s"], s["areas_visited"]
    lines = [f"  found in the area  {s['found_in_right_area']}/{trials} (wrong area {s['found_in_wrong_area']}, "
             f"not found {s['not_found']})",
             f"  areas visited      mean {a['mean']:.2f}, visits mean {s['area_visits']['mean']:.2f}, "
             f"charges {s['charges']}, flights ending on the CoBot {s['flights_landed_on_cobot']}"
             if a["n"] else "  areas visited      -"]
    lines.append(f"  time to find       median {t['median']:.1f} s  p95 {t['p95']:.1f} s" if t["n"]
                 else "  time to find       -")
    c = s.get("searched_truth_min_pct", {"n": 0})
    lines.append(f"  coverage           areas called searched: true coverage min {c['min']:.1f} %, median of the "
                 f"per-trial minima {c['median']:.1f} %; misses explained by the report {s['misses_explained']}"
                 if c["n"] else "  coverage           -")
    p = s.get("searched_path_ratio_max", {"n": 0})
    lines.append(f"  path flown         over an area searched whole / its lower bound: median {p['median']:.2f}, "
                 f"p95 {p['p95']:.2f}, max {p['max']:.2f} (the worst area of each trial)" if p["n"]
                 else "  path flown         -")
    lines.append(f"  map error          median {e['median'] * 100:.1f} cm  p95 {e['p95'] * 100:.1f} cm  "
                 f"max {e['max'] * 100:.1f} cm" if e["n"] else "  map error          -")
    return lines
