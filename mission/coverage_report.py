"""The object search's coverage table for the docs, from sweep folders:
`python -m mission.coverage_report runs/sweep-a runs/sweep-b ...` prints one Markdown row
per sweep (its summary.json and trials.jsonl): trials, found in the right area, the misses
and what the coverage report said of each, map error, time to find, flights ending on the
CoBot, the lowest true coverage of an area the drone called searched, and the path flown
over an area searched whole against its lower bound."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values, float), q))


def found_figures(rows: list[dict]) -> dict:
    """Of an object search's trials: those with a target placed, those that found it in the
    area it lies in (`right`) and those that did not (`misses`), and over the right ones
    the map errors (cm) and times to find (s)."""
    placed = [r for r in rows if r.get("true_area")]
    right = [r for r in placed if r.get("found_in") == r["true_area"]]
    return {"placed": placed, "right": right,
            "misses": [r for r in placed if r.get("found_in") != r["true_area"]],
            "map_error_cm": [r["map_error_m"] * 100 for r in right if r.get("map_error_m") is not None],
            "time_to_find_s": [r["time_to_find_s"] for r in right if r.get("time_to_find_s") is not None]}


def row(folder: Path) -> str:
    summary = json.loads((folder / "summary.json").read_text())
    rows = [json.loads(line) for line in (folder / "trials.jsonl").read_text().splitlines() if line]
    o = summary.get("object_search", {})
    found = found_figures(rows)
    placed, right, misses = found["placed"], found["right"], found["misses"]
    why = "; ".join(f"seed {r['seed']}: {r['status']}, {r.get('areas_short') or 'no area short'}" for r in misses)
    err, find = found["map_error_cm"], found["time_to_find_s"]
    truth = [r["searched_truth_min_pct"] for r in rows if r.get("searched_truth_min_pct") is not None]
    ratio = [r["searched_path_ratio_max"] for r in rows if r.get("searched_path_ratio_max") is not None]
    task = summary["task"].replace(str(Path.cwd()) + "/", "")
    world = summary["world"]
    cells = [
        f"`{task}` in {world}, seed {summary['sweep_seed']}",
        str(len(rows)),
        f"**{len(right)}/{len(placed)}**" + (f" ({len(misses)} missed: {why})" if misses else ""),
        f"{np.median(err):.1f} / {_pct(err, 95):.1f} / {max(err):.1f}" if err else "-",
        f"{np.median(find):.0f} / {_pct(find, 95):.0f}" if find else "-",
        o.get("flights_landed_on_cobot", "-"),
        f"{min(truth):.2f} %" if truth else "-",
        f"{np.median(ratio):.2f} / {_pct(ratio, 95):.2f}" if ratio else "-",
    ]
    return "| " + " | ".join(cells) + " |"


HEAD = ("| sweep | trials | found in the right area | map error median / p95 / max (cm) | time to find median / "
        "p95 (s) | flights ending on the CoBot | lowest true coverage of an area called searched | path flown "
        "over an area searched whole / lower bound, median / p95 |\n|---|---|---|---|---|---|---|---|")


def main(argv: list[str] | None = None) -> int:
    folders = [Path(a) for a in (sys.argv[1:] if argv is None else argv)]
    if not folders:
        print("usage: python -m mission.coverage_report SWEEP_FOLDER...", file=sys.stderr)
        return 2
    print(HEAD)
    for folder in folders:
        print(row(folder))
    return 0


if __name__ == "__main__":
    sys.exit(main())
