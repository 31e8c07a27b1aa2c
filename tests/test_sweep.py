"""`cosearch sweep`: seeded Monte Carlo trials, their files, and the argument errors."""

from __future__ import annotations

import json
import statistics

import pytest

from mission.sweep import SweepSpec, read_rows, run_sweep, stats, trial_seeds
from mission.cli import main as cosearch


def main(argv: list[str]) -> int:
    return cosearch(["sweep", *argv])

WALL_COLUMNS = {"wall_time_s", "real_time_factor"}


@pytest.fixture(scope="module")
def centre_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "centre"
    code = main(["--task", "centre", "--trials", "4", "--seed", "7", "--jobs", "2", "--out", str(out)])
    return code, out


def test_sweep_writes_rows_summary_and_plot(centre_sweep, capsys):
    code, out = centre_sweep
    assert code == 0
    rows = read_rows(out / "trials.csv")
    assert len(rows) == 4
    assert [int(r["trial"]) for r in rows] == [0, 1, 2, 3]
    assert [int(r["seed"]) for r in rows] == trial_seeds(7, 4)
    assert not WALL_COLUMNS & set(rows[0]), "wall-clock columns would make reruns differ"
    for key in ("seed", "success", "status", "reason", "target_seen_s", "mission_time_s", "landing_error_m",
                "path_length_m", "ticks"):
        assert key in rows[0]

    summary = json.loads((out / "summary.json").read_text())
    ok = [r for r in rows if r["success"] == "True"]
    assert summary["trials_done"] == 4
    assert summary["success_rate"] == pytest.approx(len(ok) / 4)
    times = [float(r["mission_time_s"]) for r in ok]
    assert summary["mission_time_s"]["n"] == len(ok)
    assert summary["mission_time_s"]["mean"] == pytest.approx(statistics.mean(times), abs=1e-5)
    assert summary["mission_time_s"]["median"] == pytest.approx(statistics.median(times), abs=1e-5)
    assert summary["mission_time_s"]["sd"] == pytest.approx(statistics.stdev(times), abs=1e-5)
    assert min(times) <= summary["mission_time_s"]["p95"] <= max(times)
    errors = [float(r["landing_error_m"]) for r in ok]
    assert summary["landing_error_m"]["median"] == pytest.approx(statistics.median(errors), abs=1e-5)
    # The centring time (the paper's metric for this experiment) is shorter than the mission.
    for r in ok:
        assert 0 < float(r["paper_time_s"]) < float(r["mission_time_s"])
    assert (out / "summary.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_each_worker_process_flies_several_trials_and_reports_its_memory(centre_sweep):
    """One process start per worker, not per trial: 4 trials on 2 jobs come from at most 2
    processes, and summary.json says how each worker's memory moved."""
    _, out = centre_sweep
    memory = json.loads((out / "summary.json").read_text())["worker_memory"]
    assert 1 <= memory["workers"] <= 2
    assert sum(memory["trials_per_worker"]) == 4
    for first, end in zip(memory["rss_mb_after_first_trial"], memory["rss_mb_at_end"]):
        assert first > 50 and end > 50      # a worker with the world painted and a mission flown
    # What a user reads it for: no worker leaks across its trials. 100-trial sweeps here
    # grew 14-23 MB a worker (one, over random buildings, 103 MB); two centre trials, a few.
    assert memory["growth_mb_max"] < 40, memory


def test_same_seed_gives_identical_rows(centre_sweep, tmp_path):
    _, first = centre_sweep
    again = tmp_path / "again"
    # One process instead of two: the rows depend on the seeds only.
    assert main(["--task", "centre", "--trials", "4", "--seed", "7", "--jobs", "1", "--out", str(again)]) == 0
    assert (again / "trials.csv").read_text() == (first / "trials.csv").read_text()


def test_dask_local_cluster_gives_the_process_pool_rows(centre_sweep, tmp_path, capsys):
    pytest.importorskip("distributed")
    _, first = centre_sweep
    on_dask = tmp_path / "dask"
    assert main(["--task", "centre", "--trials", "4", "--seed", "7", "--jobs", "2", "--executor", "dask",
                 "--out", str(on_dask)]) == 0
    assert "on Dask (LocalCluster)" in capsys.readouterr().out
    assert (on_dask / "trials.csv").read_text() == (first / "trials.csv").read_text()


def _opencv_threads(_: int) -> int:
    import cv2
    return cv2.getNumThreads()


def test_a_process_sweep_runs_opencv_on_one_thread_and_gives_the_caller_its_setting_back():
    """The workers are the sweep's parallelism; the caller's own OpenCV setting is its own."""
    import cv2

    from mission.sweep import trial_executor
    cv2.setNumThreads(2)
    try:
        with trial_executor("process", 2) as pool:
            assert list(pool.map(_opencv_threads, range(4))) == [1, 1, 1, 1]
        assert cv2.getNumThreads() == 2
    finally:
        cv2.setNumThreads(1)     # as tests/conftest.py leaves every test worker


def test_dask_scheduler_that_is_not_there_is_one_line(tmp_path, capsys):
    pytest.importorskip("distributed")
    code = main(["--task", "centre", "--trials", "1", "--scheduler", "tcp://127.0.0.1:9",
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert err.startswith("cosearch sweep: --scheduler tcp://127.0.0.1:9: cannot connect")


def test_trial_seeds_are_deterministic_and_prefix_stable():
    assert trial_seeds(0, 5) == trial_seeds(0, 5)
    assert trial_seeds(0, 20)[:5] == trial_seeds(0, 5)
    assert trial_seeds(0, 5) != trial_seeds(1, 5)
    assert len(set(trial_seeds(0, 1000))) == 1000
    assert all(0 <= s < 2**32 for s in trial_seeds(3, 50))


def test_interrupt_keeps_finished_rows(tmp_path):
    seen = []

    def stop_after_two(row, done, total):
        seen.append(row)
        if done == 2:
            raise KeyboardInterrupt

    result = run_sweep(SweepSpec("centre", trials=6, seed=1, keep_logs="none"), tmp_path, jobs=2,
                       on_trial=stop_after_two)
    assert result.interrupted
    rows = read_rows(tmp_path / "trials.csv")
    assert len(rows) == 2 == len(result.rows)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["interrupted"] and summary["trials_done"] == 2


def test_stats_of_nothing_and_one():
    assert stats([])["mean"] is None
    assert stats([None, 2.0]) == {"n": 1, "mean": 2.0, "sd": 0.0, "median": 2.0, "p95": 2.0, "min": 2.0,
                                  "max": 2.0}


@pytest.mark.parametrize("argv", [
    ["--task", "bogus"],
    ["--task", "missing.xml"],
    ["--trials", "0"],
    ["--trials", "many"],
    ["--seed", "-1"],
    ["--controller", "fast"],
    ["--keep-logs", "some"],
    ["--noise", "loud"],
    ["--config", "no/such.yaml", "--task", "centre"],
    ["--paper", "--task", "centre"],
    ["--executor", "spark"],
    ["--executor", "process", "--scheduler", "tcp://127.0.0.1:8786"],
])
def test_bad_arguments_exit_2_with_one_line(argv, tmp_path, capsys):
    capsys.readouterr()
    assert main([*argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("cosearch") and len(err.splitlines()) == 1, err
    assert not (tmp_path / "out").exists()


def _summary(task: str, successes: int = 3) -> dict:
    rows = [{"success": i < successes, "paper_time_s": 9.0 + i, "mission_time_s": 20.0 + i,
             "landing_error_m": 1.9 + 0.01 * i} for i in range(4)]
    ok = [r for r in rows if r["success"]]
    return rows, {"task": task, "controller": "paper", "world": "paper", "sweep_seed": 0, "successes": len(ok),
                  "trials_done": 4, "success_rate": len(ok) / 4,
                  "statuses": {"succeeded": len(ok), "not_found": 4 - len(ok)},
                  **{k: stats([r[k] for r in ok]) for k in ("paper_time_s", "mission_time_s", "landing_error_m")}}


def test_each_task_reports_its_own_metrics():
    from mission.sweep_report import summary_lines

    _, forward = _summary("forward")
    text = "\n".join(summary_lines(forward))
    assert "search and hover time: mean 10.00 s" in text and "paper 9.40 s, sd 0.82" in text
    assert "landing" not in text and "launch pad" not in text    # a forward search lands where it hovers
    _, back = _summary("forward-return")
    assert "distance from the launch pad at landing: mean 191.00 cm" in "\n".join(summary_lines(back))
    _, cobot = _summary("cobot")
    assert "landing error (from the pad centre): mean 191.00 cm" in "\n".join(summary_lines(cobot))


def test_summary_png_at_small_n_is_drawn(tmp_path):
    from mission.sweep_report import save_plot

    rows, summary = _summary("forward")
    path = save_plot(summary, rows, tmp_path / "summary.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    again = save_plot(summary, rows, tmp_path / "again.png")
    assert again.read_bytes() == path.read_bytes()       # the jitter is seeded


def test_a_failed_trial_line_gives_its_reason(capsys):
    from mission.cli.sweep import _Progress

    progress = _Progress(2, "forward")
    progress.tty, progress.bar = False, None
    progress.update("forward", {"seed": 5, "success": False, "status": "not_found", "reason": "target not found",
                                "mission_time_s": 31.0}, 1, 2)
    assert "seed 5: not_found (target not found), 31.0 s" in capsys.readouterr().err


def test_paper_clocks_start_and_stop_on_the_papers_events():
    """The paper's clocks: centring from its first tick, forward from the leg's start to
    within 50 px, forward-return from the leg's start to the Land command; whole seconds
    as floor differences at a phase drawn from the seed (the same seed, the same clock)."""
    from types import SimpleNamespace

    from mission.paper_clock import paper_clock, paper_interval

    def result(**fields):
        base = {"status": "succeeded", "landed": True, "took_off_s": 2.1, "land_commanded_s": 20.4,
                "centrings": {"target": [(9.9, 11.2), (14.0, 15.0)], "home": [(18.0, 20.3)]},
                "events": [{"t_s": 11.2, "text": "reworded: the log's wording is not read"}]}
        return SimpleNamespace(**{**base, **fields})

    assert paper_interval("paper-centre", result()) == (9.9, 11.2)            # the first centring
    assert paper_interval("forward", result()) == (2.1, 11.2)
    assert paper_interval("paper-forward-return", result()) == (2.1, 20.4)
    assert paper_interval("cobot", result()) is None
    assert paper_interval("forward", result(status="failed", landed=False)) is None
    assert paper_interval("paper-forward-return", result(land_commanded_s=None)) is None
    assert paper_interval("forward", result(centrings={"home": [(1.0, 2.0)]})) is None
    clocks = [paper_clock("paper-centre", result(), seed) for seed in range(200)]
    assert set(clocks) == {1, 2}                              # 1.3 s in whole-second stamps
    assert sum(c == 2 for c in clocks) / len(clocks) == pytest.approx(0.3, abs=0.1)
    assert clocks == [paper_clock("paper-centre", result(), seed) for seed in range(200)]


def test_a_flight_keeps_its_milestones_in_the_result():
    """The clocks' start and stop points come from the leaves, in result.json too: TakeOff's
    success, each centring (start, end, duration) and the Land command."""
    from mission.missions import sim_mission

    result = sim_mission("forward_return_land", "paper", seed=3).run()
    assert result.status == "succeeded"
    assert 0 < result.took_off_s < result.centrings["target"][0][0] < result.centrings["target"][0][1]
    assert result.centrings["home"][-1][1] <= result.land_commanded_s < result.mission_time_s
    assert result.centring_s["target"][0] == pytest.approx(
        result.centrings["target"][0][1] - result.centrings["target"][0][0], abs=1e-9)
    saved = result.to_dict()
    assert saved["centring_s"] == result.centring_s and saved["took_off_s"] == result.took_off_s


def test_an_object_search_summary_prints_its_own_lines():
    # The sweep's last step: it raised NameError after every trial of a 50-trial object
    # search had flown (the report module did not import object_sweep).
    from mission import object_sweep
    from mission.sweep import stats
    from mission.sweep_report import summary_lines

    rows, summary = _summary("object-search", successes=4)
    for i, r in enumerate(rows):
        r.update(found_in="lab" if i < 3 else None, true_area="lab", map_error_m=0.02 + 0.01 * i,
                 time_to_find_s=170.0 + i, areas_visited=3 if i < 3 else 5, area_visits=3 if i < 3 else 5,
                 charges=0, landings=3 if i < 3 else 5, landings_on_cobot=3 if i < 3 else 5)
    summary["object_search"] = object_sweep.summarise(rows, stats)
    text = "\n".join(summary_lines(summary))
    assert "found in the area  3/4 (wrong area 0, not found 1)" in text
    assert "flights ending on the CoBot 14/14" in text
    assert "map error          median 3.0 cm  p95 3.9 cm  max 4.0 cm" in text


def test_the_fault_table_says_where_each_condition_ended():
    """One row per fault condition: success, outcomes, trials that ended on the CoBot and
    the task's medians; an object search adds the area found, the charges and the map error."""
    from types import SimpleNamespace

    from mission import object_sweep
    from mission.sweep import SweepSpec, stats
    from mission.sweep_report import fault_conditions, fault_table

    rows, summary = _summary("cobot")
    for i, r in enumerate(rows):
        r["landed_on_cobot"] = i != 3
    drain = SimpleNamespace(spec=SweepSpec("cobot", trials=4, faults=("battery_drain",)), rows=rows, summary=summary)
    lines = fault_table([drain]).splitlines()
    assert lines[0] == ("| fault | success | outcomes | landed on the CoBot | mission time median (s) "
                        "| landing error (from the pad centre) median (cm) |")
    assert lines[2] == "| battery_drain | 3/4 (75%) | succeeded 3, not_found 1 | 3/4 | 21.0 | 191.0 |"

    rows, summary = _summary("object-search", successes=4)
    for i, r in enumerate(rows):
        r.update(found_in="lab", true_area="lab", map_error_m=0.02 + 0.01 * i, time_to_find_s=170.0 + i,
                 areas_visited=3, area_visits=4, charges=1, landings=4, landings_on_cobot=4, landed_on_cobot=True)
    summary["object_search"] = object_sweep.summarise(rows, stats)
    search = SimpleNamespace(spec=SweepSpec("object-search", trials=4, faults=("battery_drain",)), rows=rows,
                             summary=summary)
    head, _, row = fault_table([search]).splitlines()
    assert "| found in the right area | charges | map error p95 (cm) |" in head
    assert row.startswith("| battery_drain | 4/4 (100%) | succeeded 4, not_found 0 | 16/16 flights | 4/4 | 4 | 4.9 |")

    # summary.json of the fault sweep: the same facts, the object search's own summary with them
    conditions = fault_conditions([drain, search])
    assert [c["landed_on_cobot"] for c in conditions] == [3, 4]
    assert "object_search" not in conditions[0]
    assert conditions[1]["object_search"]["charges"] == 4
    assert conditions[1]["object_search"]["flights_landed_on_cobot"] == "16/16"
    assert conditions[1]["statuses"] == {"succeeded": 4, "not_found": 0}


def test_a_task_writes_only_its_own_columns(centre_sweep):
    """A centring sweep has no object-search columns (they would be empty in every row);
    the object search keeps its own after the common ones."""
    from mission import object_sweep
    from mission.sweep import csv_fields

    _, out = centre_sweep
    header = (out / "trials.csv").read_text().splitlines()[0].split(",")
    assert header == list(csv_fields("centre"))
    assert not set(object_sweep.FIELDS) & set(header)
    assert {"trial", "seed", "target_seen_s", "landed_on_cobot", "log"} <= set(header)
    assert csv_fields("object-search") == (*csv_fields("centre"), *object_sweep.FIELDS)
    assert csv_fields("my_tree.xml") == csv_fields("centre")


def test_the_summary_prints_the_time_to_first_sighting():
    from mission.sweep_report import summary_lines

    rows, summary = _summary("cobot")
    summary["target_seen_s"] = stats([20.0, 22.0, 30.0])
    text = "\n".join(summary_lines(summary))
    assert "time to first sighting: mean 24.00 s, sd 5.29, median 22.00, p95 29.20 (n=3)" in text
    summary["target_seen_s"] = stats([])
    assert "time to first sighting: -" in "\n".join(summary_lines(summary))


@pytest.mark.parametrize("folder, name", [
    ("/home/someone/projects/drone-experiments/2024/autumn/trees/", "a_rather_long_search_pattern_with_retries.xml"),
    ("/home/someone/projects/drone-experiments/2024/autumn/charts/", "a_long_statechart_search.scxml"),
])
def test_the_summary_png_title_fits_a_long_tree_path(tmp_path, monkeypatch, folder, name):
    """A tree or chart file deep in a folder tree: the title names the file and stays inside
    the figure."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mission.sweep_report import save_plot

    rows, summary = _summary(folder + name)
    figures = []
    monkeypatch.setattr(plt, "close", figures.append)      # keep the figure to measure it
    save_plot(summary, rows, tmp_path / "summary.png")
    fig = figures[0]
    title = fig._suptitle
    assert title.get_text().startswith(name)
    assert "/home/someone" not in title.get_text()
    box = title.get_window_extent(fig.canvas.get_renderer())
    assert 0 <= box.x0 and box.x1 <= fig.bbox.width and box.y1 <= fig.bbox.height
    monkeypatch.undo()
    plt.close(fig)
