"""`python -m bench` (`make bench`): run every bench/bench_*.py module's `run()` and print
one table. Each row: name, median, p95 (where the benchmark measures one), target, frames,
and whether the target is met."""

from __future__ import annotations

import importlib
import pkgutil
import sys
from pathlib import Path

import cv2


def main() -> int:
    cv2.setNumThreads(1)   # targets are for one core
    rows = []
    folder = Path(__file__).parent
    for info in sorted(pkgutil.iter_modules([str(folder)]), key=lambda m: m.name):
        if not info.name.startswith("bench_"):
            continue
        module = importlib.import_module(f"bench.{info.name}")
        print(f"running {info.name} ...", file=sys.stderr, flush=True)
        rows.extend(module.run())
    name_w = max(len(r["name"]) for r in rows)
    print(f"{'benchmark':<{name_w}}  {'median':>10}  {'p95':>10}  {'target':>10}  {'frames':>6}  ok")
    for r in rows:
        unit = r.get("unit", "ms")
        target = f"{r['target_ms']:.2f} {unit}" if r.get("target_ms") is not None else "-"
        ok = "" if r.get("target_ms") is None else ("yes" if r["median_ms"] <= r["target_ms"] else "NO")
        p95 = f"{r['p95_ms']:>7.3f} {unit}" if r.get("p95_ms") is not None else "-"
        print(f"{r['name']:<{name_w}}  {r['median_ms']:>7.3f} {unit}  {p95:>10}  {target:>10}  {r['frames']:>6}  {ok}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
