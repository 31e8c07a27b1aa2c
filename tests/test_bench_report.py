"""`make bench` writes the docs' benchmark table (docs/results/benchmarks.md) from one run:
a small version here (the StateChart benchmark alone) so the generator cannot rot."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from bench.report import markdown_table, met, target_text

ROOT = Path(__file__).resolve().parent.parent


def test_python_m_bench_writes_the_markdown_table(tmp_path):
    out = tmp_path / "results" / "benchmarks.md"
    done = subprocess.run([sys.executable, "-m", "bench", "--only", "bench_chart", "--markdown", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    lines = out.read_text().splitlines()
    assert lines[0].startswith(f"<!-- written by: python -m bench --only bench_chart --markdown {out}, at git ")
    assert lines[2] == "| benchmark | median | p95 | target | met | frames |"
    rows = [line.split(" | ") for line in lines[4:]]
    assert [r[0] for r in rows] == ["| chart: StateChart node on top of its activity", "| chart: the activity alone (Sleep)"]
    assert rows[0][3] == "<= 0.050 ms" and rows[0][4] in ("yes", "NO") and rows[0][5] == "3000 |"
    # the printed table has the same rows
    assert "chart: StateChart node on top of its activity" in done.stdout


def test_targets_are_met_or_not_as_their_direction_says():
    at_most = {"name": "a", "median_ms": 1.2, "target_ms": 1.0, "frames": 1}
    at_least = {**at_most, "at_least": True}
    assert met(at_most) == "NO" and met(at_least) == "yes"
    assert target_text({**at_most, "unit": "x"}) == "<= 1.00x" and target_text(at_least) == ">= 1.000 ms"
    assert met({**at_most, "target_ms": None}) == ""
    table = markdown_table([at_most, {"name": "r | s", "median_ms": 12.5, "target_ms": 10.0, "frames": 3,
                                      "unit": "%"}], command="cmd")
    assert "| a | 1.200 ms | - | <= 1.000 ms | NO | 1 |" in table
    assert "| r / s | 12.5 % | - | <= 10.0 % | NO | 3 |" in table
