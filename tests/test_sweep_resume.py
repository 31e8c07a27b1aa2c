"""Sweeps resume: a folder of the same sweep is continued (finished trials kept, never re-run
or rewritten; a larger --trials extends it, saying so in one line), one of another sweep is
refused unless --fresh, kept logs do not collide, and SIGTERM stops the sweep and its
workers with the finished rows kept."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import psutil
import pytest

from mission.sweep import SweepError, SweepSpec, csv_fields, read_rows, run_sweep


def _data_lines(path) -> list[str]:
    return path.read_text().splitlines()[1:]


def test_a_sweep_continues_where_it_stopped_and_extends(tmp_path):
    said: list[str] = []
    first = run_sweep(SweepSpec("centre", trials=2, seed=1, keep_logs="all"), tmp_path, jobs=1)
    assert [r["trial"] for r in first.rows] == [0, 1]
    before = _data_lines(tmp_path / "trials.csv")
    ran: list[int] = []
    more = run_sweep(SweepSpec("centre", trials=3, seed=1, keep_logs="all"), tmp_path, jobs=1,
                     on_trial=lambda row, done, total: ran.append(row["trial"]), say=said.append)
    assert ran == [2]                                      # only the new trial flew
    assert said == [f"resuming the sweep in {tmp_path}: 2 of 3 trials already done"]
    assert _data_lines(tmp_path / "trials.csv")[:2] == before   # the finished rows, byte for byte
    assert [r["trial"] for r in read_rows(tmp_path / "trials.csv")] == ["0", "1", "2"]
    # Rewritten from trials.jsonl, appended and rewritten again: one header, the task's columns.
    assert (tmp_path / "trials.csv").read_text().splitlines()[0] == ",".join(csv_fields("centre"))
    assert more.summary["trials_done"] == 3
    assert len(list((tmp_path / "logs").glob("seed-*.mcap"))) == 3
    # The same rows as one sweep of three from scratch.
    whole = run_sweep(SweepSpec("centre", trials=3, seed=1, keep_logs="none"), tmp_path / "whole", jobs=1)
    keys = ("trial", "seed", "status", "mission_time_s")
    assert [{k: r[k] for k in keys} for r in whole.rows] == [{k: r[k] for k in keys} for r in more.rows]
    ran.clear()
    again = run_sweep(SweepSpec("centre", trials=3, seed=1, keep_logs="all"), tmp_path, jobs=1,
                      on_trial=lambda row, done, total: ran.append(row["trial"]))
    assert ran == [] and again.summary["trials_done"] == 3


def test_a_folder_of_another_sweep_is_refused_and_fresh_starts_over(tmp_path):
    run_sweep(SweepSpec("centre", trials=1, seed=1, keep_logs="none"), tmp_path, jobs=1)
    with pytest.raises(SweepError, match=r"holds a sweep of another spec \(seed 1 there, 2 here\); give --fresh"):
        run_sweep(SweepSpec("centre", trials=1, seed=2, keep_logs="none"), tmp_path, jobs=1)
    ran: list[int] = []
    fresh = run_sweep(SweepSpec("centre", trials=1, seed=2, keep_logs="none"), tmp_path, jobs=1, fresh=True,
                      on_trial=lambda row, done, total: ran.append(row["trial"]))
    assert ran == [0] and len(fresh.rows) == 1 and len(read_rows(tmp_path / "trials.csv")) == 1
    state = json.loads((tmp_path / "sweep.json").read_text())
    assert state["spec"]["seed"] == 2


def test_a_folder_of_an_older_sweep_without_its_state_is_refused(tmp_path):
    (tmp_path / "trials.csv").write_text("trial,seed\n0,1\n")
    with pytest.raises(SweepError, match="no sweep.json, so it cannot be resumed; give --fresh"):
        run_sweep(SweepSpec("centre", trials=1, seed=1, keep_logs="none"), tmp_path, jobs=1)
    assert (tmp_path / "trials.csv").read_text() == "trial,seed\n0,1\n"     # nothing destroyed


def test_sigterm_stops_the_sweep_and_its_workers_keeping_the_finished_rows(tmp_path):
    out = tmp_path / "sweep"
    proc = subprocess.Popen([sys.executable, "-m", "mission.cli", "sweep", "--task", "centre", "--trials", "40",
                             "--jobs", "2", "--keep-logs", "none", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    rows = out / "trials.jsonl"
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and not (rows.exists() and rows.read_text().count("\n") >= 1):
        time.sleep(0.2)
    workers = psutil.Process(proc.pid).children(recursive=True)
    assert workers, "the sweep started no workers"
    proc.send_signal(signal.SIGTERM)
    _out, err = proc.communicate(timeout=120)
    assert proc.returncode == 143 and "interrupted after" in err and "Traceback" not in err   # 128 + SIGTERM
    gone, alive = psutil.wait_procs(workers, timeout=10)
    assert not alive, f"workers left running: {[p.pid for p in alive]}"
    done = [json.loads(line) for line in rows.read_text().splitlines()]
    assert 1 <= len(done) < 40
    assert len(read_rows(out / "trials.csv")) == len(done)
