"""The docs' figure tables (mission.results_tables) written from small sweeps: folders of a
few trials written by the sweep's own code (run_sweep for real flights; summarise and
write_rows for trial rows made up here, so a table's figures can be checked exactly), the
odometry over a few frames of the golden log, and the one-sentence errors for a missing
folder or a folder of another task."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from mission import calibrate, home_centring, results_tables
from mission.results_tables import ResultsError, main
from mission.sweep import SWEEP_STATE, SweepSpec, load_sweep, run_sweep, spec_identity, summarise, write_rows
from mission.sweep_spec import csv_fields

HEADER = re.compile(r"<!-- written by: python -m mission\.results_tables \S+ .* at git \S+ on \d{4}-\d{2}-\d{2}"
                    r"; from: .+ -->")


def write_folder(out, spec: SweepSpec, rows: list[dict]):
    """A sweep folder as run_sweep leaves it (sweep.json, trials.csv, summary.json), of `rows`."""
    out.mkdir(parents=True)
    (out / SWEEP_STATE).write_text(json.dumps({"spec": spec_identity(spec)}))
    write_rows(out / "trials.csv", rows, csv_fields(spec.task, spec.searches_objects))
    summary = {**summarise(spec, rows), "interrupted": len(rows) < spec.trials, "versions": {"git": "abc1234"}}
    (out / "summary.json").write_text(json.dumps(summary))
    return out


def trial(i: int, *, ok: bool = True, time_s: float = 50.0, error_m: float = 0.03, on_cobot: bool = True,
          **extra) -> dict:
    return {"trial": i, "seed": 1000 + i, "success": ok, "status": "succeeded" if ok else "failed",
            "reason": "target found, landed on the CoBot" if ok else "lost", "target_seen_s": 10.0,
            "paper_time_s": extra.pop("paper_time_s", None), "paper_clock_s": extra.pop("paper_clock_s", None),
            "mission_time_s": time_s, "landing_error_m": error_m, "landed_on_cobot": on_cobot,
            "path_length_m": 12.0, "ticks": 1500, "log": "", **extra}


def cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def table_rows(text: str) -> list[list[str]]:
    """The body rows of the one table in `text`, after checking its header line and shape."""
    lines = text.splitlines()
    assert HEADER.fullmatch(lines[0]), lines[0]
    assert lines[1] == ""
    head, rule, *body = lines[2:]
    assert rule == "|" + "---|" * len(cells(head))
    assert all(len(cells(r)) == len(cells(head)) for r in body)
    return [cells(r) for r in body]


def generate(name: str, runs, tmp_path, capsys) -> str:
    out = tmp_path / f"{name}.md"
    assert main([name, "--runs", str(runs), "--out", str(out)]) == 0, capsys.readouterr().err
    return out.read_text()


@pytest.fixture(scope="module")
def forward_return(tmp_path_factory):
    """Two real trials of cosearch's forward-return (the shortest task that lands home)."""
    runs = tmp_path_factory.mktemp("runs")
    run_sweep(SweepSpec("forward-return", trials=2, seed=3, controller="improved", keep_logs="none"),
              runs / "forward-return-improved", jobs=1)
    return runs


def test_a_sweep_folder_reads_back_as_run_sweep_returned_it(forward_return):
    result = load_sweep(forward_return / "forward-return-improved")
    assert result.spec == SweepSpec("forward-return", trials=2, seed=3, controller="improved")
    assert [r["trial"] for r in result.rows] == [0, 1]
    assert all(isinstance(r["success"], bool) and isinstance(r["mission_time_s"], float) for r in result.rows)
    assert result.summary["trials_done"] == 2


def test_cosearch_method_table_gives_the_sweep_s_figures(forward_return, tmp_path, capsys):
    text = generate("cosearch_method", forward_return, tmp_path, capsys)
    assert "cosearch sweep --task forward-return --trials 2 --seed 3 --controller improved (git " in text.splitlines()[0]
    rows = {r[0]: r[1:] for r in table_rows(text)}
    summary = load_sweep(forward_return / "forward-return-improved").summary
    assert rows["succeeded"] == ["2/2", f"{summary['successes']}/2"]
    exact = summary["paper_time_s"]
    assert rows["paper clock, exact (forward leg start -> Land)"][1].startswith(f"{exact['mean']:.2f} s (median ")
    assert rows["spread"][1] == f"{exact['sd']:.2f} s"
    clock = summary["paper_clock_s"]
    assert rows["paper clock, whole seconds (as the paper's log stamped them)"][1] == (
        f"mean {clock['mean']:.2f} s, sd {clock['sd']:.2f} s")
    assert rows["landing error on the pad"][1].startswith(f"median {summary['landing_error_m']['median'] * 100:.1f} cm")


def committed_rows(name: str) -> dict[str, list[str]]:
    """The rows of the table the docs hold now, by their first cell."""
    text = (Path(__file__).resolve().parent.parent / "docs" / "results" / f"{name}.md").read_text()
    return {r[0]: r[1:] for r in table_rows(text)}


def test_today_s_flights_lie_within_the_committed_cosearch_method_figures(forward_return):
    """RESULTS cannot drift from the code unseen: two flights of today's code fall inside the
    committed 200-trial range (min..max of the exact clock, widened by 10 %; landing within
    1.5x the committed max)."""
    measured = committed_rows("cosearch_method")
    clock = re.search(r"min ([0-9.]+), max ([0-9.]+)", measured["paper clock, exact (forward leg start -> Land)"][1])
    landing = re.search(r"max ([0-9.]+) cm", measured["landing error on the pad"][1])
    low, high = float(clock.group(1)) * 0.9, float(clock.group(2)) * 1.1
    for row in load_sweep(forward_return / "forward-return-improved").rows:
        assert row["success"] and row["landed_on_cobot"], row
        assert low <= row["paper_time_s"] <= high, (row["paper_time_s"], low, high)
        assert row["landing_error_m"] * 100 <= float(landing.group(1)) * 1.5, row["landing_error_m"]


def test_drift_fit_table_from_what_calibrate_keeps(tmp_path, capsys):
    """python -m mission.calibrate --out keeps its sweeps (here one flight); the table is
    written from them."""
    folder = tmp_path / "runs" / "calibrate"
    assert calibrate.main(["--trials", "1", "--scales", "0.01", "--jobs", "1", "--out", str(folder)]) == 0
    capsys.readouterr()
    text = generate("drift_fit", tmp_path / "runs", tmp_path, capsys)
    assert "python -m mission.calibrate --scales 0.01 --trials 1 --seed 0" in text.splitlines()[0]
    [row] = table_rows(text)
    [candidate] = json.loads((folder / calibrate.CALIBRATION).read_text())["candidates"]
    assert row[0] == "**0.01**" and row[1] == f"{candidate['successes']}/1"
    assert row[2] == f"{candidate['clock_mean']:.2f}" and row[4] == f"{candidate['exact_mean']:.2f}"
    assert row[6] == f"**{candidate['score']:.2f}**"
    # ... and today's flight lies within the committed calibration's spread at this scale
    mean, sd = (float(x) for x in (committed_rows("drift_fit")["**0.01**"][3], committed_rows("drift_fit")["**0.01**"][4]))
    assert abs(candidate["exact_mean"] - mean) <= 3 * sd, (candidate["exact_mean"], mean, sd)


def test_drift_fit_table_marks_the_best_score(tmp_path, capsys):
    folder = tmp_path / "runs" / "calibrate"
    candidates = []
    for scale, times in ((0.005, (9.0, 11.0)), (0.01, (9.0, 10.0)), (0.02, (12.0, 16.0))):
        tag = f"s{scale:g}"
        write_folder(folder / tag, SweepSpec("paper-forward", trials=2, config=f"paper-{tag}.yaml"),
                     [trial(i, paper_time_s=t, paper_clock_s=t) for i, t in enumerate(times)])
        candidates.append({"scale": scale, "folder": tag})
    (folder / calibrate.CALIBRATION).write_text(json.dumps({"trials": 2, "seed": 0, "candidates": candidates}))
    rows = table_rows(generate("drift_fit", tmp_path / "runs", tmp_path, capsys))
    # ((9.5 - 9.40) / 0.82)^2 + ((0.71 - 0.82) / 0.82)^2 = 0.03, the best; the others 1.06 and 37.5.
    scores = [f"{calibrate.score(mean, sd):.2f}" for mean, sd in ((10, 2 ** 0.5), (9.5, 0.5 ** 0.5), (14, 8 ** 0.5))]
    assert [(r[0], r[2], r[3], r[6]) for r in rows] == [("0.005", "10.00", "1.41", scores[0]),
                                                        ("**0.01**", "9.50", "0.71", f"**{scores[1]}**"),
                                                        ("0.02", "14.00", "2.83", scores[2])]


def test_statecharts_table_sets_each_chart_beside_its_tree(tmp_path, capsys):
    runs = tmp_path / "runs"
    for i, name in enumerate(results_tables.CHARTS):
        chart = SweepSpec(f"mission/charts/{name}_chart.scxml", trials=3)
        tree = SweepSpec(f"mission/trees/{name}_search.xml", trials=3)
        write_folder(runs / f"sweep-chart-{name}", chart,
                     [trial(0, error_m=0.02), trial(1, ok=False, on_cobot=False), trial(2, error_m=0.04 + i / 100)])
        write_folder(runs / f"sweep-tree-{name}", tree, [trial(t, time_s=40.0 + t) for t in range(3)])
    rows = table_rows(generate("statecharts", runs, tmp_path, capsys))
    assert [r[0] for r in rows] == [label for name in results_tables.CHARTS
                                    for label in (f"chart `{name}_chart`", f"its tree `{name}_search`")]
    assert rows[0][1:] == ["**2/3**", "2/3", "3.0 / 4.0", "50.0 / 50.0"]
    assert rows[4][3] == "4.0 / 6.0"
    assert rows[1][1:] == ["**3/3**", "3/3", "3.0 / 3.0", "41.0 / 41.9"]


def test_statecharts_refuses_a_tree_flown_over_other_seeds(tmp_path, capsys):
    runs = tmp_path / "runs"
    for name in results_tables.CHARTS:
        write_folder(runs / f"sweep-chart-{name}", SweepSpec(f"mission/charts/{name}_chart.scxml", trials=2),
                     [trial(0), trial(1)])
        write_folder(runs / f"sweep-tree-{name}", SweepSpec(f"mission/trees/{name}_search.xml", trials=1),
                     [trial(0)])
    assert main(["statecharts", "--runs", str(runs)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "sweep-tree-square: flew other seeds than" in err


def object_trial(i: int, found_in: str | None, time_s: float, error_m: float | None) -> dict:
    return trial(i, ok=found_in is not None, found_in=found_in, true_area="lab", time_to_find_s=time_s,
                 map_error_m=error_m, areas_visited=2, area_visits=2, charges=0, landings=2, landings_on_cobot=2,
                 areas_total=5, target_x=1.0, target_y=2.0, areas_short=None, searched_truth_min_pct=99.0,
                 searched_path_ratio_max=1.5)


def test_pattern_only_table_compares_the_same_targets(tmp_path, capsys):
    runs = tmp_path / "runs"
    pattern = SweepSpec("docs/examples/pattern_only_object_search.xml", trials=5, world="building",
                        random_target=True)
    write_folder(runs / "sweep-pattern-only", pattern,
                 [object_trial(0, "lab", 100.0, 0.02), object_trial(1, None, 300.0, None)])
    coverage = SweepSpec("object-search", trials=3, random_target=True)
    write_folder(runs / "sweep-coverage-building", coverage,
                 [object_trial(0, "lab", 200.0, 0.05), object_trial(1, "lab", 400.0, 0.07),
                  object_trial(2, "office", 10.0, 0.5)])
    text = generate("pattern_only", runs, tmp_path, capsys)
    assert "stopped after 2 trials" in text.splitlines()[0] and "its first 2 trials" in text.splitlines()[0]
    rows = table_rows(text)
    assert rows[0][1:] == ["2", "1/2", "100 / 100", "2.0 / 2.0"]
    assert rows[1][1:] == ["2", "2/2", "300 / 390", "6.0 / 6.9"]     # the third trial is not the pattern's


def test_configs_table_gives_one_row_per_config(tmp_path, capsys):
    runs = tmp_path / "runs"
    write_folder(runs / "configs-paper", SweepSpec("cobot", trials=2, config="mission/configs/paper.yaml"),
                 [trial(0, error_m=0.06), trial(1, error_m=0.1)])
    write_folder(runs / "configs-default", SweepSpec("cobot", trials=2), [trial(0), trial(1, ok=False, on_cobot=False)])
    rows = table_rows(generate("configs", runs, tmp_path, capsys))
    assert rows == [["`paper.yaml` (as published)", "2/2", "2/2", "8.0 / 10.0", "50.0"],
                    ["default (odometry, principal point)", "1/2", "1/2", "3.0 / 3.0", "50.0"]]


def test_real_noise_table_gives_each_flown_task_its_figures_and_the_rest_as_not_flown(tmp_path, capsys):
    runs = tmp_path / "runs"
    fr = [trial(i, time_s=20.0, paper_time_s=8.0 + 0.1 * i, error_m=0.01 * (i % 5)) for i in range(40)]
    fr[25] = trial(25, ok=False, on_cobot=False, paper_time_s=None)
    write_folder(runs / "real-forward-return-improved",
                 SweepSpec("forward-return", trials=40, controller="improved", noise="real"), fr)
    write_folder(runs / "real-object-search", SweepSpec("object-search", trials=3, noise="real"),
                 [object_trial(0, "lab", 100.0, 0.02), object_trial(1, None, 300.0, None),
                  object_trial(2, "lab", 50.0, 0.04)])
    rows = {r[0].split(",")[0]: r for r in table_rows(generate("real_noise", runs, tmp_path, capsys))}
    assert rows["task 1"][2:] == ["not flown", "-", "-", "-", "-"]
    method = rows["task 3 by cosearch's method"]
    assert method[2:4] == ["**39/40**", "19/20"]        # the failure falls in the second block
    assert method[4] == "9.94 s, sd 1.18 (median 9.90, p95 11.71, max 11.90)"   # trial 25 has no time
    assert method[5] == "2.0 / 4.0 / 4.0 cm" and method[6] == "landed on the CoBot 39/40"
    search = rows["object search (building)"]
    assert search[2] == "**2/3**" and search[3] == "-"
    assert search[6] == "found in the right area 2/3; map error median 3.0, max 4.0 cm; 1 failed, 2 succeeded"
    # a folder flown without the noise is refused, naming what was expected
    write_folder(runs / "real-cobot", SweepSpec("cobot", trials=1), [trial(0)])
    assert main(["real_noise", "--runs", str(runs)]) == 2
    assert "real-cobot: a sweep of --task cobot, expected --task cobot, controller paper, noise real" in (
        capsys.readouterr().err)


def test_a_missing_folder_or_a_folder_of_another_task_is_one_sentence(forward_return, tmp_path, capsys):
    assert main(["configs", "--runs", str(tmp_path / "nowhere")]) == 2
    assert capsys.readouterr().err.strip() == (f"python -m mission.results_tables: --runs {tmp_path / 'nowhere'}: "
                                               "no such folder; expected the folder holding the sweeps of configs")
    runs = tmp_path / "runs"
    runs.mkdir()
    (runs / "configs-paper").symlink_to(forward_return / "forward-return-improved", target_is_directory=True)
    assert main(["configs", "--runs", str(runs)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"python -m mission.results_tables: {runs / 'configs-paper'}: a sweep of --task forward-return, "
                   "expected --task cobot")
    (runs / "configs-default").mkdir()
    write_folder(runs / "x", SweepSpec("cobot", trials=1, config="mission/configs/paper.yaml"), [trial(0)])
    (runs / "configs-paper").unlink()
    (runs / "x").rename(runs / "configs-paper")
    assert main(["configs", "--runs", str(runs)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("configs-default: has no sweep.json or trials.csv or summary.json; expected a sweep's "
                        "folder as cosearch sweep writes it") and len(err.splitlines()) == 1
    with pytest.raises(ResultsError, match="calibrate: has no calibration.json"):
        results_tables.drift_fit(runs)


def test_portable_numerics_table_from_a_few_golden_frames(tmp_path, capsys):
    out = tmp_path / "numerics.md"
    assert main(["portable_numerics", "--frames", "12", "--cells", "default,ipp-off", "--out", str(out)]) == 0
    rows = table_rows(out.read_text())
    assert "11 frame pairs of `cobot_search.mcap`" in out.read_text().splitlines()[2]
    assert [r[0].split(":")[0] for r in rows] == ["before", "now"]
    assert rows[1][1:] == ["0 (none of 1 cells: ipp-off)", "0"]
    assert main(["portable_numerics", "--cells", "default,nosuch"]) == 2
    assert "--cells default,nosuch: expected default and at least one other of default" in capsys.readouterr().err


DOCS = Path(__file__).resolve().parent.parent / "docs"

def test_every_results_table_names_the_command_that_wrote_it_and_is_included():
    included = {m for page in DOCS.glob("*.md")
                for m in re.findall(r'--8<-- "results/([^"]+)"', page.read_text(encoding="utf-8"))}
    tables = {p.name for p in (DOCS / "results").glob("*.md")}
    assert included == tables, "a table no page includes, or an include of no table"
    for name in sorted(tables):
        first = (DOCS / "results" / name).read_text(encoding="utf-8").splitlines()[0]
        assert first.startswith("<!-- written by: ") and first.endswith(" -->"), f"{name}: {first[:80]}"


def test_home_centring_table_flies_a_tree_and_writes_its_row(tmp_path, capsys):
    """`python -m mission.home_centring` (docs/results/home_centring.md) on one seed of one
    tree: the row carries the flight's own centring and landing, and the command."""
    out = tmp_path / "home_centring.md"
    assert home_centring.main(["--seeds", "1", "--only", "cobot_search", "--out", str(out), "--jobs", "1"]) == 0
    lines = out.read_text(encoding="utf-8").splitlines()
    assert lines[0].startswith("<!-- written by: python -m mission.home_centring --seeds 1 --only cobot_search")
    cells = [c.strip() for c in lines[-1].strip("|").split("|")]
    assert cells[:4] == ["`cobot_search`", "office", "1/1", "1/1"], cells
    centring = float(cells[4])
    assert cells[5] == cells[6] == cells[4] and 0.5 < centring <= 10.0, cells
    with pytest.raises(SystemExit) as bad:
        home_centring.main(["--only", "nosuch"])
    assert bad.value.code == 2
    assert "--only expects one of cobot_search" in capsys.readouterr().err


def paper_table_row(experiment: str, row: str) -> dict[str, str]:
    """One row of docs/results/paper_table.md (written by `cosearch sweep --paper`), by its
    experiment and row cells, as {column: cell}."""
    text = (Path(__file__).resolve().parent.parent / "docs" / "results" / "paper_table.md").read_text()
    lines = [line for line in text.splitlines() if line.startswith("|")]
    head = cells(lines[0])
    for line in lines[2:]:
        values = cells(line)
        if values[:2] == [experiment, row]:
            return dict(zip(head, values))
    raise AssertionError(f"paper_table.md has no row {experiment!r} / {row!r}")


@pytest.mark.parametrize("task, experiment", [("paper-forward", "forward"), ("paper-forward-return", "forward-return")])
def test_a_small_paper_protocol_sweep_lies_within_the_committed_paper_table(tmp_path, task, experiment):
    """The paper's protocol flown by today's code on the table's first three trial seeds
    (sweep seed 0): each trial succeeds (task 3: lands on the CoBot) and its exact clock lies
    within 3 sd of the committed row's mean, so the paper table cannot drift from the code."""
    committed = paper_table_row(experiment, "paper's method in cosearch")
    mean, sd = float(committed["exact mean (s)"]), float(committed["exact sd (s)"])
    result = run_sweep(SweepSpec(task, trials=3, seed=0, controller="paper", keep_logs="none"), tmp_path / task, jobs=1)
    assert len(result.rows) == 3
    for row in result.rows:
        assert row["success"], row
        if experiment == "forward-return":
            assert row["landed_on_cobot"], row
        assert abs(row["paper_time_s"] - mean) <= 3 * sd, (row["paper_time_s"], mean, sd)
